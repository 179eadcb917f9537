"""Wall time and peak memory of the ``uavplan`` command as a user runs it (fresh processes, one core).

Rows (medians over ``--repeat`` runs):

- ``--help``;
- ``plan --scenario paper:1 --out DIR`` with the numba cache warm (cold process, as every CLI call is);
- the same on 2 cores (the child's affinity set to CPUs 0 and 1 whatever ``taskset`` pinned this script to),
  as a user's machine runs it: the PNGs are drawn in a second process (``uavplan.figure_worker``);
- the same without ``--out`` (no figures, no files);
- ``plan --out`` on a first run: an empty numba cache (``NUMBA_CACHE_DIR`` pointed at a new folder), as
  right after installation without ``uavplan warmup``;
- ``uavplan warmup`` on an empty cache (the README's installation step; the first plan after it is a
  warm-cache one);
- ``cost --json`` on ``--cost-paths`` random paths of n = 10 from a CSV of repr floats (paths/s end to end);
- ``experiment`` on a 2-worker grid (peak RSS summed over the processes is not measured; the largest one is).

The baseline measured in the same run is Python's own start-up (``python -c pass``), printed with
every row's ratio to it. Peak RSS is the child's ``ru_maxrss``. The last row, measured once and
untimed, is the peak of the proportional set size (PSS, shared pages counted once) of ``plan --out``
summed over the command and any descendants, sampled every 20 ms. Run under ``taskset -c N`` to measure on one core,
``taskset -c N,M`` for two. Compare two versions by running
this script once per version (``PYTHONPATH=/path/to/other/src``) back to back, or better with
``--baseline-src /path/to/other/src``: every row then alternates the two versions run by run and
prints both medians and their ratio.

Both versions' ``.pyc`` files are written before anything is timed (as an installation has them,
also where ``PYTHONDONTWRITEBYTECODE`` is set).

``--cost-stages`` times only the ``cost --json`` run: end to end (paths/s, peak RSS) and split into its
stages (imports, DEM, numba's first cache load, parsing, cost, JSON), each version in fresh processes.

``--figure-stages`` times only the figures of ``plan --out`` (paper:1, seed 1), each version in fresh processes:
importing ``uavplan.plotting``, view3d.png, top.png, convergence.png and view.html one by one, in the order
``write_plan`` makes them (wall and CPU seconds).

    taskset -c 1 python benchmarks/cli_time.py [--repeat 3] [--cost-paths 100000] [--grid] [--baseline-src DIR]
    taskset -c 1 python benchmarks/cli_time.py --cost-stages [--baseline-src DIR] [--repeat 5]
``--compile-stages`` times numba's compilation on an empty cache (``NUMBA_CACHE_DIR`` a new folder per run) of
``plan --scenario paper:1 --out DIR`` and of ``uavplan warmup``, each run in a fresh process with the command called
in-process: per kernel the CPU seconds of its first compilation (the kernels it calls included), their sum, the
command's wall and CPU time, and how many signatures were compiled (every dispatcher, numba's own included).

    taskset -c 1 python benchmarks/cli_time.py --figure-stages [--baseline-src DIR] [--repeat 7]
    taskset -c 1 python benchmarks/cli_time.py --compile-stages [--baseline-src DIR] [--repeat 3]
"""

from __future__ import annotations

import argparse
import itertools
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _versions import importable_src

BIN = Path(sys.executable).with_name("uavplan")


def _tree_rss_mb(root: int, pss: bool = False) -> float:
    """Resident memory of ``root`` and its descendants now (Linux /proc), MB; ``pss``: proportional set size."""
    parent: dict[int, int] = {}
    rss: dict[int, float] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            parent[int(entry.name)] = int(stat[1])
            rss[int(entry.name)] = int(stat[21]) * os.sysconf("SC_PAGE_SIZE") / 2**20
        except (OSError, IndexError, ValueError):
            continue
    tree, frontier = {root}, [root]
    while frontier:
        kids = [pid for pid, pp in parent.items() if pp == frontier[-1]]
        frontier.pop()
        tree.update(kids)
        frontier.extend(kids)
    if pss:
        return sum(_pss_mb(pid) for pid in tree)
    return sum(rss.get(pid, 0.0) for pid in tree)


def _pss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return 0.0


def tree_pss_peak(cmd: list[str], env: dict[str, str]) -> float:
    """Peak PSS (MB) of a command and its descendants together, sampled every 20 ms (the run is not timed)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ, **env})
    peak = 0.0
    while proc.poll() is None:
        peak = max(peak, _tree_rss_mb(proc.pid, pss=True))
        time.sleep(0.02)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed")
    return peak


#: CPU seconds (user + system) of every child :func:`run` waited for, in order: on a shared machine the CPU
#: time of a single-threaded command varies far less than its wall time (the compare table prints both).
CPU_SECONDS: list[float] = []


#: The cores of the "2 cores" rows: the child may use them whatever this script was pinned to with taskset.
TWO_CORES = set(range(min(2, os.cpu_count() or 1)))


def run(
    cmd: list[str], env: dict[str, str] | None = None, tree: bool = False, cores: set[int] | None = None
) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB) of one child process (with ``tree``: of it and its workers together).

    ``cores``: the CPUs the child runs on, instead of this process's own.
    """
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env={**os.environ, **(env or {})},
        preexec_fn=(lambda: os.sched_setaffinity(0, cores)) if cores else None,
    )
    peak = 0.0
    if tree:
        while proc.poll() is None:
            peak = max(peak, _tree_rss_mb(proc.pid))
            time.sleep(0.05)
        code = proc.returncode
    else:
        _, status, usage = os.wait4(proc.pid, 0)
        code, peak = os.waitstatus_to_exitcode(status), usage.ru_maxrss / 1024.0
        CPU_SECONDS.append(usage.ru_utime + usage.ru_stime)
    wall = time.perf_counter() - t0
    if code != 0:
        err = proc.stderr.read().decode() if proc.stderr else ""
        raise SystemExit(f"{' '.join(cmd)} failed: {err}")
    return wall, peak


def median_of(
    cmd: list[str],
    repeat: int,
    env: dict[str, str] | None = None,
    fresh: bool = False,
    cores: set[int] | None = None,
) -> tuple[float, float]:
    """Median wall time and the largest peak RSS over ``repeat`` runs (``fresh``: each with an empty numba cache)."""
    walls, rss = [], []
    for _ in range(repeat):
        cache = tempfile.mkdtemp(prefix="numba-cache-") if fresh else None
        try:
            w, r = run(cmd, {**(env or {}), **({"NUMBA_CACHE_DIR": cache} if cache else {})}, cores=cores)
        finally:
            if cache:
                shutil.rmtree(cache, ignore_errors=True)
        walls.append(w)
        rss.append(r)
    return float(np.median(walls)), float(max(rss))


def write_paths(path: Path, m: int) -> None:
    """``m`` random decoded paths of n = 10 on paper:1 as a waypoint CSV, written by a child process.

    Not in this process: a child forked from a large parent would count the parent's pages in its peak RSS.
    """
    subprocess.run([sys.executable, __file__, "--write-paths", str(path), str(m)], check=True)


def _write_paths(path: Path, m: int) -> None:
    from uavplan.problem import PathProblem
    from uavplan.scenario import paper_scenario

    problem = PathProblem(paper_scenario(1, 10))
    w = problem.encoding.decode(problem.sample_uniform(m, np.random.default_rng(0)))
    ids = np.repeat(np.arange(m), 10).tolist()
    xyz = w.reshape(-1, 3).tolist()
    with path.open("w") as fh:  # repr floats (16-17 digits), as uavplan's own files are written
        fh.write("path,x,y,z\n")
        fh.writelines(f"{i},{x!r},{y!r},{z!r}\n" for i, (x, y, z) in zip(ids, xyz, strict=True))


STAGES = (
    "import uavplan.cli",
    "import cost, pathio",
    "scenario + DEM",
    "numba load (tiny file)",
    "read CSV",
    "cost",
    "JSON text",
    "write",
)


def _cost_stages(csv: Path) -> None:
    """The ``cost --json`` command's steps one by one, printing their seconds (run in a fresh child process)."""
    import tempfile as tf

    t = [time.perf_counter()]
    import uavplan.cli  # noqa: F401

    t.append(time.perf_counter())
    from uavplan.cost import evaluate_grouped
    from uavplan.pathio import read_waypoint_table
    from uavplan.scenario import resolve_scenario, with_safety_options

    t.append(time.perf_counter())
    sc = with_safety_options(resolve_scenario("paper:1"), None, None)
    t.append(time.perf_counter())
    with tf.TemporaryDirectory() as tmp:  # a two-row file: numba's import and first cache load, no parsing
        tiny = Path(tmp) / "tiny.csv"
        tiny.write_text("path,x,y,z\n" + "\n".join(csv.open().read(4096).splitlines()[1:3]) + "\n")
        read_waypoint_table(tiny, sc.terrain, start=sc.start, goal=sc.goal)
    t.append(time.perf_counter())
    table = read_waypoint_table(csv, sc.terrain, start=sc.start, goal=sc.goal)
    t.append(time.perf_counter())
    res = evaluate_grouped(sc, table.points, table.starts, table.counts)
    t.append(time.perf_counter())
    if hasattr(res, "json_text"):
        text = res.json_text(table.ids)
    else:
        text = ("\n".join(res.json_lines(table.ids)) + "\n").encode()
    t.append(time.perf_counter())
    with open(os.devnull, "wb") as fh:
        fh.write(text)
    t.append(time.perf_counter())
    print(" ".join(f"{b - a:.6f}" for a, b in itertools.pairwise(t)))


def cost_stages(args: argparse.Namespace) -> None:
    """End-to-end ``cost --json`` (paths/s, RSS) and its stages, for this version and ``--baseline-src``."""
    tmp = Path(tempfile.mkdtemp(prefix="uavplan-cost-"))
    csv = tmp / "paths.csv"
    write_paths(csv, args.cost_paths)
    envs = version_envs(args.baseline_src)
    cmd = [str(BIN), "cost", "-s", "paper:1", "-w", str(csv), "--json"]
    child = [sys.executable, __file__, "--stages-child", str(csv)]
    for env in envs.values():
        run(cmd, env)  # warm the numba caches
    walls: dict[str, list[float]] = {k: [] for k in envs}
    rss: dict[str, list[float]] = {k: [] for k in envs}
    stages: dict[str, list[list[float]]] = {k: [] for k in envs}
    for _ in range(args.repeat):
        for name, env in envs.items():
            w, r = run(cmd, env)
            walls[name].append(w)
            rss[name].append(r)
            out = subprocess.run(child, env={**os.environ, **env}, capture_output=True, text=True, check=True)
            stages[name].append([float(v) for v in out.stdout.split()])
    py, _ = median_of([sys.executable, "-c", "pass"], 5)
    names = list(envs)
    print(f"cost --json on {args.cost_paths} paths of n = 10, medians of {args.repeat} (python -c pass: {py:.3f} s)")
    print(f"{'':<26}" + "".join(f"{n:>12}" for n in names) + ("   new/base" if len(names) == 2 else ""))

    def line(label: str, vals: list[float], fmt: str = "{:>12.3f}") -> None:
        ratio = f"   {vals[1] / vals[0]:>8.2f}" if len(vals) == 2 and vals[0] else ""
        print(f"{label:<26}" + "".join(fmt.format(v) for v in vals) + ratio)

    med = {n: float(np.median(walls[n])) for n in names}
    line("end to end s", [med[n] for n in names])
    line("paths/s end to end", [args.cost_paths / med[n] for n in names], "{:>12,.0f}")
    line("peak RSS MB", [max(rss[n]) for n in names], "{:>12.0f}")
    print("stages (in-process, s):")
    for i, label in enumerate(STAGES):
        line(f"  {label}", [float(np.median([s[i] for s in stages[n]])) for n in names])
    shutil.rmtree(tmp, ignore_errors=True)


FIGURE_STAGES = ("import uavplan.plotting", "view3d.png", "top.png", "convergence.png", "view.html")


def _figure_stages(out: Path) -> None:
    """The figures of ``plan --out`` one by one after planning paper:1, printing wall and CPU seconds of each."""
    from uavplan.planner import plan_path
    from uavplan.scenario import resolve_scenario

    plan = plan_path(resolve_scenario("paper:1"))
    res, sc = plan.result, plan.scenario
    doc = plan.to_dict()
    title = f"{sc.name} · {res.algorithm} · n = {sc.n_waypoints} · cost {res.cost:.1f}"
    history = [(res.algorithm, res.history_evaluations.astype(float), res.history)]
    wall, cpu = [time.perf_counter()], [time.process_time()]

    def mark() -> None:
        wall.append(time.perf_counter())
        cpu.append(time.process_time())

    from uavplan import plotting

    mark()
    plotting.plot_3d(sc, plan.points_abs, plan.flight_path, out / "view3d.png", title)
    mark()
    plotting.plot_top(sc, plan.points_abs, plan.flight_path, out / "top.png", title)
    mark()
    plotting.plot_convergence(history, out / "convergence.png", title)
    mark()
    from uavplan.view import write_plan_view

    write_plan_view(sc, doc, out / "view.html")
    mark()
    print(" ".join(f"{b - a:.6f}" for a, b in itertools.pairwise(wall)))
    print(" ".join(f"{b - a:.6f}" for a, b in itertools.pairwise(cpu)))


def figure_stages(args: argparse.Namespace) -> None:
    """The figure stages of ``plan --out`` for this version and ``--baseline-src``, alternating run by run."""
    tmp = Path(tempfile.mkdtemp(prefix="uavplan-figures-"))
    envs = version_envs(args.baseline_src)
    wall: dict[str, list[list[float]]] = {k: [] for k in envs}
    cpu: dict[str, list[list[float]]] = {k: [] for k in envs}
    for i in range(args.repeat + 1):  # the first round warms the numba caches and the page cache; not counted
        for name, env in envs.items():
            out = tmp / f"{name}{i}"
            out.mkdir()
            child = [sys.executable, __file__, "--figures-child", str(out)]
            res = subprocess.run(child, env={**os.environ, **env}, capture_output=True, text=True, check=True)
            w, c = ([float(v) for v in line.split()] for line in res.stdout.strip().splitlines()[-2:])
            if i:
                wall[name].append(w)
                cpu[name].append(c)
    names = list(envs)
    print(f"plan --out figures of paper:1, seed 1: medians of {args.repeat} fresh processes per version")
    head = "".join(f"{n + ' wall':>12}{n + ' CPU':>11}" for n in names)
    print(f"{'stage (s)':<26}{head}" + ("  new/base wall  new/base CPU" if len(names) == 2 else ""))
    for i, label in enumerate([*FIGURE_STAGES, "all figures"]):

        def med(runs: list[list[float]], i: int = i) -> float:
            return float(np.median([sum(r) if i == len(FIGURE_STAGES) else r[i] for r in runs]))

        vals = [(med(wall[n]), med(cpu[n])) for n in names]
        ratio = f"{vals[1][0] / vals[0][0]:>15.2f}{vals[1][1] / vals[0][1]:>14.2f}" if len(vals) == 2 else ""
        print(f"{label:<26}" + "".join(f"{w:>12.3f}{c:>11.3f}" for w, c in vals) + ratio)
    shutil.rmtree(tmp, ignore_errors=True)


def _compile_stages(argv: list[str]) -> None:
    """``uavplan ARGV`` in this process, timing each top-level numba compilation (child of :func:`compile_stages`)."""
    import json

    from numba.core import dispatcher

    seconds: dict[str, float] = {}
    signatures = [0]
    compile_for_args, compile_one = dispatcher.Dispatcher._compile_for_args, dispatcher.Dispatcher.compile

    def timed(self: Any, *args: Any, **kws: Any) -> Any:
        tic = time.process_time()
        try:
            return compile_for_args(self, *args, **kws)
        finally:
            name = f"{self.py_func.__module__.rsplit('.', 1)[-1]}.{self.py_func.__name__}"
            seconds[name] = seconds.get(name, 0.0) + time.process_time() - tic

    def counted(self: Any, sig: Any) -> Any:
        before = len(self.overloads)
        try:
            return compile_one(self, sig)
        finally:
            signatures[0] += len(self.overloads) - before

    dispatcher.Dispatcher._compile_for_args = timed  # type: ignore[method-assign]
    dispatcher.Dispatcher.compile = counted  # type: ignore[method-assign]
    from uavplan.cli import app

    wall, cpu = time.perf_counter(), time.process_time()
    try:
        app(argv)
    except SystemExit as exc:
        if exc.code:
            raise
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    print(json.dumps({"kernels": seconds, "wall": wall, "cpu": cpu, "signatures": signatures[0]}))


def compile_stages(args: argparse.Namespace) -> None:
    """numba's compile seconds per kernel on an empty cache, for ``plan --out`` and ``warmup``, alternating versions."""
    import json

    envs = version_envs(args.baseline_src)
    names = list(envs)
    tmp = Path(tempfile.mkdtemp(prefix="uavplan-compile-"))
    commands = (("plan --scenario paper:1 --out DIR", ["plan", "--scenario", "paper:1"]), ("warmup", ["warmup"]))
    for label, argv in commands:
        runs: dict[str, list[dict[str, Any]]] = {n: [] for n in names}
        for i in range(args.repeat):
            for name, env in envs.items():
                cache = tempfile.mkdtemp(prefix="numba-cache-")
                extra = ["--out", str(tmp / f"{name}{i}")] if argv[0] == "plan" else []
                child = [sys.executable, __file__, "--compile-child", json.dumps([*argv, *extra])]
                try:
                    res = subprocess.run(
                        child, env={**os.environ, **env, "NUMBA_CACHE_DIR": cache}, capture_output=True, text=True
                    )
                finally:
                    shutil.rmtree(cache, ignore_errors=True)
                if res.returncode:
                    raise SystemExit(f"{label} ({name}) failed: {res.stderr}")
                runs[name].append(json.loads(res.stdout.strip().splitlines()[-1]))
        print(f"\n{label}, empty numba cache: medians of {args.repeat} fresh processes per version (CPU s)")
        print(f"{'':<38}" + "".join(f"{n:>10}" for n in names) + ("   new/base" if len(names) == 2 else ""))

        def line(text: str, vals: list[float], fmt: str = "{:>10.3f}") -> None:
            ratio = f"   {vals[1] / vals[0]:>8.2f}" if len(vals) == 2 and vals[0] else ""
            print(f"{text:<38}" + "".join(fmt.format(v) for v in vals) + ratio)

        kernels = sorted(
            {k for n in names for r in runs[n] for k in r["kernels"]},
            key=lambda k: -max(float(np.median([r["kernels"].get(k, 0.0) for r in runs[n]])) for n in names),
        )
        for k in kernels:
            line(f"  {k}", [float(np.median([r["kernels"].get(k, 0.0) for r in runs[n]])) for n in names])
        line("compile, all kernels", [float(np.median([sum(r["kernels"].values()) for r in runs[n]])) for n in names])
        line("command CPU", [float(np.median([r["cpu"] for r in runs[n]])) for n in names])
        line("command wall", [float(np.median([r["wall"] for r in runs[n]])) for n in names])
        line("signatures compiled", [float(np.median([r["signatures"] for r in runs[n]])) for n in names], "{:>10.0f}")
    shutil.rmtree(tmp, ignore_errors=True)


def version_envs(baseline_src: str | None) -> dict[str, dict[str, str]]:
    """The environment of each measured version: "new" and, given ``baseline_src``, "base" from it.

    Without a baseline, "new" keeps the caller's PYTHONPATH (to measure another version, set it).
    """
    single_threaded = {"MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    if not baseline_src:
        return {"new": single_threaded}
    base = {**single_threaded, "PYTHONPATH": importable_src(baseline_src)}
    return {"base": base, "new": {**single_threaded, "PYTHONPATH": ""}}


def compile_bytecode(baseline_src: str | None) -> None:
    """Write the .pyc files of the measured versions first, as a user's installation has them.

    Under ``PYTHONDONTWRITEBYTECODE`` (set on some machines) every process would otherwise compile
    the sources it imports again, 0.05-0.1 s of each measured call and more for an edited tree.
    """
    import uavplan

    trees = [*uavplan.__path__, *([baseline_src] if baseline_src else [])]
    subprocess.run([sys.executable, "-m", "compileall", "-q", *map(str, trees)], check=True, stdout=subprocess.DEVNULL)


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cost-paths", type=int, default=100_000)
    ap.add_argument("--grid", action="store_true", help="also time a 2-worker experiment grid (slow)")
    ap.add_argument("--baseline-src", default=None, help="src folder of another version to alternate with")
    ap.add_argument("--cost-stages", action="store_true", help="only the cost --json run, split into its stages")
    ap.add_argument("--write-paths", nargs=2, metavar=("CSV", "M"), help=argparse.SUPPRESS)
    ap.add_argument("--stages-child", metavar="CSV", help=argparse.SUPPRESS)
    ap.add_argument("--figure-stages", action="store_true", help="only the figures of plan --out, stage by stage")
    ap.add_argument("--figures-child", metavar="DIR", help=argparse.SUPPRESS)
    ap.add_argument("--compile-stages", action="store_true", help="only numba's compile time per kernel, empty cache")
    ap.add_argument("--compile-child", metavar="ARGV", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.write_paths:  # the child modes, run by the parent ones below
        _write_paths(Path(args.write_paths[0]), int(args.write_paths[1]))
        return
    if args.stages_child:
        _cost_stages(Path(args.stages_child))
        return
    if args.figures_child:
        _figure_stages(Path(args.figures_child))
        return
    if args.compile_child:
        import json

        _compile_stages(json.loads(args.compile_child))
        return
    compile_bytecode(args.baseline_src)
    if args.cost_stages:
        cost_stages(args)
        return
    if args.figure_stages:
        figure_stages(args)
        return
    if args.compile_stages:
        compile_stages(args)
        return
    if args.baseline_src:
        compare(args)
        return
    env = version_envs(None)["new"]
    tmp = Path(tempfile.mkdtemp(prefix="uavplan-cli-"))
    base, _ = median_of([sys.executable, "-c", "pass"], max(5, args.repeat))
    cpus = len(os.sched_getaffinity(0))
    print(f"uavplan = {BIN}; {cpus} usable CPUs; python start-up baseline {base:.3f} s (median)")
    print(f"{'command':<44} {'median s':>9} {'x python':>9} {'peak RSS MB':>12}")

    def row(label: str, wall: float, rss: float, extra: str = "") -> None:
        print(f"{label:<44} {wall:>9.3f} {wall / base:>9.1f} {rss:>12.0f} {extra}", flush=True)

    row("uavplan --help", *median_of([str(BIN), "--help"], max(5, args.repeat), env))
    plan = [str(BIN), "plan", "--scenario", "paper:1"]
    run([*plan, "--iters", "2"], env)  # make sure the numba cache is warm
    row("plan paper:1 --out (warm numba cache)", *median_of([*plan, "--out", str(tmp / "o")], args.repeat, env))
    if len(TWO_CORES) == 2:
        out2 = [*plan, "--out", str(tmp / "o2")]
        row("plan paper:1 --out (warm cache, 2 cores)", *median_of(out2, args.repeat, env, cores=TWO_CORES))
    row("plan paper:1, no --out (warm numba cache)", *median_of(plan, args.repeat, env))
    row("plan paper:1 --out, first run (empty cache)", *median_of([*plan, "--out", str(tmp / "f")], 1, env, True))
    row("uavplan warmup (empty cache)", *median_of([str(BIN), "warmup"], 1, env, True))
    csv = tmp / "paths.csv"
    write_paths(csv, args.cost_paths)
    wall, rss = median_of([str(BIN), "cost", "--scenario", "paper:1", "--waypoints", str(csv), "--json"], 1, env)
    row(f"cost --json, {args.cost_paths} paths", wall, rss, f"{args.cost_paths / wall:,.0f} paths/s")
    pss = tree_pss_peak([*plan, "--out", str(tmp / "m")], env)
    print(f"{'plan paper:1 --out, PSS of all its processes':<44} {'':>9} {'':>9} {pss:>12.0f} (peak, sampled)")
    if args.grid:
        grid = [str(BIN), "experiment", "-a", "acosrar,pso", "-s", "paper:1", "--seeds", "2", "--jobs", "2"]
        wall, rss = run([*grid, "--out", str(tmp / "g")], env, tree=True)
        row("experiment 2 algs x 2 seeds, --jobs 2", wall, rss, "(RSS: all processes together, sampled)")
    shutil.rmtree(tmp, ignore_errors=True)


def compare(args: argparse.Namespace) -> None:
    """Each row for the baseline version and the installed one, alternating run by run."""
    envs = version_envs(args.baseline_src)
    env_old, env_new = envs["base"], envs["new"]
    tmp = Path(tempfile.mkdtemp(prefix="uavplan-cli-"))
    plan = [str(BIN), "plan", "--scenario", "paper:1"]
    for env in (env_old, env_new):
        run([*plan, "--iters", "2"], env)  # warm numba caches of both versions
    csv = tmp / "paths.csv"
    write_paths(csv, args.cost_paths)
    rows: list[
        tuple[str, list[str], int, bool, set[int] | None]
    ] = [  # label, command, repeat, empty numba cache, the CPUs the command runs on (None: this script's)
        ("uavplan --help", [str(BIN), "--help"], max(5, args.repeat), False, None),
        ("plan paper:1 --out (warm numba cache)", [*plan, "--out", str(tmp / "o")], args.repeat, False, None),
        ("plan paper:1, no --out (warm numba cache)", plan, args.repeat, False, None),
        ("plan paper:1 --out, first run (empty cache)", [*plan, "--out", str(tmp / "f")], 1, True, None),
        ("uavplan warmup (empty cache)", [str(BIN), "warmup"], 1, True, None),
        (
            f"cost --json, {args.cost_paths} paths",
            [str(BIN), "cost", "-s", "paper:1", "-w", str(csv), "--json"],
            1,
            False,
            None,
        ),
    ]
    if len(TWO_CORES) == 2:
        rows.insert(
            2,
            (
                "plan paper:1 --out (warm cache, 2 cores)",
                [*plan, "--out", str(tmp / "o2")],
                args.repeat,
                False,
                TWO_CORES,
            ),
        )
    print(f"{len(os.sched_getaffinity(0))} usable CPUs")
    print(
        f"{'command':<44} {'baseline s':>10} {'new s':>8} {'new/base':>8} {'base RSS MB':>11} {'new RSS MB':>10} "
        f"{'base CPU s':>10} {'new CPU s':>9} {'CPU new/base':>12}"
    )
    for label, cmd, repeat, fresh, cores in rows:
        if cmd[1] == "warmup" and not _has_warmup(env_old):
            w, r = median_of(cmd, 1, env_new, fresh)
            print(f"{label:<44} {'(none)':>10} {w:>8.3f} {'':>8} {'':>11} {r:>10.0f}", flush=True)
            continue
        old_w, new_w, old_r, new_r, old_c, new_c = [], [], [], [], [], []
        for _ in range(repeat):
            w, r = median_of(cmd, 1, env_old, fresh, cores)
            old_w.append(w)
            old_r.append(r)
            old_c.append(CPU_SECONDS[-1])
            w, r = median_of(cmd, 1, env_new, fresh, cores)
            new_w.append(w)
            new_r.append(r)
            new_c.append(CPU_SECONDS[-1])
        mo, mn = float(np.median(old_w)), float(np.median(new_w))
        co, cn = float(np.median(old_c)), float(np.median(new_c))
        n = args.cost_paths
        rate = f"  paths/s {n / mo:,.0f} -> {n / mn:,.0f}" if label.startswith("cost") else ""
        print(
            f"{label:<44} {mo:>10.3f} {mn:>8.3f} {mn / mo:>8.2f} {max(old_r):>11.0f} {max(new_r):>10.0f} "
            f"{co:>10.3f} {cn:>9.3f} {cn / co:>12.2f}{rate}",
            flush=True,
        )
    old_p, new_p = (tree_pss_peak([*plan, "--out", str(tmp / "m")], env) for env in (env_old, env_new))
    label = "plan paper:1 --out, PSS of all its processes"
    print(f"{label:<44} {'':>10} {'':>8} {new_p / old_p:>8.2f} {old_p:>11.0f} {new_p:>10.0f} (peak, sampled)")
    shutil.rmtree(tmp, ignore_errors=True)


def _has_warmup(env: dict[str, str]) -> bool:
    """Whether the version on ``env``'s PYTHONPATH has the ``warmup`` command."""
    src = env.get("PYTHONPATH") or str(Path(__file__).resolve().parents[1] / "src")
    return (Path(src) / "uavplan" / "warmup.py").is_file()


if __name__ == "__main__":
    main()
