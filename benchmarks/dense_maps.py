"""Cost throughput on dense maps: brute force (``index="none"``) and the spatial index side by side, one run.

The issue-23 setup: a 400 × 340 synthetic map (smooth hills), K cylinders (K = 8, 100, 1,000, 10,000) with random
centres and radii 1-5, standing 5 m on the ground, so every path (100-200 m above ground) passes over all of them:
none is hit and the brute force tests every pair. ``--paths`` 10-waypoint paths, random (uniform on the map) or
near-optimal (the straight start-goal line, jittered by a few metres), are scored by the numba kernel with and
without the index, in the same process; the totals must agree bit for bit (checked). Printed: paths/s, the
index/brute ratio, the ratio to the 8-cylinder brute force of the same run, and the index's build time and memory.
``--heights mixed`` (5-150 m) or ``tall`` (300 m) puts the cylinders in the paths' way instead (threat terms, hits).
``--obstacles`` picks the kinds: cylinders, prisms (squares as wide as the cylinders) and a mix (half each); every
ratio "idx/x8" is against the brute force with 8 cylinders, measured first in the same run.

``--validity [K ...]`` prints OMPL's motion-validity checks/s instead (K = 8 and 5,000 by default), with and
without the index, in the same run.

``--baseline-src DIR`` also times the 8-cylinder case with another checkout's package (e.g. main's src) in a child
process right after this one, for "today's" throughput.

    .venv/bin/python benchmarks/dense_maps.py [--paths 20000] [--repeat 5] [--baseline-src /work/main/src]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import inspect  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from uavplan.cost import evaluate_paths  # noqa: E402
from uavplan.geometry import Cylinders  # noqa: E402
from uavplan.scenario import Scenario  # noqa: E402

try:  # the --baseline-src child may import a version from before world/ and prisms (issue 22)
    from uavplan.geometry import Prisms
    from uavplan.world.terrain import Terrain
except ImportError:
    Prisms = None  # type: ignore[assignment,misc]
    from uavplan.terrain import Terrain  # type: ignore[no-redef]

WIDTH, HEIGHT = 400, 340
COUNTS = (8, 100, 1_000, 10_000)
KINDS = ("cylinders", "prisms", "mix")


def synthetic_terrain() -> Terrain:
    """Smooth hills of up to ~60 m over a 400 × 340 grid of 1-unit cells."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    elev = 30.0 + 20.0 * np.sin(x / 37.0) * np.cos(y / 29.0) + 10.0 * np.sin((x + y) / 53.0)
    return Terrain(elev, source="synthetic hills")


START = np.array([5.0, 5.0, 150.0])
GOAL = np.array([WIDTH - 5.0, HEIGHT - 5.0, 150.0])


def dense_scenario(terrain: Terrain, k: int, seed: int, heights: str = "low", kind: str = "cylinders") -> Scenario:
    """K random obstacles on ``terrain``, each standing on the ground under its centre, none within 15 m of the
    start or goal; ``heights`` "low" (5 m, under every path), "mixed" (5-150 m) or "tall" (300 m); ``kind``
    "cylinders" (radius 1-5), "prisms" (axis-aligned squares of half-side 1-5) or "mix" (every other one a prism)."""
    rng = np.random.default_rng(seed)
    cx = np.empty(0)
    cy = np.empty(0)
    while cx.shape[0] < k:
        x = rng.uniform(1.0, WIDTH, k)
        y = rng.uniform(1.0, HEIGHT, k)
        far = (np.hypot(x - START[0], y - START[1]) > 15.0) & (np.hypot(x - GOAL[0], y - GOAL[1]) > 15.0)
        cx, cy = np.concatenate([cx, x[far]])[:k], np.concatenate([cy, y[far]])[:k]
    base = terrain.height_at(cx, cy)
    radius = rng.uniform(1.0, 5.0, k)
    height = {"low": np.full(k, 5.0), "mixed": rng.uniform(5.0, 150.0, k), "tall": np.full(k, 300.0)}[heights]
    square = {"cylinders": np.zeros(k, bool), "prisms": np.ones(k, bool), "mix": np.arange(k) % 2 == 1}[kind]
    obstacles = Cylinders.from_rows(np.stack([cx, cy, base, radius, height], axis=1)[~square])
    corners = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    fps = [[np.array([x, y]) + r * corners] for x, y, r in zip(cx[square], cy[square], radius[square], strict=True)]
    extra = {"prisms": Prisms.from_footprints(fps, base[square], height[square])} if Prisms is not None else {}
    return Scenario(name=f"dense-{k}", terrain=terrain, start=START, goal=GOAL, obstacles=obstacles, **extra)


def random_paths(m: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform waypoints over the map, 100-200 m above ground."""
    return np.stack(
        [rng.uniform(1.0, WIDTH, (m, n)), rng.uniform(1.0, HEIGHT, (m, n)), rng.uniform(100.0, 200.0, (m, n))], axis=2
    )


def near_optimal_paths(sc: Scenario, m: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """The straight start-goal line at mid-band, each waypoint jittered by N(0, 3 m) in x, y and z."""
    t = np.arange(1, n + 1) / (n + 1)
    line = sc.start[None, :] + t[:, None] * (sc.goal - sc.start)[None, :]
    w = np.broadcast_to(line, (m, n, 3)) + rng.normal(0.0, 3.0, (m, n, 3))
    w[..., 0] = np.clip(w[..., 0], 1.0, WIDTH)
    w[..., 1] = np.clip(w[..., 1], 1.0, HEIGHT)
    return w


def _rates(sc: Scenario, w: np.ndarray, repeat: int, variants: list[dict[str, str]]) -> list[tuple[float, np.ndarray]]:
    """Best paths/s over ``repeat`` rounds of each variant (keyword arguments of evaluate_paths), and its totals;
    the variants alternate within a round so that the machine's load hits them alike."""
    totals = [evaluate_paths(sc, w, backend="numba", check=False, **kw).total for kw in variants]  # type: ignore[arg-type]
    best = [np.inf] * len(variants)
    for r in range(repeat + 1):  # the first round only warms up
        for v, kw in enumerate(variants):
            t0 = time.perf_counter()
            evaluate_paths(sc, w, backend="numba", check=False, **kw)  # type: ignore[arg-type]
            if r:
                best[v] = min(best[v], time.perf_counter() - t0)
    return [(w.shape[0] / b, t) for b, t in zip(best, totals, strict=True)]


def _worker(paths: int, repeat: int, seed: int) -> dict[str, float]:
    """Brute-force 8-cylinder rates with whatever uavplan is importable (for --baseline-src)."""
    terrain = synthetic_terrain()
    sc = dense_scenario(terrain, 8, seed)
    rng = np.random.default_rng(seed + 1)
    kw = {"index": "none"} if "index" in inspect.signature(evaluate_paths).parameters else {}
    out = {}
    for kind in ("random", "near-optimal"):
        w = random_paths(paths, 10, rng) if kind == "random" else near_optimal_paths(sc, paths, 10, rng)
        out[kind] = _rates(sc, w, repeat, [kw])[0][0]
    return out


def validity_table(
    terrain: Terrain, counts: list[int], checks: int, repeat: int, seed: int, heights: str, kinds: list[str]
) -> None:
    """OMPL's motion validity (compiled batch and one Python call per check) with and without the indexes."""
    import dataclasses

    from uavplan.sampling.validity import ValidityModel
    from uavplan.spatial_index import empty_index

    rng = np.random.default_rng(seed + 2)
    a = np.stack([rng.uniform(1, WIDTH, checks), rng.uniform(1, HEIGHT, checks), rng.uniform(100, 200, checks)], 1)
    b = a + rng.normal(0.0, 20.0, a.shape)  # tree edges of some 30 m
    b[:, 0], b[:, 1] = terrain.clamp(b[:, 0], b[:, 1])
    a[:, 2] += terrain.height_at(a[:, 0], a[:, 1])
    b[:, 2] = np.clip(b[:, 2], 100, 200) + terrain.height_at(b[:, 0], b[:, 1])
    print(f"OMPL validity: {checks} motions (~30 m, 100-200 m above ground), {heights} obstacles, best of {repeat}")
    head = ("obstacles", 16), ("brute batch", 12), ("index batch", 12), ("brute call", 11), ("index call", 11)
    print(" ".join(f"{name:>{width}}" for name, width in head), f"{'valid':>6}")
    for k, kind in [(k, kind) for kind in kinds for k in counts]:
        sc = dense_scenario(terrain, k, seed, heights, kind)
        fast = ValidityModel.of(sc)
        brute = dataclasses.replace(fast, index=empty_index(), prism_index=empty_index())
        rates = []
        for model in (brute, fast):
            model.motions_valid(a[:2], b[:2])
            model.motion_valid(*a[0], *b[0])
        ok = fast.motions_valid(a, b)
        if not np.array_equal(ok, brute.motions_valid(a, b)):
            raise SystemExit(f"validity MISMATCH at K={k}")
        best = [np.inf] * 4
        few = min(checks, 5000)
        for _ in range(repeat):
            for v, model in enumerate((brute, fast)):
                t0 = time.perf_counter()
                model.motions_valid(a, b)
                best[v] = min(best[v], (time.perf_counter() - t0) / checks)
                call = model.motion_valid
                t0 = time.perf_counter()
                for i in range(few):
                    call(*a[i], *b[i])
                best[2 + v] = min(best[2 + v], (time.perf_counter() - t0) / few)
        rates = [1.0 / t for t in best]
        name = f"{k} {kind}"
        print(f"{name:>16} {rates[0]:>12.4g} {rates[1]:>12.4g} {rates[2]:>11.4g} {rates[3]:>11.4g} {ok.mean():>6.2f}")


def main(argv: list[str] | None = None) -> int:
    """Run the table and print it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--heights", choices=("low", "mixed", "tall"), default="low", help="cylinder heights (see above)")
    ap.add_argument("--counts", type=int, nargs="*", default=list(COUNTS))
    ap.add_argument("--obstacles", nargs="*", choices=KINDS, default=list(KINDS), help="obstacle kinds (see above)")
    ap.add_argument("--baseline-src", default=None, help="time the 8-cylinder brute force with this src/ too")
    ap.add_argument("--validity", type=int, nargs="*", default=None, help="OMPL validity table for these K")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(_worker(args.paths, args.repeat, args.seed)))
        return 0
    if args.validity is not None:
        counts = args.validity or [8, 5000]
        validity_table(synthetic_terrain(), counts, args.paths, args.repeat, args.seed, args.heights, args.obstacles)
        return 0

    from uavplan.spatial_index import cost_index, prism_index

    terrain = synthetic_terrain()
    print(
        f"dense_maps: {args.paths} paths of 10 waypoints, 400 x 340 map, {args.heights} obstacles, "
        f"best of {args.repeat}; paths/s; x8: against the brute force with 8 cylinders of this run"
    )
    head = ("obstacles", 16), ("paths", 12), ("brute", 11), ("index", 11), ("idx/brute", 9), ("idx/x8", 7)
    print(" ".join(f"{name:>{width}}" for name, width in head), f"{'build ms':>9} {'MB':>6}")
    brute8: dict[str, float] = {}
    cases = [(8, "cylinders")] + [
        (k, kind) for kind in args.obstacles for k in args.counts if (k, kind) != (8, "cylinders")
    ]
    for k, kind in cases:
        sc = dense_scenario(terrain, k, args.seed, args.heights, kind)
        t0 = time.perf_counter()
        indexes = [cost_index(sc), prism_index(sc)]
        build = (time.perf_counter() - t0) * 1e3
        rng = np.random.default_rng(args.seed + 1)
        for paths in ("random", "near-optimal"):
            w = random_paths(args.paths, 10, rng) if paths == "random" else near_optimal_paths(sc, args.paths, 10, rng)
            (brute, tot_b), (fast, tot_i) = _rates(sc, w, args.repeat, [{"index": "none"}, {"index": "auto"}])
            if not np.array_equal(tot_b, tot_i):
                print(f"MISMATCH {k} {kind} {paths}: {int(np.sum(tot_b != tot_i))} totals differ", file=sys.stderr)
                return 1
            if (k, kind) == (8, "cylinders"):
                brute8[paths] = brute
            grid = "+".join(f"{i.shape[0]}x{i.shape[1]}" for i in indexes if i.enabled) or "none"
            print(
                f"{f'{k} {kind}':>16} {paths:>12} {brute:>11.4g} {fast:>11.4g} {fast / brute:>9.3f} "
                f"{fast / brute8[paths]:>7.3f} {build:>9.2f} {sum(i.nbytes for i in indexes) / 1e6:>6.2f}  "
                f"grid {grid}, feasible {np.isfinite(tot_i).mean():.2f}"
            )
    if args.baseline_src:
        sys.path.insert(0, str(Path(__file__).parent))
        from _versions import importable_src

        env = dict(os.environ, PYTHONPATH=importable_src(args.baseline_src))
        cmd = [sys.executable, __file__, "--worker", "--paths", str(args.paths), "--repeat", str(args.repeat)]
        mine = _worker(args.paths, args.repeat, args.seed)
        base = json.loads(subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout)
        for kind in ("random", "near-optimal"):
            print(
                f"8 cylinders, {kind}: this checkout {mine[kind]:.4g}, baseline {base[kind]:.4g} paths/s "
                f"-> {mine[kind] / base[kind]:.3f}x"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
