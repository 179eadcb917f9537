"""Readers of obstacle sources: zone files (GeoJSON, ED-269, KML) and OSM buildings, into map obstacles.

One module per source turns its file into :class:`~._common.GeoZone` records in WGS 84;
:func:`load_sources` reprojects them all into the map (see docs/world.md for the formats and the AGL rule).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ..georef import Georef
from ..obstacles import Cylinders, Prisms
from ..terrain import Terrain
from . import ed269, geojson, kml, osm
from ._common import GeoZone, concat_cylinders, concat_prisms, fail, zones_to_obstacles

PathLike = str | os.PathLike[str]


def read_zone_file(path: PathLike) -> list[GeoZone]:
    """The zones of one file: KML by suffix (or content), else JSON, ED-269 when its features hold volume lists."""
    p = Path(path)
    if not p.is_file():
        raise fail(p, "", "no such file")
    suffix = p.suffix.lower()
    if suffix in (".kml", ".kmz"):
        return kml.read_zones(p)
    if suffix not in (".json", ".geojson"):
        try:
            head = p.read_bytes()[:512].lstrip()
        except OSError as exc:
            raise fail(p, "", f"cannot read the file ({exc})") from None
        if head.startswith(b"<"):
            return kml.read_zones(p)
    doc = geojson.read_json(p)
    if suffix != ".geojson" and ed269.looks_like_ed269(doc):
        return ed269.read_zones(p, doc)
    return geojson.read_zones(p, doc)


def load_zones(terrain: Terrain, georef: Georef, path: PathLike) -> tuple[Cylinders, Prisms]:
    """The map obstacles of one zone file."""
    return zones_to_obstacles(terrain, georef, read_zone_file(path), path)


def load_buildings(
    terrain: Terrain, georef: Georef, path: PathLike, default_height: float = osm.DEFAULT_BUILDING_HEIGHT_M
) -> Prisms:
    """The map prisms of one OSM file's buildings (those touching the map)."""
    zones = osm.read_buildings(path, terrain, georef, default_height)
    # OSM has a few self-intersecting buildings: one must not refuse a whole city, and its hull holds it.
    _, prisms = zones_to_obstacles(terrain, georef, zones, path, hull_broken=True)
    return prisms


def load_sources(
    terrain: Terrain,
    georef: Georef,
    zones: Sequence[PathLike] = (),
    buildings: Sequence[PathLike] = (),
    default_building_height: float = osm.DEFAULT_BUILDING_HEIGHT_M,
) -> tuple[Cylinders, Prisms]:
    """Every zone file's and building file's obstacles in map coordinates: circles as cylinders, the rest prisms."""
    if not (default_building_height > 0 and default_building_height < float("inf")):
        raise fail("buildings", "default building height", f"must be a number > 0 m, got {default_building_height}")
    cylinders: list[Cylinders] = []
    prisms: list[Prisms] = []
    for path in zones:
        c, p = load_zones(terrain, georef, path)
        cylinders.append(c)
        prisms.append(p)
    for path in buildings:
        prisms.append(load_buildings(terrain, georef, path, default_building_height))
    return concat_cylinders(cylinders), concat_prisms(prisms)


__all__ = ["GeoZone", "load_buildings", "load_sources", "load_zones", "read_zone_file", "zones_to_obstacles"]
