"""EUROCAE ED-269 UAS geographical zones (the EU's geozone JSON): each feature's ``geometry`` is a list of
volumes, each a ``horizontalProjection`` (a GeoJSON Polygon, or ``{"type": "Circle", "center": [lon, lat],
"radius": r}``) between ``lowerLimit`` and ``upperLimit``.

Read per volume: ``uomDimensions`` (``M`` or ``FT``; radius and limits), ``lowerVerticalReference`` /
``upperVerticalReference`` (``AGL``, ``AMSL``; ``WGS84`` ellipsoidal heights are refused unless pyproj can reach
a geoid model), an absent or ``UNL`` upper limit is unlimited. Features are named by ``name``, then ``identifier``.
"""

from __future__ import annotations

import os
from typing import Any

from ._common import FEET, GeoZone, Reference, fail, lonlat_point, lonlat_ring, number, reference
from .geojson import read_json


def looks_like_ed269(doc: Any) -> bool:
    """True for an ED-269 document: features (or a list of them) whose ``geometry`` is a list of volumes."""
    features = doc.get("features") if isinstance(doc, dict) else doc
    if not isinstance(features, list) or not features or not isinstance(features[0], dict):
        return False
    return isinstance(features[0].get("geometry"), list)


def _name(feature: dict[str, Any], index: int) -> str:
    for key in ("name", "identifier"):
        if feature.get(key) not in (None, ""):
            return f"zone '{feature[key]}'"
    return f"feature {index}"


def _unit(volume: dict[str, Any], path: str | os.PathLike[str], what: str) -> float:
    """Metres per unit of the volume's ``uomDimensions`` (``uom`` accepted too)."""
    uom = str(volume.get("uomDimensions", volume.get("uom", "M"))).strip().upper()
    if uom in ("M", "METRE", "METER", "METRES", "METERS"):
        return 1.0
    if uom in ("FT", "FEET", "FOOT"):
        return FEET
    raise fail(path, what, f"uomDimensions: expected M or FT, got {uom!r}")


def _vertical(value: Any, path: str | os.PathLike[str], what: str, key: str) -> tuple[Reference, bool]:
    """AGL or AMSL, and whether the limit is an ellipsoidal WGS84 height (made AMSL by :func:`_ellipsoid_to_amsl`)."""
    if value is not None and str(value).strip().upper() == "WGS84":
        return "AMSL", True
    return reference(value, path, what, key), False


def _ellipsoid_to_amsl(lon: float, lat: float, h: float, path: str | os.PathLike[str], what: str) -> float:
    """An ellipsoidal height (WGS 84) as a height above the EGM96 geoid, or an error when no geoid is at hand."""
    try:
        from pyproj import Transformer
    except ImportError:
        raise fail(path, what, "WGS84 heights need pyproj (pip install 'uavplan[geo]')") from None
    t = Transformer.from_crs("EPSG:4979", "EPSG:4326+5773", always_xy=True)
    _, _, amsl = t.transform(lon, lat, h)
    # Without the geoid grid PROJ falls back to a no-op: taking h as AMSL would be wrong by up to 100 m.
    if not (amsl == amsl) or amsl == h:
        raise fail(
            path,
            what,
            "a WGS84 (ellipsoidal) height needs the EGM96 geoid grid, which PROJ does not have here; "
            "give the limit AMSL or AGL",
        )
    return float(amsl)


def _volume(volume: Any, name: str, path: str | os.PathLike[str]) -> GeoZone:
    if not isinstance(volume, dict):
        raise fail(path, name, "each geometry entry must be an object")
    unit = _unit(volume, path, name)
    floor_ref, f_geo = _vertical(volume.get("lowerVerticalReference"), path, name, "lowerVerticalReference")
    ceiling_ref, c_geo = _vertical(volume.get("upperVerticalReference"), path, name, "upperVerticalReference")
    floor = number(volume.get("lowerLimit", 0.0), path, name, "lowerLimit") * unit
    upper = volume.get("upperLimit")
    unlimited = upper is None or (isinstance(upper, str) and upper.strip().upper() in ("UNL", "UNLIMITED"))
    ceiling = None if unlimited else number(upper, path, name, "upperLimit") * unit
    hp = volume.get("horizontalProjection")
    if not isinstance(hp, dict):
        raise fail(path, name, "a geometry entry needs a 'horizontalProjection'")
    kind = hp.get("type")
    zone: GeoZone
    if kind == "Polygon":
        rings = hp.get("coordinates")
        if not isinstance(rings, list) or not rings:
            raise fail(path, name, "a Polygon needs a list of rings (exterior first)")
        zone = GeoZone(name, rings=tuple(lonlat_ring(r, path, name) for r in rings))
        anchor = (float(zone.rings[0][0, 0]), float(zone.rings[0][0, 1]))
    elif kind == "Circle":
        centre = lonlat_point(hp.get("center"), path, name)
        radius = number(hp.get("radius"), path, name, "radius") * unit
        if radius <= 0:
            raise fail(path, name, f"radius: must be > 0, got {hp.get('radius')!r}")
        zone = GeoZone(name, centre=centre, radius_m=radius)
        anchor = centre
    else:
        raise fail(path, name, f"unsupported horizontalProjection {kind!r} (Polygon or Circle)")
    if f_geo:
        floor = _ellipsoid_to_amsl(*anchor, floor, path, name)
    if c_geo and ceiling is not None:
        ceiling = _ellipsoid_to_amsl(*anchor, ceiling, path, name)
    return GeoZone(zone.name, zone.rings, zone.centre, zone.radius_m, floor, floor_ref, ceiling, ceiling_ref)


def read_zones(path: str | os.PathLike[str], doc: Any | None = None) -> list[GeoZone]:
    """Every volume of an ED-269 file, one zone each (a feature of several volumes is named ``… volume k``)."""
    doc = read_json(path) if doc is None else doc
    features = doc.get("features") if isinstance(doc, dict) else doc
    if not isinstance(features, list):
        raise fail(path, "", "an ED-269 file needs a 'features' list")
    if not features:
        raise fail(path, "", "the file has no features")
    zones: list[GeoZone] = []
    for i, feature in enumerate(features):
        if not isinstance(feature, dict):
            raise fail(path, f"feature {i}", "expected an object")
        name = _name(feature, i)
        volumes = feature.get("geometry")
        if not isinstance(volumes, list) or not volumes:
            raise fail(path, name, "'geometry' must be a non-empty list of volumes")
        for k, volume in enumerate(volumes):
            zones.append(_volume(volume, name if len(volumes) == 1 else f"{name} volume {k}", path))
    return zones
