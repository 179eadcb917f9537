"""GeoJSON zones (RFC 7946, WGS 84 longitude/latitude): Polygon and MultiPolygon features become prisms, Point
features with a ``radius`` property (metres) cylinders.

Properties read (see docs/world.md): ``name`` (else the feature's ``id``, else its index), ``lower_limit`` (m,
default 0), ``upper_limit`` (m, default unlimited), ``reference`` (``AGL`` default, or ``AMSL``) for both limits,
``lower_reference`` / ``upper_reference`` to give each its own.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ._common import GeoZone, fail, lonlat_point, lonlat_ring, number, reference

#: The names a GeoJSON ``crs`` member may give WGS 84 longitude/latitude by (the 2008 draft's form).
WGS84_NAMES = frozenset(
    {
        "urn:ogc:def:crs:ogc:1.3:crs84",
        "urn:ogc:def:crs:ogc::crs84",
        "crs84",
        "epsg:4326",
        "urn:ogc:def:crs:epsg::4326",
        "urn:ogc:def:crs:epsg:6.6:4326",
        "http://www.opengis.net/def/crs/ogc/1.3/crs84",
        "http://www.opengis.net/def/crs/epsg/0/4326",
    }
)


def read_json(path: str | os.PathLike[str]) -> Any:
    """The parsed JSON of a zone file, or :class:`ObstacleFileError` naming the file."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise fail(path, "", f"cannot read the file ({exc.__class__.__name__}: {exc})") from None
    if not text.strip():
        raise fail(path, "", "the file is empty")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise fail(path, "", f"not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None


def _check_crs(doc: dict[str, Any], path: str | os.PathLike[str]) -> None:
    crs = doc.get("crs")
    if crs is None:
        return
    name = crs.get("properties", {}).get("name") if isinstance(crs, dict) else None
    if not isinstance(name, str) or name.strip().lower() not in WGS84_NAMES:
        raise fail(path, "crs", f"unknown CRS {name if name is not None else crs!r}: GeoJSON zones must be WGS 84")


def _features(doc: Any, path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    if not isinstance(doc, dict):
        raise fail(path, "", "expected a GeoJSON object (FeatureCollection, Feature or geometry)")
    _check_crs(doc, path)
    kind = doc.get("type")
    if kind == "FeatureCollection":
        features = doc.get("features")
        if not isinstance(features, list):
            raise fail(path, "", "a FeatureCollection needs a 'features' list")
        return features
    if kind == "Feature":
        return [doc]
    if kind in ("Polygon", "MultiPolygon", "Point"):
        return [{"type": "Feature", "geometry": doc, "properties": {}}]
    raise fail(path, "", f"expected a GeoJSON FeatureCollection, Feature or geometry, got type {kind!r}")


def feature_name(feature: dict[str, Any], index: int) -> str:
    """How messages and exports call a feature: its ``name`` property, else its ``id``, else its index."""
    props = feature.get("properties") or {}
    name = props.get("name") if isinstance(props, dict) else None
    if name not in (None, ""):
        return f"zone '{name}'"
    if feature.get("id") not in (None, ""):
        return f"zone id {feature['id']}"
    return f"feature {index}"


def _polygon(coords: Any, path: str | os.PathLike[str], what: str) -> tuple[Any, ...]:
    if not isinstance(coords, list) or not coords:
        raise fail(path, what, "a Polygon needs a list of rings (exterior first)")
    return tuple(lonlat_ring(ring, path, what) for ring in coords)


def zones_of_feature(feature: Any, index: int, path: str | os.PathLike[str]) -> list[GeoZone]:
    """The zones of one GeoJSON feature (a MultiPolygon gives one per polygon)."""
    if not isinstance(feature, dict):
        raise fail(path, f"feature {index}", "expected a GeoJSON Feature object")
    name = feature_name(feature, index)
    props = feature.get("properties") or {}
    if not isinstance(props, dict):
        raise fail(path, name, "'properties' must be an object")
    geom = feature.get("geometry")
    if not isinstance(geom, dict) or "type" not in geom:
        raise fail(path, name, "has no geometry")
    ref = reference(props.get("reference"), path, name, "reference")
    floor_ref = reference(props.get("lower_reference"), path, name, "lower_reference", ref)
    ceiling_ref = reference(props.get("upper_reference"), path, name, "upper_reference", ref)
    floor = number(props.get("lower_limit", 0.0), path, name, "lower_limit")
    upper = props.get("upper_limit")
    ceiling = None if upper is None else number(upper, path, name, "upper_limit")
    limits = {"floor": floor, "floor_ref": floor_ref, "ceiling": ceiling, "ceiling_ref": ceiling_ref}
    kind, coords = geom["type"], geom.get("coordinates")
    if kind == "Polygon":
        return [GeoZone(name, rings=_polygon(coords, path, name), **limits)]  # type: ignore[arg-type]
    if kind == "MultiPolygon":
        if not isinstance(coords, list) or not coords:
            raise fail(path, name, "a MultiPolygon needs a list of polygons")
        return [
            GeoZone(f"{name} part {k}", rings=_polygon(poly, path, f"{name} part {k}"), **limits)  # type: ignore[arg-type]
            for k, poly in enumerate(coords)
        ]
    if kind == "Point":
        if "radius" not in props:
            raise fail(path, name, "a Point zone needs a 'radius' property (metres)")
        radius = number(props["radius"], path, name, "radius")
        if radius <= 0:
            raise fail(path, name, f"radius: must be > 0 m, got {radius:g}")
        return [GeoZone(name, centre=lonlat_point(coords, path, name), radius_m=radius, **limits)]  # type: ignore[arg-type]
    raise fail(path, name, f"unsupported geometry {kind!r} (Polygon, MultiPolygon or Point with a radius)")


def read_zones(path: str | os.PathLike[str], doc: Any | None = None) -> list[GeoZone]:
    """Every zone of a GeoJSON file (``doc``: its parsed content when the caller has read it already)."""
    features = _features(read_json(path) if doc is None else doc, path)
    if not features:
        raise fail(path, "", "the file has no features")
    return [zone for i, f in enumerate(features) for zone in zones_of_feature(f, i, path)]
