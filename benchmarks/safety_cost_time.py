"""Time of one batched cost evaluation with and without the safety constraints (issue 9).

5000 repaired random paths (the optimisers' initial population) of the default scenario and of paper:3, scored
with the paper's model and with margin 5 m + ground clearance 100 m, numba and numpy backends. Best of 5.

    nice -n 10 .venv/bin/python benchmarks/safety_cost_time.py
"""

from __future__ import annotations

import time

import numpy as np

from uavplan.cost import evaluate_paths
from uavplan.problem import PathProblem
from uavplan.scenario import default_scenario, paper_scenario


def main() -> None:
    for base in (default_scenario(), paper_scenario(3)):
        problem = PathProblem(base)
        w = problem.encoding.decode(problem.sample_initial(5000, np.random.default_rng(4)))
        configs = {
            "paper model": base.with_safety(obstacle_margin=0.0, ground_clearance=None),
            "margin 5, clearance 100": base.with_safety(obstacle_margin=5.0, ground_clearance=100.0),
        }
        for name, sc in configs.items():
            for backend in ("numba", "numpy"):
                evaluate_paths(sc, w[:10], backend=backend)  # compile, envelopes
                best = np.inf
                for _ in range(5):
                    tic = time.perf_counter()
                    res = evaluate_paths(sc, w, backend=backend)
                    best = min(best, time.perf_counter() - tic)
                print(
                    f"{base.name:8} {name:24} {backend:6} {best * 1e3:8.1f} ms / 5000 paths "
                    f"(feasible {res.feasible.mean():.3f})"
                )


if __name__ == "__main__":
    main()
