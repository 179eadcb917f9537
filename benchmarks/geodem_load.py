"""Load time and peak RSS of a 3601 x 3601 geographic DEM (a synthetic 1-arc-second EPSG:4326 tile, int16 like
SRTM / GLO-30, smooth hills) read by ``uavplan.world.raster`` cropped to a 3 km mission, against the whole tile
read and reprojected the same way (the baseline, measured in the same run).

Each measurement is a fresh process (``ru_maxrss`` is a process's peak); rows are medians over ``--repeat`` runs
alternating the two kinds. Python + uavplan + rasterio imported alone is printed too, so that the peaks read as
what loading adds. The tile is written once to ``--tile`` (default /tmp/uavplan_geodem_3601.tif), tiled
512 x 512 and DEFLATE-compressed like a Copernicus COG (``--striped`` writes it in strips, like a converted .hgt).

    python benchmarks/geodem_load.py [--repeat 5] [--tile PATH] [--striped]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

SIZE = 3601
LAT0, LON0 = 47.0, 8.0  # the tile's north-west corner: N46E008 (its south-west name)
START = (46.52, 8.47)  # lat, lon: 3 km apart, in the tile's middle
GOAL = (46.50, 8.50)

CHILD = """
import json, resource, sys, time
t0 = time.perf_counter()
from uavplan.world.raster import load_raster
import rasterio  # noqa: F401
t1 = time.perf_counter()
kind, path = sys.argv[1], sys.argv[2]
points = json.loads(sys.argv[3])
if kind == "imports":
    terrain = None
else:
    terrain = load_raster(path, [(lon, lat) for lat, lon in points] if kind == "crop" else None)
t2 = time.perf_counter()
shape = None if terrain is None else list(terrain.elevation.shape)
rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
cell = None if terrain is None else terrain.cell_size_m
print(json.dumps({"load_s": t2 - t1, "import_s": t1 - t0, "rss_mb": rss_mb, "shape": shape, "cell_m": cell}))
"""


def write_tile(path: Path, striped: bool) -> None:
    """The synthetic tile: a few broad Gaussian hills (200-2200 m) on a 1" grid, int16."""
    import rasterio
    from rasterio.transform import from_origin

    rng = np.random.default_rng(0)
    axis = np.arange(SIZE, dtype=np.float32)
    z = np.full((SIZE, SIZE), 400.0, dtype=np.float32)
    for _ in range(12):
        cy, cx = rng.uniform(0, SIZE, 2)
        s = np.float32(rng.uniform(200, 900))
        amp = np.float32(rng.uniform(200, 1800))
        # Separable bumps: the outer product of two 1-D Gaussians.
        gy = np.exp(-0.5 * ((axis - cy) / s) ** 2)
        gx = np.exp(-0.5 * ((axis - cx) / s) ** 2)
        z += amp * np.outer(gy, gx)
    profile = {
        "driver": "GTiff",
        "width": SIZE,
        "height": SIZE,
        "count": 1,
        "dtype": "int16",
        "crs": "EPSG:4326",
        # Pixel centres on whole arc-seconds, as SRTM tiles: the corner is half a pixel outside.
        "transform": from_origin(LON0 - 0.5 / 3600, LAT0 + 0.5 / 3600, 1 / 3600, 1 / 3600),
        "nodata": -32768,
        "compress": "deflate",
    }
    if not striped:
        profile.update(tiled=True, blockxsize=512, blockysize=512)
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(np.round(z).astype(np.int16), 1)


def measure(kind: str, tile: Path) -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, kind, str(tile), json.dumps([START, GOAL])],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--tile", type=Path, default=Path("/tmp/uavplan_geodem_3601.tif"))
    ap.add_argument("--striped", action="store_true")
    ap.add_argument("--write-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.write_only:
        write_tile(args.tile, args.striped)
        return
    if not args.tile.is_file():
        # In a child: Linux keeps a forked parent's peak RSS in the child's ru_maxrss, so this process stays small.
        cmd = [sys.executable, __file__, "--write-only", "--tile", str(args.tile)]
        subprocess.run([*cmd, "--striped"] if args.striped else cmd, check=True)
    runs: dict[str, list[dict[str, float]]] = {"imports": [], "crop": [], "whole": []}
    measure("crop", args.tile)  # the page cache warm for both kinds alike
    for _ in range(args.repeat):
        for kind in runs:
            runs[kind].append(measure(kind, args.tile))
    med = {k: {m: statistics.median(r[m] for r in v) for m in ("load_s", "rss_mb")} for k, v in runs.items()}
    shape = {k: v[0]["shape"] for k, v in runs.items()}
    print(f"tile {args.tile} ({SIZE} x {SIZE}, int16, EPSG:4326, {'striped' if args.striped else 'tiled 512'})")
    print(f"mission {START} -> {GOAL}; medians of {args.repeat} fresh processes each")
    print(f"{'':26s} {'load s':>8s} {'peak RSS MB':>12s}  map")
    print(f"{'imports only':26s} {'-':>8s} {med['imports']['rss_mb']:12.1f}")
    for k, label in (("crop", "cropped to the mission"), ("whole", "whole tile (baseline)")):
        cell = runs[k][0]["cell_m"]
        print(f"{label:26s} {med[k]['load_s']:8.3f} {med[k]['rss_mb']:12.1f}  {shape[k]} cells of {cell} m")
    base = med["imports"]["rss_mb"]
    print(
        f"ratio whole / crop: time {med['whole']['load_s'] / med['crop']['load_s']:.1f}x, peak RSS "
        f"{med['whole']['rss_mb'] / med['crop']['rss_mb']:.2f}x; added to the imports' peak: crop "
        f"{med['crop']['rss_mb'] - base:.1f} MB, whole tile {med['whole']['rss_mb'] - base:.1f} MB"
    )


if __name__ == "__main__":
    main()
