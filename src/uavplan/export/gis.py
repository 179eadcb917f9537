"""GIS formats: GeoJSON (RFC 7946) and KML for Google Earth (absolute altitudes)."""

from __future__ import annotations

from typing import Any
from xml.sax.saxutils import escape

from ..errors import ExportError
from ..files import readable_json
from .mission import Mission


def geojson_document(mission: Mission) -> dict[str, Any]:
    """A FeatureCollection: the path as a LineString with altitude, the waypoints as Points, obstacles and prisms as
    Polygons (a prism's holes kept, its limits AMSL as ``lower_limit`` / ``upper_limit``).

    Positions are [longitude, latitude, altitude] with the altitude in the mission's frame
    (``altitude_frame``); every waypoint also carries its AMSL altitude and height above ground.
    """
    alt = mission.altitude
    coords = [[float(lo), float(la), float(a)] for la, lo, a in zip(mission.lat, mission.lon, alt, strict=True)]
    features: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": coords},
            "properties": {
                "kind": "path",
                "name": mission.name,
                "altitude_frame": mission.frame,
                "source": mission.source,
                "spacing": mission.spacing,
            },
        }
    ]
    for i, c in enumerate(coords):
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": c},
                "properties": {
                    "kind": "takeoff" if i == 0 else "waypoint",
                    "index": i,
                    "altitude_frame": mission.frame,
                    "altitude_amsl": float(mission.amsl[i]),
                    "height_above_ground": float(mission.above_ground[i]),
                },
            }
        )
    for z in mission.obstacles:
        ring = [[float(lo), float(la)] for la, lo in z.ring]
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [ring]},
                "properties": {
                    "kind": "obstacle",
                    "index": z.index,
                    **({"name": z.name} if z.name else {}),
                    "base": z.base_amsl,
                    "height": z.height,
                    "top": z.top_amsl,
                    "radius_m": z.radius_m,
                    "altitudes": "AMSL",
                    "flown_over": z.flown_over,
                },
            }
        )
    for pz in mission.prisms:
        features.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [[[float(lo), float(la)] for la, lo in ring] for ring in pz.rings],
                },
                "properties": {
                    "kind": "prism",
                    "index": pz.index,
                    "name": pz.name,
                    # The limits under the names the zone readers take (docs/world.md), absolute here.
                    "lower_limit": pz.base_amsl,
                    "upper_limit": pz.top_amsl,
                    "reference": "AMSL",
                    "height": pz.height,
                    "pad_m": pz.pad_m,
                    "flown_over": pz.flown_over,
                },
            }
        )
    return {"type": "FeatureCollection", "features": features}


def geojson_text(mission: Mission) -> str:
    """The GeoJSON file's text (floats as repr)."""
    return readable_json(geojson_document(mission))


def _coords(points: list[tuple[float, float, float]]) -> str:
    return " ".join(f"{lon!r},{lat!r},{alt!r}" for lat, lon, alt in points)


def kml_text(mission: Mission) -> str:
    """A KML document: the path, its waypoints and the obstacles (extruded tops), all at absolute altitude (AMSL)."""
    if mission.frame != "amsl":
        raise ExportError("KML is written with absolute altitudes (AMSL): use --altitude amsl")
    pts = [(float(a), float(b), float(c)) for a, b, c in zip(mission.lat, mission.lon, mission.amsl, strict=True)]
    parts = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<kml xmlns="http://www.opengis.net/kml/2.2">',
        "<Document>",
        f"<name>{escape(mission.name)}</name>",
        '<Style id="path"><LineStyle><color>ff0000ff</color><width>3</width></LineStyle></Style>',
        '<Style id="obstacle"><LineStyle><color>ff000000</color></LineStyle>'
        "<PolyStyle><color>7f7f7f7f</color></PolyStyle></Style>",
        f"<Placemark><name>path ({mission.source})</name><styleUrl>#path</styleUrl>",
        "<LineString><altitudeMode>absolute</altitudeMode>",
        f"<coordinates>{_coords(pts)}</coordinates></LineString></Placemark>",
        "<Folder><name>waypoints</name>",
    ]
    for i, p in enumerate(pts):
        label = "takeoff" if i == 0 else f"waypoint {i}"
        parts.append(
            f"<Placemark><name>{label}</name><description>{mission.above_ground[i]!r} m above ground"
            f"</description><Point><altitudeMode>absolute</altitudeMode><coordinates>{_coords([p])}"
            "</coordinates></Point></Placemark>"
        )
    parts.append("</Folder><Folder><name>obstacles</name>")
    for z in mission.obstacles:
        ring = [(float(la), float(lo), z.top_amsl) for la, lo in z.ring]
        parts.append(
            f"<Placemark><name>{escape(z.label)}</name><description>base {z.base_amsl!r} m, top {z.top_amsl!r} m "
            f"AMSL, radius {z.radius_m!r} m</description><styleUrl>#obstacle</styleUrl><Polygon><extrude>1</extrude>"
            f"<altitudeMode>absolute</altitudeMode><outerBoundaryIs><LinearRing><coordinates>{_coords(ring)}"
            "</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>"
        )
    parts.append("</Folder><Folder><name>prisms</name>")
    for pz in mission.prisms:
        boundaries = [
            f"<{tag}><LinearRing><coordinates>{_coords([(float(la), float(lo), pz.top_amsl) for la, lo in ring])}"
            f"</coordinates></LinearRing></{tag}>"
            for tag, ring in zip(["outerBoundaryIs"] + ["innerBoundaryIs"] * (len(pz.rings) - 1), pz.rings, strict=True)
        ]
        data = "".join(
            f'<Data name="{key}"><value>{value!r}</value></Data>'
            for key, value in (("lower_limit", pz.base_amsl), ("upper_limit", pz.top_amsl))
        )
        parts.append(
            f"<Placemark><name>{escape(pz.name)}</name><description>base {pz.base_amsl!r} m, top {pz.top_amsl!r} m "
            f"AMSL</description><styleUrl>#obstacle</styleUrl><ExtendedData>{data}"
            '<Data name="reference"><value>AMSL</value></Data></ExtendedData><Polygon><extrude>1</extrude>'
            f"<altitudeMode>absolute</altitudeMode>{''.join(boundaries)}</Polygon></Placemark>"
        )
    parts += ["</Folder>", "</Document>", "</kml>"]
    return "\n".join(parts) + "\n"


__all__ = ["geojson_document", "geojson_text", "kml_text"]
