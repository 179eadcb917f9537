"""Load time of OSM buildings (``uavplan.world.readers.load_buildings``) from a generated extract of 10,000
buildings, against pyosmium's own area assembly of the same file (the baseline, measured in the same run), and
the prisms count and time per 1,000 buildings at 1,000 and 10,000 buildings.

The extract is written with pyosmium's writer into a temporary folder: a grid of buildings over a 3 km map in
UTM 35N (Helsinki), rectangles of 4-8 vertices, every tenth a multipolygon relation with a courtyard (a hole),
heights from ``height``, ``building:levels`` or neither. The map's ground has smooth hills, so the AGL rule
samples real relief. Rows are medians over ``--repeat`` runs.

    python benchmarks/osm_load.py [--buildings 10000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

CRS = "EPSG:32635"
CELL = 5.0
SIZE_M = 3000.0


def world() -> tuple[object, object, object]:
    """A 3 km metric map in UTM 35N with hills, its Georef, and the pyproj transformer to it."""
    from pyproj import Transformer

    from uavplan.world.georef import CrsGeoref, RasterGeoref, map_grid
    from uavplan.world.terrain import Terrain

    fwd = Transformer.from_crs("EPSG:4326", CRS, always_xy=True)
    e0, n0 = (round(float(v)) for v in fwd.transform(24.90, 60.19))
    n = int(SIZE_M / CELL)
    yy, xx = np.mgrid[0:n, 0:n] * CELL
    elev = 10.0 + 30.0 * np.exp(-((xx - 1200.0) ** 2 + (yy - 1500.0) ** 2) / (2 * 600.0**2))
    terrain = Terrain(elev, source="bench", cell_size_m=CELL, metric=True)
    return terrain, CrsGeoref(RasterGeoref(CRS, (0.0, 0.0, e0, n0), (CELL, CELL)), map_grid(terrain)), fwd


def write_extract(path: Path, count: int, fwd: object, seed: int = 0) -> None:
    """``count`` buildings on a grid over the map, written with pyosmium (nodes, ways, relations)."""
    import osmium
    from osmium.osm.mutable import Node, Relation, Way

    rng = np.random.default_rng(seed)
    e0, n0 = fwd.transform(24.90, 60.19)  # type: ignore[attr-defined]
    side = int(np.ceil(np.sqrt(count)))
    pitch = (SIZE_M - 100.0) / side
    writer = osmium.SimpleWriter(str(path))
    node_id, way_id = 1, 1

    def ring(cx: float, cy: float, w: float, h: float, k: int) -> list[int]:
        nonlocal node_id
        # k vertices on the rectangle's outline (4: its corners; more: extra points along its edges)
        t = np.linspace(0.0, 4.0, k, endpoint=False)
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]], dtype=float)
        pts = corners[t.astype(int)] + (t % 1.0)[:, None] * (corners[t.astype(int) + 1] - corners[t.astype(int)])
        x = cx + pts[:, 0] * w / 2
        y = cy + pts[:, 1] * h / 2
        lon, lat = fwd.transform(e0 + x, n0 - y, direction="INVERSE")  # type: ignore[attr-defined]
        ids = []
        for a, b in zip(lon, lat, strict=True):
            writer.add_node(Node(id=node_id, location=(float(a), float(b))))
            ids.append(node_id)
            node_id += 1
        return [*ids, ids[0]]

    for i in range(count):
        cx = 50.0 + (i % side + 0.5) * pitch
        cy = 50.0 + (i // side + 0.5) * pitch
        w, h = rng.uniform(0.3, 0.7, 2) * pitch
        tags = {"building": "yes"}
        kind = i % 3
        if kind == 0:
            tags["height"] = f"{rng.uniform(6, 40):.1f}"
        elif kind == 1:
            tags["building:levels"] = str(int(rng.integers(1, 12)))
        if i % 10 == 0:
            outer = ring(cx, cy, w, h, int(rng.integers(4, 9)))
            inner = ring(cx, cy, w / 3, h / 3, 4)
            writer.add_way(Way(id=way_id, nodes=outer, tags={}))
            writer.add_way(Way(id=way_id + 1, nodes=inner, tags={}))
            members = [("w", way_id, "outer"), ("w", way_id + 1, "inner")]
            writer.add_relation(Relation(id=i + 1, members=members, tags={"type": "multipolygon", **tags}))
            way_id += 2
        else:
            writer.add_way(Way(id=way_id, nodes=ring(cx, cy, w, h, int(rng.integers(4, 9))), tags=tags))
            way_id += 1
    writer.close()


def osmium_areas(path: Path) -> int:
    """The baseline: pyosmium's area assembly of every building, each ring's locations read once."""
    import osmium

    n = 0
    processor = osmium.FileProcessor(str(path)).with_areas(osmium.filter.KeyFilter("building"))
    for obj in processor.with_filter(osmium.filter.KeyFilter("building")):
        if isinstance(obj, osmium.osm.Area):
            for outer in obj.outer_rings():
                n += sum(1 for _ in outer)
    return n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--buildings", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    from uavplan.world.readers import load_buildings
    from uavplan.world.readers.osm import read_buildings

    terrain, georef, fwd = world()
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for count in sorted({1000, args.buildings}):
            path = Path(tmp) / f"city_{count}.osm.pbf"
            write_extract(path, count, fwd)
            base, read, full = [], [], []
            prisms = 0
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                osmium_areas(path)
                t1 = time.perf_counter()
                read_buildings(path, terrain, georef)  # type: ignore[arg-type]
                t2 = time.perf_counter()
                prisms = load_buildings(terrain, georef, path).count  # type: ignore[arg-type]
                t3 = time.perf_counter()
                base.append(t1 - t0)
                read.append(t2 - t1)
                full.append(t3 - t2)
            b, r, f = (statistics.median(v) for v in (base, read, full))
            rows.append((count, path.stat().st_size, prisms, b, r, f))
    print(f"{'buildings':>9} {'pbf KB':>7} {'prisms':>6} {'osmium s':>9} {'read s':>7} {'load s':>7} "
          f"{'load/osmium':>11} {'s per 1000':>10}")  # fmt: skip
    for count, size, prisms, b, r, f in rows:
        line = f"{count:9d} {size / 1024:7.0f} {prisms:6d} {b:9.3f} {r:7.3f} {f:7.3f}"
        print(f"{line} {f / b:11.1f} {f / count * 1000:10.3f}")
    if len(rows) == 2:
        (c0, *_, f0), (c1, *_, f1) = rows
        print(f"scaling: {c1 / c0:.0f}x the buildings take {f1 / f0:.1f}x the time")


if __name__ == "__main__":
    main()
