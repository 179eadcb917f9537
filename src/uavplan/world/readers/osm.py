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


def _areas(path: Path) -> Iterator[Any]:
    try:
        import osmium
    except ImportError:
        raise ObstacleFileError(f"reading OSM buildings needs osmium ({GEO_HINT})") from None
    try:
        processor = osmium.FileProcessor(str(path)).with_areas(osmium.filter.KeyFilter("building"))
        for obj in processor.with_filter(osmium.filter.KeyFilter("building")):
            if isinstance(obj, osmium.osm.Area):
                yield obj
    except RuntimeError as exc:  # libosmium's parse and format errors
        raise fail(path, "", f"cannot read the OSM file ({exc})") from None


def read_buildings(
    path: str | os.PathLike[str], terrain: Terrain, georef: Georef, default_height: float = DEFAULT_BUILDING_HEIGHT_M
) -> list[GeoZone]:
    """Every building of an OSM file near the map, one zone per outer ring, from the ground to its height."""
    p = Path(path)
    if not p.is_file():
        raise fail(p, "", "no such file")
    if p.stat().st_size == 0:
        raise fail(p, "", "the file is empty")
    lon0, lat0, lon1, lat1 = _map_lonlat_box(terrain, georef)
    zones: list[GeoZone] = []
    seen = 0
    for area in _areas(p):
        tags = {t.k: t.v for t in area.tags}
        if tags.get("building", "no") == "no":
            continue
        seen += 1
        kind = "way" if area.from_way() else "relation"
        label = f"{kind} {area.orig_id()}"
        name = f"building '{tags['name']}' ({label})" if tags.get("name") else f"building {label}"
        height = building_height(tags, default_height)
        outers = list(area.outer_rings())
        for k, outer in enumerate(outers):
            ext = np.array([(n.lon, n.lat) for n in outer], dtype=np.float64)
            if ext[:, 0].max() < lon0 or ext[:, 0].min() > lon1 or ext[:, 1].max() < lat0 or ext[:, 1].min() > lat1:
                continue
            holes = [np.array([(n.lon, n.lat) for n in inner], dtype=np.float64) for inner in area.inner_rings(outer)]
            zones.append(
                GeoZone(
                    name if len(outers) == 1 else f"{name} part {k}",
                    rings=(ext, *holes),
                    floor=0.0,
                    ceiling=height,
                )
            )
    if seen == 0:
        raise fail(p, "", "the file has no buildings (closed ways or multipolygons tagged building=*)")
    return zones
