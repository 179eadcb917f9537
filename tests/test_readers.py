"""Zone and building readers (world.readers): every format on files written in tmp_path, reprojection checked
against pyproj directly, the AGL rule, and every error."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("shapely")
pyproj = pytest.importorskip("pyproj")

from uavplan.errors import ObstacleFileError  # noqa: E402
from uavplan.world.georef import CrsGeoref, RasterGeoref, map_grid  # noqa: E402
from uavplan.world.obstacles import ground_under  # noqa: E402
from uavplan.world.readers import load_sources, read_zone_file  # noqa: E402
from uavplan.world.readers._common import UNLIMITED_ABOVE_M  # noqa: E402
from uavplan.world.readers.osm import building_height, parse_height  # noqa: E402
from uavplan.world.terrain import Terrain  # noqa: E402

CRS = "EPSG:32635"  # UTM 35N holds Helsinki
CELL = 5.0
SIZE = 200  # cells a side: a 1 km map


@pytest.fixture(scope="module")
def world() -> tuple[Terrain, CrsGeoref, pyproj.Transformer]:
    """A 1 km metric map in UTM 35N whose ground rises 0.5 m per cell eastwards (so the AGL rule shows)."""
    fwd = pyproj.Transformer.from_crs("EPSG:4326", CRS, always_xy=True)
    e0, n0 = (float(v) for v in fwd.transform(24.93, 60.175))
    elev = 100.0 + 0.5 * np.tile(np.arange(SIZE, dtype=np.float64), (SIZE, 1))
    terrain = Terrain(elev, source="test", cell_size_m=CELL, metric=True)
    raster = RasterGeoref(CRS, (0.0, 0.0, round(e0), round(n0)), (CELL, CELL))
    return terrain, CrsGeoref(raster, map_grid(terrain)), fwd


def to_lonlat(world, xy) -> list[list[float]]:
    """(lon, lat) of map points (through pyproj directly: E = e0 + x, N = n0 - y)."""
    _, georef, fwd = world
    e0, n0 = georef.raster.tiepoint[2:]
    lon, lat = fwd.transform(e0 + np.asarray(xy)[:, 0], n0 - np.asarray(xy)[:, 1], direction="INVERSE")
    return [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]


def map_of(world, lonlat) -> np.ndarray:
    _, georef, fwd = world
    e0, n0 = georef.raster.tiepoint[2:]
    e, n = fwd.transform(np.asarray(lonlat)[:, 0], np.asarray(lonlat)[:, 1])
    return np.stack([np.asarray(e) - e0, n0 - np.asarray(n)], axis=1)


SQUARE = np.array([[100.0, 100.0], [300.0, 100.0], [300.0, 300.0], [100.0, 300.0]])
HOLE = np.array([[150.0, 150.0], [250.0, 150.0], [250.0, 250.0], [150.0, 250.0]])


def write(tmp_path: Path, name: str, doc) -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(doc) if not isinstance(doc, str) else doc, encoding="utf-8")
    return path


def polygon(world, *rings) -> list:
    return [[*to_lonlat(world, r), to_lonlat(world, r)[0]] for r in rings]


def feature(geometry, **props) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": props}


def collection(*features) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


def test_geojson_polygon_with_hole_reprojected_as_pyproj_does(world, tmp_path):
    terrain, georef, _ = world
    rings = polygon(world, SQUARE, HOLE)
    doc = collection(feature({"type": "Polygon", "coordinates": rings}, name="park", upper_limit=120))
    cyl, pr = load_sources(terrain, georef, [write(tmp_path, "z.geojson", doc)])
    assert cyl.count == 0 and pr.count == 1 and pr.names == ("zone 'park'",)
    got = pr.rings(0)
    assert len(got) == 2
    for ring_ll, ring_xy in zip(rings, got, strict=True):
        np.testing.assert_allclose(ring_xy, map_of(world, ring_ll)[:-1], atol=1e-6)
        np.testing.assert_allclose(ring_xy, [SQUARE, HOLE][rings.index(ring_ll)], atol=1e-6)
    # The AGL rule: floor 0 on the lowest ground under it, ceiling 120 above the highest.
    low, high = ground_under(terrain, got)
    assert pr.base[0] == pytest.approx(low) and pr.top[0] == pytest.approx(high + 120.0)
    assert high > low  # the ground slopes under the footprint: the rule is seen


def test_geojson_multipolygon_amsl_and_defaults(world, tmp_path):
    terrain, georef, _ = world
    second = SQUARE + 400.0
    doc = collection(
        feature(
            {"type": "MultiPolygon", "coordinates": [polygon(world, SQUARE), polygon(world, second)]},
            name="twin",
            lower_limit=150,
            upper_limit=400,
            reference="AMSL",
        ),
        feature({"type": "Polygon", "coordinates": polygon(world, SQUARE + 200.0)}),  # every default
    )
    _, pr = load_sources(terrain, georef, [write(tmp_path, "z.geojson", doc)])
    assert pr.names == ("zone 'twin' part 0", "zone 'twin' part 1", "feature 1")
    np.testing.assert_allclose(pr.base[:2], 150.0)
    np.testing.assert_allclose(pr.top[:2], 400.0)
    low, _ = ground_under(terrain, pr.rings(2))
    assert pr.base[2] == pytest.approx(low)
    assert pr.top[2] == pytest.approx(terrain.max_elevation + UNLIMITED_ABOVE_M)


def test_geojson_mixed_references(world, tmp_path):
    terrain, georef, _ = world
    doc = collection(
        feature(
            {"type": "Polygon", "coordinates": polygon(world, SQUARE)},
            lower_limit=30,
            lower_reference="AGL",
            upper_limit=500,
            upper_reference="AMSL",
        )
    )
    _, pr = load_sources(terrain, georef, [write(tmp_path, "z.json", doc)])
    low, _ = ground_under(terrain, pr.rings(0))
    assert pr.base[0] == pytest.approx(low + 30.0) and pr.top[0] == pytest.approx(500.0)


def test_geojson_point_with_radius_is_a_cylinder(world, tmp_path):
    terrain, georef, _ = world
    centre = to_lonlat(world, np.array([[500.0, 400.0]]))[0]
    doc = collection(feature({"type": "Point", "coordinates": centre}, name="mast", radius=50, upper_limit=80))
    cyl, pr = load_sources(terrain, georef, [write(tmp_path, "z.geojson", doc)])
    assert pr.count == 0 and cyl.count == 1
    assert (cyl.cx[0], cyl.cy[0]) == pytest.approx((500.0, 400.0), abs=1e-6)
    # UTM's scale near 60 N is below 1 by ~1e-4: the map radius holds the 50 m geodesic circle, barely larger.
    assert 49.9 < cyl.radius[0] < 50.1
    ground = terrain.elevation[80, 90:111]  # the columns the disc spans around x = 500 m
    assert cyl.base[0] == pytest.approx(ground.min(), abs=0.6)
    assert cyl.top[0] == pytest.approx(ground.max() + 80.0, abs=0.6)


def test_geojson_off_map_zones_are_dropped(world, tmp_path):
    terrain, georef, _ = world
    doc = collection(feature({"type": "Polygon", "coordinates": polygon(world, SQUARE + 5000.0)}, name="far"))
    cyl, pr = load_sources(terrain, georef, [write(tmp_path, "z.geojson", doc)])
    assert cyl.count == 0 and pr.count == 0


def test_geojson_crs_wgs84_accepted(world, tmp_path):
    terrain, georef, _ = world
    doc = collection(feature({"type": "Polygon", "coordinates": polygon(world, SQUARE)}))
    doc["crs"] = {"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}}
    _, pr = load_sources(terrain, georef, [write(tmp_path, "z.geojson", doc)])
    assert pr.count == 1


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ("", "the file is empty"),
        ("{not json", "not valid JSON"),
        (collection(), "no features"),
        ({"type": "FeatureCollection", "features": [], "crs": {"properties": {"name": "EPSG:3857"}}}, "unknown CRS"),
        (collection(feature({"type": "Point", "coordinates": [24.93, 60.17]}, name="p")), "zone 'p': a Point zone"),
        (collection(feature({"type": "LineString", "coordinates": [[0, 0], [1, 1]]}, name="l")), "unsupported"),
        (collection(feature({"type": "Polygon", "coordinates": [[[0, 0], [1, 1]]]}, name="tiny")), "at least 3"),
        (collection(feature({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 1]]]}, reference="X")), "AGL"),
        (collection(feature({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 1]]]}, upper_limit="a")), "num"),
        (collection(feature({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 200]]]}, name="b")), "latitude"),
    ],
)
def test_geojson_errors(world, tmp_path, doc, message):
    terrain, georef, _ = world
    with pytest.raises(ObstacleFileError, match=message) as err:
        load_sources(terrain, georef, [write(tmp_path, "bad.geojson", doc)])
    assert "bad.geojson" in str(err.value) and "\n" not in str(err.value)


def test_self_intersecting_polygon_is_refused_by_name(world, tmp_path):
    terrain, georef, _ = world
    bowtie = np.array([[100.0, 100.0], [300.0, 300.0], [300.0, 100.0], [100.0, 300.0]])
    doc = collection(feature({"type": "Polygon", "coordinates": polygon(world, bowtie)}, name="bow"))
    with pytest.raises(ObstacleFileError, match=r"z.geojson: zone 'bow': broken geometry \(Self-intersection"):
        load_sources(terrain, georef, [write(tmp_path, "z.geojson", doc)])


def test_ceiling_below_floor_is_refused(world, tmp_path):
    terrain, georef, _ = world
    doc = collection(
        feature(
            {"type": "Polygon", "coordinates": polygon(world, SQUARE)},
            name="low",
            lower_limit=60,
            upper_limit=50,
            reference="AMSL",
        )
    )
    with pytest.raises(ObstacleFileError, match="zone 'low': its ceiling"):
        load_sources(terrain, georef, [write(tmp_path, "z.geojson", doc)])
    # AGL limits the wrong way round are refused even where the slope under the footprint would leave a solid.
    doc = collection(feature({"type": "Polygon", "coordinates": polygon(world, SQUARE)}, name="agl", lower_limit=10,
                             upper_limit=5))  # fmt: skip
    with pytest.raises(ObstacleFileError, match=r"zone 'agl': its ceiling \(5 m\) must be above its floor \(10 m\)"):
        load_sources(terrain, georef, [write(tmp_path, "z.geojson", doc)])
    # Mixed frames: the floor 30 m above the ground under it, the ceiling 120 m AMSL, below that floor.
    doc = collection(feature({"type": "Polygon", "coordinates": polygon(world, SQUARE)}, name="mixed", lower_limit=30,
                             upper_limit=120, upper_reference="AMSL"))  # fmt: skip
    with pytest.raises(ObstacleFileError, match=r"zone 'mixed': its ceiling .* is not above its floor"):
        load_sources(terrain, georef, [write(tmp_path, "z.geojson", doc)])


def test_missing_and_unreadable_files(world, tmp_path):
    terrain, georef, _ = world
    with pytest.raises(ObstacleFileError, match="no such file"):
        load_sources(terrain, georef, [tmp_path / "none.geojson"])
    with pytest.raises(ObstacleFileError, match="no such file"):
        load_sources(terrain, georef, buildings=[tmp_path / "none.osm"])
    (tmp_path / "bin.geojson").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ObstacleFileError, match="cannot read"):
        load_sources(terrain, georef, [tmp_path / "bin.geojson"])


# ---------------------------------------------------------------- ED-269


def ed269(*features) -> dict:
    return {"title": "test", "features": list(features)}


def ed_feature(name, *volumes) -> dict:
    return {"identifier": f"ID-{name}", "name": name, "restriction": "PROHIBITED", "geometry": list(volumes)}


def test_ed269_polygon_circle_feet_and_unlimited(world, tmp_path):
    terrain, georef, _ = world
    centre = to_lonlat(world, np.array([[600.0, 600.0]]))[0]
    doc = ed269(
        ed_feature(
            "poly",
            {
                "uomDimensions": "FT",
                "lowerLimit": 0,
                "lowerVerticalReference": "AGL",
                "upperLimit": 400,
                "upperVerticalReference": "AGL",
                "horizontalProjection": {"type": "Polygon", "coordinates": polygon(world, SQUARE, HOLE)},
            },
        ),
        ed_feature(
            "circle",
            {
                "uomDimensions": "FT",
                "lowerLimit": 500,
                "lowerVerticalReference": "AMSL",
                "upperLimit": "UNL",
                "upperVerticalReference": "AMSL",
                "horizontalProjection": {"type": "Circle", "center": centre, "radius": 328.084},
            },
            {
                "uomDimensions": "M",
                "lowerLimit": 0,
                "lowerVerticalReference": "AGL",
                "upperLimit": 60,
                "upperVerticalReference": "AGL",
                "horizontalProjection": {"type": "Polygon", "coordinates": polygon(world, SQUARE + 500.0)},
            },
        ),
    )
    path = write(tmp_path, "zones.json", doc)
    assert len(read_zone_file(path)) == 3
    cyl, pr = load_sources(terrain, georef, [path])
    assert pr.names == ("zone 'poly'", "zone 'circle' volume 1")
    assert len(pr.rings(0)) == 2
    low, high = ground_under(terrain, pr.rings(0))
    assert pr.base[0] == pytest.approx(low) and pr.top[0] == pytest.approx(high + 400 * 0.3048)
    assert cyl.count == 1 and 99.9 < cyl.radius[0] < 100.1  # 328.084 ft = 100 m
    assert cyl.base[0] == pytest.approx(500 * 0.3048)
    assert cyl.top[0] == pytest.approx(terrain.max_elevation + UNLIMITED_ABOVE_M)


def test_ed269_bare_feature_list_and_defaults(world, tmp_path):
    """A bare list of features (as some authorities publish); no uom, no references, no upper limit: metres, AGL,
    unlimited."""
    terrain, georef, _ = world
    doc = [ed_feature("bare", {"horizontalProjection": {"type": "Polygon", "coordinates": polygon(world, SQUARE)}})]
    _, pr = load_sources(terrain, georef, [write(tmp_path, "list.json", doc)])
    low, _ = ground_under(terrain, pr.rings(0))
    assert pr.names == ("zone 'bare'",) and pr.base[0] == pytest.approx(low)
    assert pr.top[0] == pytest.approx(terrain.max_elevation + UNLIMITED_ABOVE_M)


def test_ed269_errors(world, tmp_path):
    terrain, georef, _ = world
    bad_uom = ed269(ed_feature("u", {"uomDimensions": "NM", "horizontalProjection": {"type": "Polygon"}}))
    with pytest.raises(ObstacleFileError, match=r"zones\.json: zone 'u': uomDimensions"):
        load_sources(terrain, georef, [write(tmp_path, "zones.json", bad_uom)])
    bad_kind = ed269(ed_feature("k", {"horizontalProjection": {"type": "Ellipse"}}))
    with pytest.raises(ObstacleFileError, match="zone 'k': unsupported horizontalProjection"):
        load_sources(terrain, georef, [write(tmp_path, "zones.json", bad_kind)])
    ring = polygon(world, SQUARE)
    ellipsoid = ed269(
        ed_feature(
            "e", {"lowerVerticalReference": "WGS84", "horizontalProjection": {"type": "Polygon", "coordinates": ring}}
        )
    )
    transformer = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4326+5773", always_xy=True)
    if transformer.transform(24.93, 60.17, 100.0)[2] == 100.0:  # no geoid grid here: refused, not taken as AMSL
        with pytest.raises(ObstacleFileError, match="zone 'e': a WGS84"):
            load_sources(terrain, georef, [write(tmp_path, "zones.json", ellipsoid)])


# ---------------------------------------------------------------- KML


def kml_doc(*placemarks: str) -> str:
    return (
        '<?xml version="1.0" encoding="UTF-8"?><kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
        + "".join(placemarks)
        + "</Document></kml>"
    )


def kml_ring(world, ring, alt) -> str:
    pts = to_lonlat(world, ring)
    pts.append(pts[0])
    return " ".join(f"{lon!r},{lat!r},{alt!r}" for lon, lat in pts)


def placemark(world, name, mode, alt, holes=()) -> str:
    mode_xml = f"<altitudeMode>{mode}</altitudeMode>" if mode else ""
    inner = "".join(
        f"<innerBoundaryIs><LinearRing><coordinates>{kml_ring(world, h, alt)}</coordinates></LinearRing>"
        "</innerBoundaryIs>"
        for h in holes
    )
    return (
        f"<Placemark><name>{name}</name><Polygon>{mode_xml}<outerBoundaryIs><LinearRing><coordinates>"
        f"{kml_ring(world, SQUARE, alt)}</coordinates></LinearRing></outerBoundaryIs>{inner}</Polygon></Placemark>"
    )


def test_kml_altitude_modes(world, tmp_path):
    terrain, georef, _ = world
    text = kml_doc(
        placemark(world, "rel", "relativeToGround", 50.0, holes=[HOLE]),
        placemark(world, "abs", "absolute", 400.0),
        placemark(world, "clamped", None, 0.0),
    )
    path = write(tmp_path, "zones.kml", text)
    _, pr = load_sources(terrain, georef, [path])
    assert pr.names == ("zone 'rel'", "zone 'abs'", "zone 'clamped'")
    assert len(pr.rings(0)) == 2
    np.testing.assert_allclose(pr.rings(0)[0], SQUARE, atol=1e-6)
    low, high = ground_under(terrain, pr.rings(0))
    assert pr.base[0] == pytest.approx(low) and pr.top[0] == pytest.approx(high + 50.0)
    assert pr.base[1] == pytest.approx(low) and pr.top[1] == pytest.approx(400.0)
    assert pr.top[2] == pytest.approx(terrain.max_elevation + UNLIMITED_ABOVE_M)


def test_kml_multigeometry(world, tmp_path):
    terrain, georef, _ = world
    one, two = (kml_ring(world, r, 25.0) for r in (SQUARE, SQUARE + 400.0))
    text = kml_doc(
        "<Placemark><name>pair</name><MultiGeometry>"
        + "".join(
            f"<Polygon><altitudeMode>relativeToGround</altitudeMode><outerBoundaryIs><LinearRing><coordinates>{c}"
            "</coordinates></LinearRing></outerBoundaryIs></Polygon>"
            for c in (one, two)
        )
        + "</MultiGeometry></Placemark>"
    )
    _, pr = load_sources(terrain, georef, [write(tmp_path, "pair.kml", text)])
    assert pr.names == ("zone 'pair' part 0", "zone 'pair' part 1")
    np.testing.assert_allclose(pr.rings(1)[0], SQUARE + 400.0, atol=1e-6)
    _, high = ground_under(terrain, pr.rings(1))
    assert pr.top[1] == pytest.approx(high + 25.0)


def test_kmz(world, tmp_path):
    import zipfile

    terrain, georef, _ = world
    path = tmp_path / "zones.kmz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("doc.kml", kml_doc(placemark(world, "zipped", "relativeToGround", 40.0)))
    _, pr = load_sources(terrain, georef, [path])
    assert pr.names == ("zone 'zipped'",)
    path.write_bytes(b"not a zip")
    with pytest.raises(ObstacleFileError, match="cannot read the file"):
        load_sources(terrain, georef, [path])


def test_kml_errors(world, tmp_path):
    terrain, georef, _ = world
    for text, message in [
        ("", "empty"),
        ("<kml><Document>", "not valid KML"),
        (kml_doc(), "no Placemark polygons"),
        (kml_doc(placemark(world, "m", "sideways", 5.0)), "zone 'm': altitudeMode"),
    ]:
        with pytest.raises(ObstacleFileError, match=message):
            load_sources(terrain, georef, [write(tmp_path, "z.kml", text)])


# ---------------------------------------------------------------- OSM


def write_osm(world, path: Path) -> None:
    """Buildings as closed ways and a multipolygon relation with a hole (pyosmium's writer)."""
    osmium = pytest.importorskip("osmium")
    from osmium.osm.mutable import Node, Relation, Way

    writer = osmium.SimpleWriter(str(path))
    next_id = [1]

    def ring(xy) -> list[int]:
        ids = []
        for lon, lat in to_lonlat(world, xy):
            writer.add_node(Node(id=next_id[0], location=(lon, lat)))
            ids.append(next_id[0])
            next_id[0] += 1
        return [*ids, ids[0]]

    small = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 20.0], [0.0, 20.0]])
    writer.add_way(Way(id=1, nodes=ring(small + 100.0), tags={"building": "yes", "height": "12 m", "name": "Hall"}))
    writer.add_way(Way(id=2, nodes=ring(small + 200.0), tags={"building": "house", "building:levels": "4"}))
    writer.add_way(Way(id=3, nodes=ring(small + 300.0), tags={"building": "yes"}))
    writer.add_way(Way(id=4, nodes=ring(small + 400.0), tags={"building": "no"}))
    writer.add_way(Way(id=5, nodes=ring(small + 500.0), tags={"highway": "service"}))
    writer.add_way(Way(id=6, nodes=ring(small + 9000.0), tags={"building": "yes"}))  # off the map
    writer.add_way(Way(id=7, nodes=ring(SQUARE + 500.0), tags={}))
    writer.add_way(Way(id=8, nodes=ring(HOLE + 500.0), tags={}))
    writer.add_relation(
        Relation(
            id=9,
            members=[("w", 7, "outer"), ("w", 8, "inner")],
            tags={"type": "multipolygon", "building": "yes", "height": "40 ft"},
        )
    )
    writer.close()


@pytest.mark.parametrize("suffix", [".osm", ".osm.pbf"])
def test_osm_ways_relations_and_height_rules(world, tmp_path, suffix):
    terrain, georef, _ = world
    path = tmp_path / f"city{suffix}"
    write_osm(world, path)
    cyl, pr = load_sources(terrain, georef, buildings=[path], default_building_height=7.0)
    assert cyl.count == 0
    by_name = {n: i for i, n in enumerate(pr.names)}
    assert set(by_name) == {"building 'Hall' (way 1)", "building way 2", "building way 3", "building relation 9"}
    heights = {"building 'Hall' (way 1)": 12.0, "building way 2": 12.0, "building way 3": 7.0}
    heights["building relation 9"] = 40 * 0.3048
    for name, h in heights.items():
        p = by_name[name]
        low, high = ground_under(terrain, pr.rings(p))
        assert pr.base[p] == pytest.approx(low) and pr.top[p] == pytest.approx(high + h), name
    rel = by_name["building relation 9"]
    assert len(pr.rings(rel)) == 2
    # OSM stores degrees to 1e-7 (about a centimetre): the corner lands within that of where it was written.
    hall = pr.rings(by_name["building 'Hall' (way 1)"])[0]
    assert np.min(np.hypot(hall[:, 0] - 100.0, hall[:, 1] - 100.0)) < 0.01


def test_osm_broken_buildings_become_their_hulls(world, tmp_path):
    """A self-intersecting way, an unclosed way and a multipolygon whose rings cross: pyosmium assembles none of
    them, so each is kept as the convex hull of its nodes (which holds it) instead of vanishing."""
    osmium = pytest.importorskip("osmium")
    shapely = pytest.importorskip("shapely")
    from osmium.osm.mutable import Node, Relation, Way

    terrain, georef, _ = world
    path = tmp_path / "broken.osm"
    writer = osmium.SimpleWriter(str(path))
    shapes = {
        1: np.array([[100.0, 100.0], [140.0, 140.0], [140.0, 100.0], [100.0, 140.0]]),  # bowtie
        2: np.array([[300.0, 100.0], [340.0, 100.0], [340.0, 140.0], [300.0, 140.0]]),  # left open
        3: np.array([[500.0, 100.0], [560.0, 100.0], [560.0, 160.0], [500.0, 160.0]]),  # relation: outer ...
        4: np.array([[540.0, 140.0], [600.0, 140.0], [600.0, 200.0], [540.0, 200.0]]),  # ... and a crossing inner
    }
    node = 1
    for way, xy in shapes.items():
        ids = []
        for lon, lat in to_lonlat(world, xy):
            writer.add_node(Node(id=node, location=(lon, lat)))
            ids.append(node)
            node += 1
        nodes = ids if way == 2 else [*ids, ids[0]]
        writer.add_way(Way(id=way, nodes=nodes, tags={"building": "yes"} if way < 3 else {}))
    writer.add_relation(
        Relation(id=7, members=[("w", 3, "outer"), ("w", 4, "inner")], tags={"type": "multipolygon", "building": "x"})
    )
    writer.close()
    _, pr = load_sources(terrain, georef, buildings=[path])
    assert set(pr.names) == {"building way 1", "building way 2", "building relation 7"}
    for name, members in (("building way 1", [1]), ("building way 2", [2]), ("building relation 7", [3, 4])):
        got = shapely.Polygon(pr.rings(pr.names.index(name))[0])
        want = shapely.convex_hull(shapely.multipoints(np.concatenate([shapes[m] for m in members])))
        assert got.is_valid and got.symmetric_difference(want).area < 1.0, name  # OSM's 1e-7 degree rounding


def test_osm_without_buildings_and_broken_file(world, tmp_path):
    osmium = pytest.importorskip("osmium")
    from osmium.osm.mutable import Node

    terrain, georef, _ = world
    path = tmp_path / "empty.osm"
    writer = osmium.SimpleWriter(str(path))
    writer.add_node(Node(id=1, location=(24.93, 60.17)))
    writer.close()
    with pytest.raises(ObstacleFileError, match=r"empty\.osm: the file has no buildings"):
        load_sources(terrain, georef, buildings=[path])
    bad = tmp_path / "bad.osm"
    bad.write_text("<osm><node id=", encoding="utf-8")
    with pytest.raises(ObstacleFileError, match=r"bad\.osm: cannot read the OSM file"):
        load_sources(terrain, georef, buildings=[bad])
    (tmp_path / "zero.osm.pbf").write_bytes(b"")
    with pytest.raises(ObstacleFileError, match=r"zero\.osm.pbf: the file is empty"):
        load_sources(terrain, georef, buildings=[tmp_path / "zero.osm.pbf"])


@pytest.mark.parametrize(
    ("text", "metres"),
    [("12", 12.0), ("12.5", 12.5), ("12 m", 12.0), ("12,5m", 12.5), ("40 ft", 12.192), ("10'6\"", 3.2004)],
)
def test_parse_height(text, metres):
    assert parse_height(text) == pytest.approx(metres)


@pytest.mark.parametrize("text", [None, "", "tall", "-3", "0", "12 km"])
def test_parse_height_refuses(text):
    assert parse_height(text) is None


def test_building_height_rule():
    assert building_height({"height": "8", "building:levels": "5"}) == 8.0
    assert building_height({"height": "tall", "building:levels": "5"}) == 15.0
    assert building_height({"building:levels": "x"}, default=9.0) == 9.0
    assert building_height({}) == 10.0


def test_sources_concatenate_in_order(world, tmp_path):
    terrain, georef, _ = world
    a = write(tmp_path, "a.geojson", collection(feature({"type": "Polygon", "coordinates": polygon(world, SQUARE)})))
    b = write(tmp_path, "b.kml", kml_doc(placemark(world, "k", "relativeToGround", 30.0)))
    osm_path = tmp_path / "c.osm"
    write_osm(world, osm_path)
    _, pr = load_sources(terrain, georef, [a, b], [osm_path])
    assert pr.names[:2] == ("feature 0", "zone 'k'") and pr.count == 6
    with pytest.raises(ObstacleFileError, match="default building height"):
        load_sources(terrain, georef, [a], [osm_path], default_building_height=0.0)


def test_amsl_limits_refused_over_an_ellipsoidal_dem(world, tmp_path):
    rasterio = pytest.importorskip("rasterio")
    from affine import Affine

    from uavplan.world.georef import terrain_georef
    from uavplan.world.raster import load_raster, parse_vertical_datum

    terrain0, georef0, _ = world
    e0, n0 = georef0.raster.tiepoint[2:]
    dem = tmp_path / "dem.tif"
    profile = {"driver": "GTiff", "width": SIZE, "height": SIZE, "count": 1, "dtype": "float64", "crs": CRS}
    with rasterio.open(dem, "w", transform=Affine(CELL, 0.0, e0, 0.0, -CELL, n0), **profile) as dst:
        dst.write(terrain0.elevation, 1)
    terrain = load_raster(dem, None, vertical_datum=parse_vertical_datum("ellipsoid"))
    georef = terrain_georef(terrain)
    ring = polygon(world, SQUARE)
    agl = write(tmp_path, "agl.geojson", collection(feature({"type": "Polygon", "coordinates": ring}, upper_limit=60)))
    _, pr = load_sources(terrain, georef, [agl])
    np.testing.assert_allclose(pr.rings(0)[0], SQUARE, atol=1e-6)  # the same map as the fixture's, through rasterio
    doc = collection(feature({"type": "Polygon", "coordinates": ring}, name="a", upper_limit=600, reference="AMSL"))
    with pytest.raises(ObstacleFileError, match="zone 'a': an AMSL limit needs a DEM in heights above mean sea"):
        load_sources(terrain, georef, [write(tmp_path, "amsl.geojson", doc)])
