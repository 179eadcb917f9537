"""OSM buildings from .osm (XML) or .pbf files, read with pyosmium: footprints of closed ways and multipolygon
relations tagged ``building=*`` (not ``building=no``), standing on the terrain by the AGL rule.

Height: ``height`` in metres ("12", "12.5", "12 m"; feet as "40 ft" or 40'), else ``building:levels`` × 3 m,
else the default building height. Only buildings that touch the map are kept.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ObstacleFileError
from ..georef import Georef
from ..terrain import Terrain
from ._common import FEET, GEO_HINT, GeoZone, fail

#: Metres per storey when a building gives ``building:levels`` and no ``height``.
LEVEL_HEIGHT_M = 3.0
DEFAULT_BUILDING_HEIGHT_M = 10.0
_METRES = re.compile(r"^\s*(\d+(?:[.,]\d+)?|[.,]\d+)\s*(m|metres?|meters?)?\s*$", re.IGNORECASE)
_FEET = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*(?:ft|feet|foot|')\s*(?:(\d+(?:\.\d+)?)\s*(?:\"|in|inch(?:es)?))?\s*$")


def parse_height(text: str | None) -> float | None:
    """A building height in metres from an OSM ``height`` value, or None when it is absent or unreadable."""
    if text is None:
        return None
    m = _METRES.match(text)
    if m:
        value = float(m.group(1).replace(",", "."))
    else:
        f = _FEET.match(text)
        if not f:
            return None
        value = (float(f.group(1)) + (float(f.group(2)) / 12.0 if f.group(2) else 0.0)) * FEET
    return value if math.isfinite(value) and value > 0 else None


def building_height(tags: dict[str, str], default: float = DEFAULT_BUILDING_HEIGHT_M) -> float:
    """The height rule: ``height``, else ``building:levels`` × 3 m, else ``default``."""
    height = parse_height(tags.get("height"))
    if height is not None:
        return height
    try:
        levels = float(tags.get("building:levels", "").strip())
    except ValueError:
        levels = float("nan")
    if math.isfinite(levels) and levels > 0:
        return levels * LEVEL_HEIGHT_M
    return default


def _map_lonlat_box(terrain: Terrain, georef: Georef) -> tuple[float, float, float, float]:
    """A (lon0, lat0, lon1, lat1) box holding the map (its edges sampled), widened by a tenth: a cheap pre-filter."""
    (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
    t = np.linspace(0.0, 1.0, 9)
    xs = np.concatenate([x0 + (x1 - x0) * t, np.full(9, x1), x0 + (x1 - x0) * t, np.full(9, x0)])
    ys = np.concatenate([np.full(9, y0), y0 + (y1 - y0) * t, np.full(9, y1), y0 + (y1 - y0) * t])
    lat, lon, _ = georef.to_geodetic(xs, ys, np.zeros_like(xs))
    dlon, dlat = 0.1 * (lon.max() - lon.min()), 0.1 * (lat.max() - lat.min())
    return float(lon.min() - dlon), float(lat.min() - dlat), float(lon.max() + dlon), float(lat.max() + dlat)


def _osmium() -> Any:
    try:
        import osmium
    except ImportError:
        raise ObstacleFileError(f"reading OSM buildings needs osmium ({GEO_HINT})") from None
    return osmium


Rings = list[tuple[np.ndarray, list[np.ndarray]]]


def _buildings(path: Path) -> Iterator[tuple[str, int, dict[str, str], Rings | None]]:
    """(kind, id, tags, [(exterior, holes) in lon/lat]) of every building; rings None where pyosmium could not
    assemble them (a self-intersecting or unclosed way, a broken multipolygon)."""
    osmium = _osmium()
    try:
        processor = osmium.FileProcessor(str(path)).with_areas(osmium.filter.KeyFilter("building"))
        for obj in processor.with_filter(osmium.filter.KeyFilter("building")):
            if isinstance(obj, osmium.osm.Way) and not obj.is_closed():
                yield "way", obj.id, {t.k: t.v for t in obj.tags}, None
            if not isinstance(obj, osmium.osm.Area):
                continue
            rings = [
                (
                    np.array([(n.lon, n.lat) for n in outer], dtype=np.float64),
                    [np.array([(n.lon, n.lat) for n in inner], dtype=np.float64) for inner in obj.inner_rings(outer)],
                )
                for outer in obj.outer_rings()
            ]
            kind = "way" if obj.from_way() else "relation"
            yield kind, obj.orig_id(), {t.k: t.v for t in obj.tags}, rings or None
    except RuntimeError as exc:  # libosmium's parse and format errors
        raise fail(path, "", f"cannot read the OSM file ({exc})") from None


def _hulls(path: Path, ways: set[int], relations: set[int]) -> dict[tuple[str, int], np.ndarray]:
    """The convex hull (lon, lat) of the nodes of each broken building, its ways' or its member ways' nodes."""
    import shapely

    osmium = _osmium()
    member_of: dict[int, list[int]] = {}
    if relations:
        for rel in osmium.FileProcessor(str(path), osmium.osm.RELATION):
            if rel.id in relations:
                for m in rel.members:
                    if m.type == "w":
                        member_of.setdefault(m.ref, []).append(rel.id)
    points: dict[tuple[str, int], list[tuple[float, float]]] = {}
    for way in osmium.FileProcessor(str(path), osmium.osm.WAY | osmium.osm.NODE).with_locations():
        if not isinstance(way, osmium.osm.Way) or (way.id not in ways and way.id not in member_of):
            continue
        coords = [(n.lon, n.lat) for n in way.nodes if n.location.valid()]
        owners = ([("way", way.id)] if way.id in ways else []) + [("relation", r) for r in member_of.get(way.id, [])]
        for owner in owners:
            points.setdefault(owner, []).extend(coords)
    out = {}
    for owner, pts in points.items():
        hull = shapely.convex_hull(shapely.multipoints(np.asarray(pts, dtype=np.float64)))
        if isinstance(hull, shapely.Polygon):
            out[owner] = np.asarray(hull.exterior.coords)[:-1]
    return out


def read_buildings(
    path: str | os.PathLike[str], terrain: Terrain, georef: Georef, default_height: float = DEFAULT_BUILDING_HEIGHT_M
) -> list[GeoZone]:
    """Every building of an OSM file near the map, one zone per outer ring, from the ground to its height.

    A building pyosmium cannot assemble (broken data) is kept as the convex hull of its nodes, which holds it.
    """
    p = Path(path)
    if not p.is_file():
        raise fail(p, "", "no such file")
    if p.stat().st_size == 0:
        raise fail(p, "", "the file is empty")
    lon0, lat0, lon1, lat1 = _map_lonlat_box(terrain, georef)
    found: list[tuple[str, int, str, float, Rings | None]] = []
    for kind, ident, tags, rings in _buildings(p):
        if tags.get("building", "no") == "no":
            continue
        label = f"{kind} {ident}"
        name = f"building '{tags['name']}' ({label})" if tags.get("name") else f"building {label}"
        found.append((kind, ident, name, building_height(tags, default_height), rings))
    if not found:
        raise fail(p, "", "the file has no buildings (closed ways or multipolygons tagged building=*)")
    broken = [(kind, ident) for kind, ident, _, _, rings in found if rings is None]
    hulls = _hulls(p, {i for k, i in broken if k == "way"}, {i for k, i in broken if k == "relation"}) if broken else {}
    zones: list[GeoZone] = []
    for kind, ident, name, height, rings in found:
        if rings is None:
            hull = hulls.get((kind, ident))
            if hull is None:
                continue  # no node of it has a location (or they are on one line): nothing to stand on the map
            rings = [(hull, [])]
        for k, (ext, holes) in enumerate(rings):
            if ext[:, 0].max() < lon0 or ext[:, 0].min() > lon1 or ext[:, 1].max() < lat0 or ext[:, 1].min() > lat1:
                continue
            label = name if len(rings) == 1 else f"{name} part {k}"
            zones.append(GeoZone(label, rings=(ext, *holes), floor=0.0, ceiling=height))
    return zones
