"""Best-known cost of every paper case and n: the lowest flight cost any planner reached in the given results.

Reads ``result.json`` files (``uavplan plan --out``), JSON-lines files of run records
(``uavplan experiment``'s ``results.jsonl``, ``benchmarks/vs_ompl.py``'s output), folders holding
either (searched recursively), and study stores (``--store``, through ``uavplan.study.store.Store``
when that module is installed). Every candidate's path is re-scored with the flight cost on its
paper case, so a stale or edited record cannot set a best; a record whose stated cost differs
from the re-scored one is reported. Writes ``case,n,cost,algorithm,source,path`` (the path as
JSON, start to goal, z above ground; floats written by repr read back exactly).

    python benchmarks/best_known.py results/ runs/ [--store study.db] [--out results/best_known.csv]
    python benchmarks/best_known.py results/ --run de:10 --run acosrar:10 --cases 1-9 --n 10 --seeds 1

``--previous results/best_known.csv`` keeps an earlier file's paths as candidates (re-scored like the
others, so a best whose source is gone is not lost) and prints how far each cell's best moved.

``--run ALG:LEVEL`` first makes long runs (LEVEL × the paper budget) of registered optimisers and
appends them to ``--runs-out`` (resumable), which is then read with the other sources.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavplan.cost import evaluate_paths
from uavplan.scenario import paper_scenario

_PAPER = re.compile(r"^paper:(\d)$")


@dataclass(frozen=True)
class Candidate:
    """One run's best path on a paper case."""

    case: int
    n: int
    cost: float | None  # as the record states it
    algorithm: str
    source: str
    path: list[list[float]]  # start, waypoints, goal (z above ground)


def _case_of(scenario: Any) -> int | None:
    name = scenario.get("name") if isinstance(scenario, dict) else scenario
    m = _PAPER.match(str(name))
    return int(m.group(1)) if m else None


def _from_record(rec: dict[str, Any], source: str) -> Candidate | None:
    """A candidate from a result.json dict or a JSON-lines run record (None when it is not a paper run)."""
    case = rec.get("case") if isinstance(rec.get("case"), int) else _case_of(rec.get("scenario"))
    path = rec.get("path")
    if case is None or not path or rec.get("cost") is None:
        return None
    n = len(path) - 2
    algo = str(rec.get("label") or rec.get("algorithm") or "?")
    if rec.get("level", 1) != 1:
        algo = f"{algo} ({rec['level']}x)"
    return Candidate(case, n, float(rec["cost"]), algo, source, path)


def from_files(paths: list[Path]) -> Iterator[Candidate]:
    """Candidates of result.json and JSON-lines files, folders searched recursively."""
    for p in paths:
        if p.is_dir():
            files = sorted([*p.rglob("result.json"), *p.rglob("*.jsonl")])
            yield from from_files(files)
            continue
        text = p.read_text(encoding="utf-8")
        if p.suffix == ".json":
            cand = _from_record(json.loads(text), str(p))
            if cand is not None:
                yield cand
            continue
        for i, line in enumerate(text.splitlines(), 1):
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:  # a truncated last line of an interrupted run
                continue
            cand = _from_record(rec, f"{p}:{i}")
            if cand is not None:
                yield cand


def from_previous(path: Path | None) -> Iterator[Candidate]:
    """Candidates of an earlier best_known.csv (its paths, re-scored like every other candidate)."""
    if path is None:
        return
    with path.open(newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            path = json.loads(row["path"])
            yield Candidate(int(row["case"]), int(row["n"]), float(row["cost"]), row["algorithm"], row["source"], path)


def moved(old: dict[tuple[int, int], float], best: dict[tuple[int, int], tuple[float, Candidate]]) -> None:
    """Print, per cell, the earlier best-known cost, the new one and the change in %."""
    print(f"{'case':>4} {'n':>3} {'old best':>12} {'new best':>12} {'change %':>9}  new holder")
    for key, (cost, c) in sorted(best.items()):
        was = old.get(key, math.inf)
        change = 100.0 * (cost / was - 1.0) if math.isfinite(was) else math.nan
        print(f"{key[0]:>4} {key[1]:>3} {was:>12.3f} {cost:>12.3f} {change:>9.3f}  {c.algorithm} ({c.source})")


def from_stores(paths: list[Path]) -> Iterator[Candidate]:
    """Candidates of study stores (``uavplan.study.store.Store(path).records()``)."""
    if not paths:
        return
    try:
        from uavplan.study.store import Store  # type: ignore[import-not-found,unused-ignore]
    except ImportError:
        sys.exit("error: --store needs uavplan.study.store, which this installation does not have")
    for p in paths:
        for r in Store(p).records():
            if r.case is not None and r.feasible and math.isfinite(r.cost):
                yield Candidate(r.case, r.waypoints, r.cost, r.label or r.algorithm, f"{p}:{r.run_id}", r.path)


def best_known(cands: Iterator[Candidate], dem: str | None = None) -> dict[tuple[int, int], tuple[float, Candidate]]:
    """The lowest re-scored cost per (case, n); a stated cost that differs from it is reported on stderr."""
    best: dict[tuple[int, int], tuple[float, Candidate]] = {}
    scenarios: dict[tuple[int, int], Any] = {}
    for c in cands:
        key = (c.case, c.n)
        if key not in scenarios:
            scenarios[key] = paper_scenario(c.case, c.n, dem)
        wps = np.asarray(c.path, dtype=np.float64)[1:-1]
        cost = float(evaluate_paths(scenarios[key], wps[None]).total[0])
        if c.cost is not None and not math.isclose(cost, c.cost, rel_tol=1e-9, abs_tol=1e-9):
            print(f"warning: {c.source}: stated cost {c.cost!r}, re-scored {cost!r}", file=sys.stderr)
        if math.isfinite(cost) and (key not in best or cost < best[key][0]):
            best[key] = (cost, c)
    return best


def write_csv(best: dict[tuple[int, int], tuple[float, Candidate]], out: Path) -> None:
    """``case,n,cost,algorithm,source,path`` sorted by case and n."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["case", "n", "cost", "algorithm", "source", "path"])
        for (case, n), (cost, c) in sorted(best.items()):
            w.writerow([case, n, repr(cost), c.algorithm, c.source, json.dumps(c.path)])


def read_best_known(path: Path) -> dict[tuple[int, int], float]:
    """``results/best_known.csv`` as {(case, n): cost}: the report's own reader."""
    from uavplan.study.report import read_best_known as read

    return read(path)


def long_runs(specs: list[str], cases: list[int], ns: list[int], seeds: int, out: Path, dem: str | None) -> None:
    """Run ``ALG:LEVEL`` (LEVEL × the paper budget, population 500) on every case, n and seed, appending to ``out``.

    Cells already in ``out`` are skipped, so an interrupted call resumes.
    """
    from uavplan.optimisers import make_optimiser
    from uavplan.planner import make_problem

    done = set()
    if out.is_file():
        for line in out.read_text(encoding="utf-8").splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue
            done.add((r["algorithm"], r["level"], r["scenario"], r["waypoints"], r["seed"]))
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("a", encoding="utf-8") as fh:
        for spec in specs:
            algo, _, level_text = spec.partition(":")
            level = int(level_text or 1)
            for case in cases:
                for n in ns:
                    problem = make_problem(paper_scenario(case, n, dem))
                    for seed in range(1, seeds + 1):
                        if (algo, level, f"paper:{case}", n, seed) in done:
                            continue
                        res = make_optimiser(algo, pop_size=500).run(
                            problem, level * 500 * 201, np.random.default_rng(seed)
                        )
                        rec = {
                            "algorithm": algo,
                            "level": level,
                            "scenario": f"paper:{case}",
                            "waypoints": n,
                            "seed": seed,
                            "cost": res.cost if math.isfinite(res.cost) else None,
                            "wall_time_s": res.wall_time,
                            "path": problem.path_points(res.x).tolist(),
                        }
                        fh.write(json.dumps(rec) + "\n")
                        fh.flush()
                        print(f"{algo} {level}x paper:{case} n={n} seed {seed}: {res.cost:.1f} ({res.wall_time:.1f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sources", nargs="*", type=Path, help="result.json / .jsonl files or folders")
    ap.add_argument("--store", action="append", type=Path, default=[], help="a study store (repeatable)")
    ap.add_argument("--out", type=Path, default=Path("results/best_known.csv"))
    ap.add_argument("--dem", default=None)
    ap.add_argument("--previous", type=Path, default=None, help="an earlier best_known.csv: its paths are candidates")
    ap.add_argument("--run", action="append", default=[], help="first run ALG:LEVEL long runs (e.g. de:10)")
    ap.add_argument("--cases", default="1-9", help="cases of --run, e.g. 1-9 or 1,5,9")
    ap.add_argument("--n", default="10", help="waypoint counts of --run, e.g. 10,20,30")
    ap.add_argument("--seeds", type=int, default=1, help="seeds 1..K of --run")
    ap.add_argument("--runs-out", type=Path, default=Path("results/long_runs.jsonl"), help="where --run appends")
    args = ap.parse_args()
    if args.run:
        lo, _, hi = args.cases.partition("-")
        cases = list(range(int(lo), int(hi) + 1)) if hi else [int(c) for c in args.cases.split(",")]
        long_runs(args.run, cases, [int(v) for v in args.n.split(",")], args.seeds, args.runs_out, args.dem)
        args.sources.append(args.runs_out)
    missing = [str(p) for p in args.sources if not p.exists()]
    if missing:
        sys.exit(f"error: no such file or folder: {', '.join(missing)}")
    old = read_best_known(args.previous) if args.previous is not None else {}
    cands = [*from_previous(args.previous), *from_files(args.sources), *from_stores(args.store)]
    best = best_known(iter(cands), args.dem)
    write_csv(best, args.out)
    if args.previous is not None:
        moved(old, best)
    print(f"{'case':>4} {'n':>3} {'best cost':>12}  algorithm")
    for (case, n), (cost, c) in sorted(best.items()):
        print(f"{case:>4} {n:>3} {cost:>12.3f}  {c.algorithm}")
    print(f"wrote {args.out} ({len(best)} case/n cells)")


if __name__ == "__main__":
    main()
