"""What every reader shares: a zone in WGS 84 with its limits, and its conversion to map obstacles.

A reader turns its file into :class:`GeoZone` records (rings or a circle in longitude/latitude, a floor and a
ceiling each AGL or AMSL); :func:`zones_to_obstacles` reprojects them into the map through its
:class:`~uavplan.world.georef.Georef` (pyproj), checks the geometry with shapely, resolves the limits by the
AGL rule (:func:`uavplan.world.obstacles.resolve_limits`) and keeps those that touch the map.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ...errors import ObstacleFileError
from ..georef import Georef
from ..obstacles import Cylinders, Prisms
from ..terrain import Terrain

FloatArray = NDArray[np.float64]
Reference = Literal["AGL", "AMSL"]
Source = str | os.PathLike[str]

#: An unlimited ceiling ("upper limit" absent or UNL) is this far above the map's highest ground (m): above any
#: band a UAV flies, yet finite so that clearances, repairs and figures stay finite.
UNLIMITED_ABOVE_M = 10_000.0
#: Vertices of the polygon a circle's ground is sampled under (the AGL rule) and whose reach sets its radius.
CIRCLE_SIDES = 32
FEET = 0.3048
GEO_HINT = "pip install 'uavplan[geo]'"


@dataclass(frozen=True)
class GeoZone:
    """One keep-out volume as read: rings (exterior, then holes) or a circle, in (lon, lat) degrees, and limits.

    ``ceiling`` None is unlimited. Limits are metres; ``*_ref`` says whether they are above the ground (AGL,
    resolved by the AGL rule) or above mean sea level (AMSL).
    """

    name: str
    rings: tuple[FloatArray, ...] = ()
    centre: tuple[float, float] | None = None
    radius_m: float = 0.0
    floor: float = 0.0
    floor_ref: Reference = "AGL"
    ceiling: float | None = None
    ceiling_ref: Reference = "AGL"


def fail(source: Source, what: str, message: str) -> ObstacleFileError:
    """The one-line error of a reader: file, then the feature, then what is wrong."""
    where = f"{Path(source).name}: {what}: " if what else f"{Path(source).name}: "
    return ObstacleFileError(where + message)


def reference(value: Any, source: Source, what: str, key: str, default: Reference = "AGL") -> Reference:
    """An altitude reference AGL or AMSL (case-insensitive; MSL and SFC/GND spellings accepted)."""
    if value is None:
        return default
    text = str(value).strip().upper()
    if text in ("AGL", "SFC", "GND"):
        return "AGL"
    if text in ("AMSL", "MSL"):
        return "AMSL"
    raise fail(source, what, f"{key}: expected AGL or AMSL, got {value!r}")


def number(value: Any, source: Source, what: str, key: str) -> float:
    """A finite number from a file (int, float or numeric text), else the reader's one-line error."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise fail(source, what, f"{key}: expected a number, got {value!r}") from None
    if not math.isfinite(out):
        raise fail(source, what, f"{key}: expected a finite number, got {value!r}")
    return out


def lonlat_ring(coords: Any, source: Source, what: str) -> FloatArray:
    """A ring of (lon, lat[, alt]) positions as an (n, 2) array, checked finite and in range."""
    try:
        arr = np.asarray([[float(c[0]), float(c[1])] for c in coords], dtype=np.float64)
    except (TypeError, ValueError, IndexError):
        raise fail(source, what, "a ring must be a list of [lon, lat] positions") from None
    if arr.ndim != 2 or arr.shape[0] < 3:
        raise fail(source, what, f"a ring needs at least 3 positions, got {arr.shape[0] if arr.ndim == 2 else 0}")
    if not np.all(np.isfinite(arr)):
        raise fail(source, what, "every coordinate must be a finite number")
    if np.any(np.abs(arr[:, 0]) > 180.0) or np.any(np.abs(arr[:, 1]) > 90.0):
        raise fail(source, what, "coordinates must be longitude in [-180, 180], latitude in [-90, 90] (WGS 84)")
    return arr


def lonlat_point(coords: Any, source: Source, what: str) -> tuple[float, float]:
    """A (lon, lat[, alt]) position, checked finite and in range."""
    try:
        lon, lat = float(coords[0]), float(coords[1])
    except (TypeError, ValueError, IndexError):
        raise fail(source, what, "a position must be [lon, lat]") from None
    if not (math.isfinite(lon) and math.isfinite(lat) and abs(lon) <= 180.0 and abs(lat) <= 90.0):
        raise fail(source, what, "coordinates must be longitude in [-180, 180], latitude in [-90, 90] (WGS 84)")
    return lon, lat


def _project(georef: Georef, lonlat: FloatArray) -> FloatArray:
    """Map (x, y) of (lon, lat) points, in one vectorised call."""
    if lonlat.shape[0] == 0:
        return np.empty((0, 2))
    x, y, _ = georef.from_geodetic(lonlat[:, 1], lonlat[:, 0], np.zeros(lonlat.shape[0]))
    return np.stack([np.asarray(x, np.float64), np.asarray(y, np.float64)], axis=1)


def _circle_polygons(georef: Georef, zones: Sequence[GeoZone]) -> tuple[FloatArray, FloatArray, list[FloatArray]]:
    """Map centres (C, 2), radii (C,) and sampling polygons of circles: geodesic offsets (pyproj.Geod) projected.

    The radius is the largest projected reach over ``CIRCLE_SIDES`` bearings, so the cylinder holds the geodesic
    circle however the map's projection stretches it.
    """
    if not zones:
        return np.empty((0, 2)), np.empty(0), []
    try:
        from pyproj import Geod
    except ImportError:
        raise ObstacleFileError(f"zones with a radius need pyproj ({GEO_HINT})") from None
    geod = Geod(ellps="WGS84")
    n = len(zones)
    lon = np.repeat([z.centre[0] for z in zones if z.centre], CIRCLE_SIDES)
    lat = np.repeat([z.centre[1] for z in zones if z.centre], CIRCLE_SIDES)
    azimuth = np.tile(np.arange(CIRCLE_SIDES) * (360.0 / CIRCLE_SIDES), n)
    dist = np.repeat([z.radius_m for z in zones], CIRCLE_SIDES)
    lon2, lat2, _ = geod.fwd(lon, lat, azimuth, dist)
    rim = _project(georef, np.stack([lon2, lat2], axis=1)).reshape(n, CIRCLE_SIDES, 2)
    centres = _project(georef, np.asarray([z.centre for z in zones], dtype=np.float64))
    radii = np.hypot(*(rim - centres[:, None, :]).transpose(2, 0, 1)).max(axis=1)
    # The sampling polygon circumscribes the disc of that radius (its vertices lie at radius / cos(pi / n)).
    angle = np.arange(CIRCLE_SIDES) * (2.0 * np.pi / CIRCLE_SIDES)
    reach = radii / math.cos(math.pi / CIRCLE_SIDES)
    polys = [c + r * np.stack([np.cos(angle), np.sin(angle)], axis=1) for c, r in zip(centres, reach, strict=True)]
    return centres, radii, polys


def _check_footprints(
    footprints: list[list[FloatArray]], names: Sequence[str], source: Source, hull_broken: bool = False
) -> None:
    """Refuse a broken footprint (self-intersecting, holes crossing the exterior...) with shapely's reason, or
    with ``hull_broken`` replace it in place by the convex hull of its vertices (which holds it)."""
    try:
        import shapely
    except ImportError:
        raise ObstacleFileError(f"reading zones and buildings needs shapely ({GEO_HINT})") from None
    for i, (name, fp) in enumerate(zip(names, footprints, strict=True)):
        for ring in fp:
            if np.unique(ring, axis=0).shape[0] < 3:
                if not hull_broken:
                    raise fail(source, name, "a ring has fewer than 3 distinct vertices")
                footprints[i] = [np.concatenate(fp)]  # degenerate: the hull below decides
    polys = shapely.polygons([shapely.linearrings(fp[0]) for fp in footprints], holes=None)
    # Holes differ in number per footprint: build those with holes one by one (rare), the rest in one call.
    for i, fp in enumerate(footprints):
        if len(fp) > 1:
            polys[i] = shapely.Polygon(fp[0], list(fp[1:]))
    broken = np.flatnonzero(~shapely.is_valid(polys))
    if broken.size and not hull_broken:
        i = int(broken[0])
        raise fail(source, names[i], f"broken geometry ({shapely.is_valid_reason(polys[i])})")
    for b in broken.tolist():
        hull = shapely.convex_hull(shapely.multipoints(np.concatenate(footprints[b])))
        if not isinstance(hull, shapely.Polygon):
            raise fail(source, names[b], "a footprint with no area (its vertices are on one line)")
        footprints[b] = [np.asarray(hull.exterior.coords)[:-1]]


def _map_box(terrain: Terrain) -> FloatArray:
    (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
    return np.array([x0, y0, x1, y1])


def _touches_map(terrain: Terrain, footprints: Sequence[FloatArray]) -> NDArray[np.bool_]:
    """True for the footprints (exterior rings) that reach the map's extent."""
    if not footprints:
        return np.zeros(0, dtype=bool)
    import shapely

    polys = shapely.polygons([shapely.linearrings(fp) for fp in footprints])
    return np.asarray(shapely.intersects(polys, shapely.box(*_map_box(terrain))), dtype=bool)


def _amsl_offset(georef: Georef, terrain: Terrain) -> float:
    """Map altitude of 0 m AMSL (0 when DEM heights are AMSL; minus the origin's altitude on an ENU plane)."""
    x = float(np.mean(terrain.x_range))
    y = float(np.mean(terrain.y_range))
    lat, lon, _ = georef.to_geodetic(x, y, 0.0)
    return float(np.asarray(georef.from_geodetic(lat, lon, 0.0)[2]))


def _resolve(
    terrain: Terrain,
    footprints: Sequence[Sequence[FloatArray]],
    zones: Sequence[GeoZone],
    offset: float,
) -> tuple[FloatArray, FloatArray]:
    """Absolute base and height of each zone by the AGL rule; an AMSL limit moves by the map's AMSL offset."""
    from ..obstacles import resolve_limits

    top_unlimited = terrain.max_elevation + UNLIMITED_ABOVE_M
    floor = np.array([z.floor + (offset if z.floor_ref == "AMSL" else 0.0) for z in zones])
    ceiling = np.array(
        [
            top_unlimited if z.ceiling is None else z.ceiling + (offset if z.ceiling_ref == "AMSL" else 0.0)
            for z in zones
        ]
    )
    floor_ref = [z.floor_ref for z in zones]
    ceiling_ref = ["AMSL" if z.ceiling is None else z.ceiling_ref for z in zones]
    if floor_ref == ceiling_ref:
        base, height = resolve_limits(terrain, footprints, floor, ceiling, floor_ref)
        return np.asarray(base, np.float64), np.asarray(height, np.float64)
    # Mixed references: resolve the floor and the ceiling each against its own, as two zero-height limits.
    base, _ = resolve_limits(terrain, footprints, floor, floor, floor_ref)
    low, rise = resolve_limits(terrain, footprints, ceiling, ceiling, ceiling_ref)
    return np.asarray(base, np.float64), np.asarray(low, np.float64) + np.asarray(rise, np.float64) - base


def zones_to_obstacles(
    terrain: Terrain, georef: Georef, zones: Sequence[GeoZone], source: Source, hull_broken: bool = False
) -> tuple[Cylinders, Prisms]:
    """The map obstacles of zones read from ``source``: circles become cylinders, polygons prisms.

    Only those that touch the map are kept; a ceiling at or below its floor is refused, naming the zone. A broken
    footprint is refused too, or with ``hull_broken`` (buildings) replaced by its convex hull.
    """
    for z in zones:
        if z.ceiling is not None and z.floor_ref == z.ceiling_ref and z.ceiling <= z.floor:
            raise fail(source, z.name, f"its ceiling ({z.ceiling:g} m) must be above its floor ({z.floor:g} m)")
    polygons = [z for z in zones if z.centre is None]
    circles = [z for z in zones if z.centre is not None]
    # Project every vertex at once: one pyproj call for the whole file.
    flat = [ring for z in polygons for ring in z.rings]
    sizes = np.cumsum([0] + [r.shape[0] for r in flat])
    xy = _project(georef, np.concatenate(flat) if flat else np.empty((0, 2)))
    rings_xy = [xy[sizes[i] : sizes[i + 1]] for i in range(len(flat))]
    footprints: list[list[FloatArray]] = []
    k = 0
    for z in polygons:
        footprints.append(rings_xy[k : k + len(z.rings)])
        k += len(z.rings)
    if polygons:
        _check_footprints(footprints, [z.name for z in polygons], source, hull_broken)
    centres, radii, circle_polys = _circle_polygons(georef, circles)
    keep_poly = _touches_map(terrain, [fp[0] for fp in footprints])
    keep_circle = _touches_map(terrain, circle_polys)
    polygons = [z for z, keep in zip(polygons, keep_poly, strict=True) if keep]
    footprints = [fp for fp, keep in zip(footprints, keep_poly, strict=True) if keep]
    circles = [z for z, keep in zip(circles, keep_circle, strict=True) if keep]
    circle_polys = [p for p, keep in zip(circle_polys, keep_circle, strict=True) if keep]
    centres, radii = centres[keep_circle], radii[keep_circle]

    amsl = [
        z for z in (*polygons, *circles) if z.floor_ref == "AMSL" or (z.ceiling is not None and z.ceiling_ref == "AMSL")
    ]
    offset = 0.0
    if amsl:
        datum = terrain.crop.vertical_datum if terrain.crop is not None else None
        if datum is not None and not datum.is_amsl:
            raise fail(
                source,
                amsl[0].name,
                f"an AMSL limit needs a DEM in heights above mean sea level; this one is {datum.name}",
            )
        offset = _amsl_offset(georef, terrain)
    prisms = Prisms.empty()
    if polygons:
        base, height = _resolve(terrain, footprints, polygons, offset)
        _check_heights(base, height, polygons, source)
        prisms = Prisms.from_footprints(footprints, base, height, names=[z.name for z in polygons])
    cylinders = Cylinders.from_rows([])
    if circles:
        base, height = _resolve(terrain, [[p] for p in circle_polys], circles, offset)
        _check_heights(base, height, circles, source)
        cylinders = Cylinders(
            np.ascontiguousarray(centres[:, 0]),
            np.ascontiguousarray(centres[:, 1]),
            np.ascontiguousarray(base),
            np.ascontiguousarray(radii),
            np.ascontiguousarray(height),
            names=tuple(z.name for z in circles),
        )
    return cylinders, prisms


def _check_heights(base: FloatArray, height: FloatArray, zones: Sequence[GeoZone], source: Source) -> None:
    bad = np.flatnonzero(~(np.isfinite(base) & np.isfinite(height) & (height > 0)))
    if bad.size:
        z = zones[int(bad[0])]
        raise fail(
            source,
            z.name,
            f"its ceiling ({z.ceiling if z.ceiling is not None else 'unlimited'} m {z.ceiling_ref}) is not above "
            f"its floor ({z.floor:g} m {z.floor_ref}) over the ground under it",
        )


def concat_cylinders(parts: Sequence[Cylinders]) -> Cylinders:
    """Cylinders of several sources, in order."""
    full = [c for c in parts if c.count]
    if len(full) <= 1:
        # One source (or none): the very same arrays, so scenarios without extra sources stay bit for bit.
        return full[0] if full else (parts[0] if parts else Cylinders.from_rows([]))
    names = [name for c in full for name in (c.names or ("",) * c.count)]
    return Cylinders.from_rows(np.concatenate([c.rows() for c in full]).tolist(), names if any(names) else ())


def concat_prisms(parts: Sequence[Prisms]) -> Prisms:
    """Prisms of several sources, in order (names kept)."""
    full = [p for p in parts if p.count]
    if len(full) <= 1:
        return full[0] if full else (parts[0] if parts else Prisms.empty())
    parts = full
    footprints = [p.rings(i) for p in parts for i in range(p.count)]
    return Prisms.from_footprints(
        footprints,
        np.concatenate([p.base for p in parts]) if parts else np.empty(0),
        np.concatenate([p.height for p in parts]) if parts else np.empty(0),
        names=[n for p in parts for n in p.names],
        pad=np.concatenate([p.pad for p in parts]) if parts else np.empty(0),
    )
