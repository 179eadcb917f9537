"""Time to draw the figures of a dense map: ``fly.png`` (plot_flight) and a plan's 3-D and top views, one run.

The map is ``tests/test_dwa_dense.py``'s: ``--count`` cylinders and as many prisms (squares, Ls, holed squares),
2 to 150 m tall, on a 360 x 160 hills map; a 20 s DWA flight along its weaving path. Each figure is drawn
and saved to PNG ``--repeat`` times (best kept). ``--baseline-src DIR`` draws the same in a child process with
another checkout's package, and the ratios are printed.

    MPLBACKEND=Agg .venv/bin/python benchmarks/dense_plots.py [--count 5000] [--baseline-src /tmp/base/src]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))  # the dense map of test_dwa_dense


def measure(count: int, repeat: int) -> dict[str, float]:
    """Best seconds per figure, drawn and saved."""
    from test_dwa_dense import _dense, _path

    from uavplan import plotting
    from uavplan.local import MovingObstacles, simulate
    from uavplan.local.plots import plot_flight

    sc = _dense(count, 1)
    flight = simulate(sc, _path(sc), MovingObstacles(), time_limit=20.0)
    points = flight.path.points
    figures = {
        "fly.png": lambda out: plot_flight(flight, out),
        "plan 3-D": lambda out: plotting.plot_3d(sc, points[::20], points, out),
        "plan top": lambda out: plotting.plot_top(sc, points[::20], points, out),
    }
    best: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, draw in figures.items():
            best[name] = float("inf")
            for k in range(repeat):
                tic = time.perf_counter()
                draw(Path(tmp) / f"{k}.png")
                best[name] = min(best[name], time.perf_counter() - tic)
    return best


def main(argv: list[str] | None = None) -> int:
    """Print the times (and the baseline's, with the ratios)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--baseline-src", default=None)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    here = measure(args.count, args.repeat)
    if args.worker:
        print(json.dumps(here))
        return 0
    base = None
    if args.baseline_src:
        sys.path.insert(0, str(HERE))
        from _versions import importable_src

        env = dict(os.environ, PYTHONPATH=importable_src(args.baseline_src))
        cmd = [sys.executable, __file__, "--worker", "--count", str(args.count), "--repeat", str(args.repeat)]
        done = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
        base = json.loads(done.stdout.strip().splitlines()[-1])
    print(f"{args.count} cylinders and {args.count} prisms:")
    for name, seconds in here.items():
        line = f"  {name:9} {seconds:7.2f} s"
        if base is not None:
            line += f"   baseline {base[name]:7.2f} s   -> {base[name] / seconds:.1f}x faster"
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
