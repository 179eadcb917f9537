"""Seconds per run of every registered optimiser at the paper budget (500 x (1 + 200) evaluations), one core.

For each optimiser and n = 10, 20, 30 it prints the mean (and median) seconds per run over the
seeds and where the time goes: the cost kernel, waypoint repair (including re-encoding), decoding
and the rest (the optimiser's own arithmetic and random draws). The shares come from timers
wrapped around the problem's stages, so they add a few microseconds per call.

Baseline measured in the same run: the same ACO_R iteration written the way the MATLAB reference
is structured, one ant at a time (guide, σ over the archive, sampling, decoding and evaluating a
single path), timed over a few iterations and extrapolated to 200. Its decoding is this script's
own numpy copy, so the baseline runs the same code against any version of the package. The paper reports about 13 s
per ACOSRA_R run in MATLAB (its Table 7), printed for reference only (not measured here).

    taskset -c 1 python benchmarks/run_time.py [--dem PATH] [--case 1] [--seeds 3] [--n 10,20,30]
        [--algorithms acosrar,acor,...] [--baseline-iters 3]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from uavplan import encoding, problem  # noqa: E402
from uavplan.cost import evaluate_paths  # noqa: E402
from uavplan.optimisers import available, initial_population, make_optimiser  # noqa: E402
from uavplan.optimisers.aco import rank_weights  # noqa: E402
from uavplan.problem import PathProblem  # noqa: E402
from uavplan.scenario import paper_scenario  # noqa: E402

PAPER_MATLAB_S = {10: 12.93, 20: 15.97, 30: 17.59}  # Table 7, case 1, ACOSRA_R
STAGES = ("cost", "repair", "decode")
_clock: dict[str, float] = dict.fromkeys(STAGES, 0.0)
_active: list[str] = []


def _timed(stage: str, func: Callable[..., Any]) -> Callable[..., Any]:
    """``func`` with its exclusive wall time added to ``_clock[stage]`` (nested stages are not double counted)."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        _active.append(stage)
        try:
            return func(*args, **kwargs)
        finally:
            _active.pop()
            dt = time.perf_counter() - t0
            _clock[stage] += dt
            if _active:  # charge nested time to the inner stage only
                _clock[_active[-1]] -= dt

    return wrapper


def instrument() -> None:
    """Wrap the stages of ``PathProblem`` (whichever of these names the installed version has)."""
    targets = [
        (problem, "evaluate_paths", "cost"),
        (problem, "_cost_terms", "cost"),
        (problem, "repair_waypoints", "repair"),
        (problem, "_repair_exact", "repair"),
        (encoding.SphericalEncoding, "encode", "repair"),
        (encoding.SphericalEncoding, "decode", "decode"),
    ]
    for owner, name, stage in targets:
        if hasattr(owner, name):
            setattr(owner, name, _timed(stage, getattr(owner, name)))


def decode_one(enc: Any, x: np.ndarray) -> np.ndarray:
    """One decision vector -> (n, 3) waypoints, numpy, step by step (the baseline's own copy, so that it
    measures the same code whichever version of the package is installed)."""
    n = enc.n
    r, psi, phi = x[:n], x[n : 2 * n], x[2 * n :]
    horiz = r * np.cos(psi)
    dx, dy = (
        (horiz * np.sin(phi), horiz * np.cos(phi))
        if enc.phi_axis == "reference"
        else (horiz * np.cos(phi), horiz * np.sin(phi))
    )
    dz = r * np.sin(psi)
    out = np.empty((n, 3))
    p = enc.start.astype(np.float64).copy()
    lo = np.array([enc.x_range[0], enc.y_range[0], enc.z_range[0]])
    hi = np.array([enc.x_range[1], enc.y_range[1], enc.z_range[1]])
    for j in range(n):
        p = np.clip(p + np.array([dx[j], dy[j], dz[j]]), lo, hi)
        out[j] = p
    return out


def per_ant_acor(prob: PathProblem, iterations: int, rng: np.random.Generator) -> float:
    """Seconds for ``iterations`` of ACO_R written one ant at a time (the baseline)."""
    k, xi, q = 500, 0.6, 0.2
    init = initial_population(prob, k, rng)
    order = np.argsort(init.f, kind="stable")
    archive, fitness = init.x[order], init.f[order]
    p = rank_weights(k, q)
    cum = np.cumsum(p)
    t0 = time.perf_counter()
    for _ in range(iterations):
        new_x = np.empty_like(archive)
        new_f = np.empty(k)
        for a in range(k):
            guide = int(np.searchsorted(cum, rng.random() * cum[-1]))
            guide = min(guide, k - 1)
            sigma = xi * np.abs(archive - archive[guide]).sum(axis=0) / (k - 1)
            x = np.clip(archive[guide] + sigma * rng.standard_normal(prob.dim), prob.lower, prob.upper)
            wp = decode_one(prob.encoding, x)
            new_x[a] = x
            new_f[a] = evaluate_paths(prob.scenario, wp[None], check=False).total[0]
        merged_x, merged_f = np.vstack([archive, new_x]), np.concatenate([fitness, new_f])
        keep = np.argsort(merged_f, kind="stable")[:k]
        archive, fitness = merged_x[keep], merged_f[keep]
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--dem", default=None)
    ap.add_argument("--case", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--n", default="10,20,30", help="comma-separated waypoint counts")
    ap.add_argument("--algorithms", default="", help="comma-separated names (default: every registered one)")
    ap.add_argument("--baseline-iters", type=int, default=3, help="0 skips the per-ant baseline")
    args = ap.parse_args()
    budget = 500 * 201
    # The evaluation-budget optimisers; OMPL's planners run on a time budget (benchmarks/vs_ompl.py).
    names = [a for a in args.algorithms.split(",") if a] or available(evaluation_budget=True)
    ns = [int(v) for v in args.n.split(",")]
    # Warm up numba's compiled kernels (cached on disk after the first run), every code path and the
    # one-off imports (cma pulls in scipy.stats, seconds): none of that belongs to a run.
    warm = PathProblem(paper_scenario(args.case, 10, args.dem))
    for name in names:
        make_optimiser(name, pop_size=20).run(warm, 200, np.random.default_rng(0))
    instrument()
    print(f"paper:{args.case}, budget {budget} evaluations (500 x (1 + 200)), one core, seeds 1..{args.seeds}")
    head = f"{'n':>3} {'algorithm':>9} {'mean s':>7} {'median s':>8} {'cost':>5} {'repair':>6} {'decode':>6}"
    print(head + f" {'rest':>5} {'mean best':>10} {'per-ant s':>9} {'speed-up':>8} {'MATLAB s':>8}")
    for n in ns:
        sc = paper_scenario(args.case, n, args.dem)
        base = float("nan")
        if args.baseline_iters > 0:
            base = per_ant_acor(PathProblem(sc), args.baseline_iters, np.random.default_rng(0))
            base *= 200 / args.baseline_iters
        for name in names:
            times, bests = [], []
            for key in STAGES:
                _clock[key] = 0.0
            for seed in range(1, args.seeds + 1):
                res = make_optimiser(name).run(PathProblem(sc), budget, np.random.default_rng(seed))
                times.append(res.wall_time)
                bests.append(res.cost)
            mean, median = float(np.mean(times)), float(np.median(times))
            total = float(np.sum(times))
            shares = [_clock[s] / total for s in STAGES]
            rest = 1.0 - sum(shares)
            matlab = f"{PAPER_MATLAB_S[n]:.2f}" if name == "acosrar" and args.case == 1 else "-"
            speed = f"{base / mean:.1f}x" if base == base else "-"
            print(
                f"{n:>3} {name:>9} {mean:>7.3f} {median:>8.3f} "
                + " ".join(f"{100 * s:>{w}.0f}%" for s, w in zip([*shares, rest], (4, 5, 5, 4), strict=True))
                + f" {float(np.mean(bests)):>10.1f} {base:>9.2f} {speed:>8} {matlab:>8}",
                flush=True,
            )


if __name__ == "__main__":
    main()
