"""KML zones (read with the standard library): every Placemark Polygon (also inside a MultiGeometry), its
``outerBoundaryIs`` and ``innerBoundaryIs`` rings, from the ground to the coordinates' highest altitude.

``altitudeMode`` (or ``gx:altitudeMode``) says the ceiling's frame: ``clampToGround`` (KML's default),
``relativeToGround`` and the sea-floor modes are AGL, ``absolute`` is AMSL. The floor is the ground (0 m AGL).
An AGL polygon whose altitudes are all 0 (or absent) has an unlimited ceiling: such a polygon lies on the
ground, which as a no-fly zone means "do not fly over it at all".
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np

from ._common import GeoZone, Reference, fail, lonlat_ring


def _local(tag: str) -> str:
    """A tag without its namespace (KML 2.0-2.3 and Google's extensions use several)."""
    return tag.rsplit("}", 1)[-1]


def _child(elem: ET.Element, name: str) -> ET.Element | None:
    return next((c for c in elem if _local(c.tag) == name), None)


def _descendants(elem: ET.Element, name: str) -> list[ET.Element]:
    return [e for e in elem.iter() if _local(e.tag) == name]


def _coordinates(ring_parent: ET.Element, path: str | os.PathLike[str], what: str) -> tuple[np.ndarray, float | None]:
    """(lon, lat) of a boundary's LinearRing and its highest altitude (None when no tuple has one)."""
    coords = next(iter(_descendants(ring_parent, "coordinates")), None)
    if coords is None or not (coords.text or "").strip():
        raise fail(path, what, "a boundary without coordinates")
    tuples = [t.split(",") for t in coords.text.split()]  # type: ignore[union-attr]
    ring = lonlat_ring(tuples, path, what)
    alts = [float(t[2]) for t in tuples if len(t) > 2 and t[2].strip()]
    return ring, (max(alts) if alts else None)


def _mode(polygon: ET.Element, path: str | os.PathLike[str], what: str) -> Reference:
    """The ceiling's frame from altitudeMode (AGL unless ``absolute``)."""
    mode_elem = _child(polygon, "altitudeMode")
    text = (mode_elem.text or "").strip() if mode_elem is not None else "clampToGround"
    if text == "absolute":
        return "AMSL"
    if text in ("relativeToGround", "relativeToSeaFloor", "clampToGround", "clampToSeaFloor"):
        return "AGL"
    raise fail(path, what, f"altitudeMode: expected clampToGround, relativeToGround or absolute, got {text!r}")


def _kmz_document(path: str | os.PathLike[str]) -> bytes:
    """The KML document of a KMZ (a zip): ``doc.kml``, else its first ``.kml`` member."""
    with zipfile.ZipFile(path) as archive:
        names = [n for n in archive.namelist() if n.lower().endswith(".kml")]
        if not names:
            raise fail(path, "", "a KMZ without a .kml document")
        return archive.read("doc.kml" if "doc.kml" in names else names[0])


def read_zones(path: str | os.PathLike[str]) -> list[GeoZone]:
    """Every Placemark polygon of a KML file as a zone named by the Placemark's ``name``."""
    try:
        text = _kmz_document(path) if Path(path).suffix.lower() == ".kmz" else Path(path).read_bytes()
    except (OSError, zipfile.BadZipFile) as exc:
        raise fail(path, "", f"cannot read the file ({exc.__class__.__name__}: {exc})") from None
    if not text.strip():
        raise fail(path, "", "the file is empty")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise fail(path, "", f"not valid KML/XML ({exc})") from None
    zones: list[GeoZone] = []
    for i, placemark in enumerate(_descendants(root, "Placemark")):
        name_elem = _child(placemark, "name")
        label = (name_elem.text or "").strip() if name_elem is not None else ""
        base = f"zone '{label}'" if label else f"placemark {i}"
        polygons = _descendants(placemark, "Polygon")
        for k, polygon in enumerate(polygons):
            what = base if len(polygons) == 1 else f"{base} part {k}"
            outer = _child(polygon, "outerBoundaryIs")
            if outer is None:
                raise fail(path, what, "a Polygon without an outerBoundaryIs")
            rings_alts = [_coordinates(outer, path, what)]
            rings_alts += [
                _coordinates(inner, path, what) for inner in polygon if _local(inner.tag) == "innerBoundaryIs"
            ]
            mode = _mode(polygon, path, what)
            alts = [a for _, a in rings_alts if a is not None]
            top = max(alts) if alts else None
            rings = tuple(r for r, _ in rings_alts)
            if mode == "AGL" and not top:
                zones.append(GeoZone(what, rings=rings))  # no height above the ground given: unlimited
            elif top is None:
                raise fail(path, what, "altitudeMode absolute needs altitudes in its coordinates (lon,lat,alt)")
            else:
                zones.append(GeoZone(what, rings=rings, ceiling=top, ceiling_ref=mode))
    if not zones:
        raise fail(path, "", "the file has no Placemark polygons")
    return zones
