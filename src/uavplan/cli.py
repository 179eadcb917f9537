"""The ``uavplan`` command line."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from .errors import UavplanError

if TYPE_CHECKING:  # numpy and the optimisers load only in the commands that need them (fast --help)
    from .optimisers.base import Progress

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="UAV path planning over terrain: flight cost, ACOSRA_R and other optimisers, DWA.",
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

ScenarioOpt = Annotated[
    str, typer.Option("--scenario", "-s", help="paper:1 ... paper:9, 'default', or a TOML scenario file.")
]
DemOpt = Annotated[
    Path | None, typer.Option("--dem", help="ChrismasTerrain.tif for the paper scenarios (else $UAVPLAN_DATA_DIR).")
]


@app.command()
def cost(
    waypoints: Annotated[Path, typer.Option("--waypoints", "-w", help="CSV with header path,x,y,z (z above ground).")],
    scenario: ScenarioOpt = "default",
    dem: DemOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="One JSON object per path, one per line.")] = False,
) -> None:
    """Evaluate the flight cost of the paths in a waypoint CSV."""
    from .cost import evaluate_grouped
    from .pathio import read_waypoint_table
    from .scenario import resolve_scenario

    sc = resolve_scenario(scenario, dem=dem)
    table = read_waypoint_table(waypoints, sc.terrain)
    res = evaluate_grouped(sc, table.points, table.starts, table.counts)
    if as_json:
        typer.echo("\n".join(res.json_lines(table.ids)))
        return
    ordered = [{"path": pid, **res.row(i)} for i, pid in enumerate(table.ids.tolist())]
    _print_cost_table(sc.name, ordered)


def _print_cost_table(title: str, rows: list[dict[str, object]]) -> None:
    from rich.console import Console
    from rich.table import Table

    def fmt(v: object) -> str:
        return "inf" if v is None else f"{v:.3f}" if isinstance(v, float) else str(v)

    table = Table(title=f"flight cost on {title}")
    for col in ("path", "total", "length", "threat", "altitude", "smoothness", "feasible"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(*(fmt(r[c]) for c in ("path", "total", "length", "threat", "altitude", "smoothness", "feasible")))
    Console().print(table)


@app.command()
def scenarios(
    scenario: Annotated[str | None, typer.Argument(help="Show one scenario in full.")] = None,
    dem: DemOpt = None,
) -> None:
    """List the built-in scenarios, or describe one."""
    from .scenario import PAPER_CASES, resolve_scenario

    if scenario is None:
        typer.echo("default    synthetic hills (no file needed), 6 cylinders")
        for case, spec in PAPER_CASES.items():
            typer.echo(
                f"paper:{case}    {len(spec['obstacles'])} cylinders, start {spec['start']}, goal {spec['goal']}"
            )
        return
    typer.echo(json.dumps(resolve_scenario(scenario, dem=dem).describe(), indent=2))


def _parse_params(items: list[str] | None) -> dict[str, object]:
    """``key=value`` pairs; values parsed as JSON when they can be (numbers, true/false), else kept as text."""
    from .errors import ParameterError

    out: dict[str, object] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ParameterError(f"--param expects key=value, got '{item}'")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


@app.command()
def plan(
    scenario: ScenarioOpt = "default",
    waypoints: Annotated[int | None, typer.Option("--waypoints", "-n", help="Interior waypoints (default 10).")] = None,
    algorithm: Annotated[str, typer.Option("--algorithm", "-a", help="See 'uavplan algorithms'.")] = "acosrar",
    pop: Annotated[int, typer.Option("--pop", help="Population / archive size.")] = 500,
    iters: Annotated[int | None, typer.Option("--iters", help="Iterations after the initial population.")] = None,
    evals: Annotated[
        int | None, typer.Option("--evals", help="Budget in fitness evaluations (overrides --iters).")
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the random generator.")] = 1,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Folder for path.csv, result.json, figures.")] = None,
    dem: DemOpt = None,
    profile: Annotated[str, typer.Option("--profile", help="paper (default) or code (the authors' MATLAB).")] = "paper",
    smoothing: Annotated[
        str, typer.Option("--smoothing", help="auto (csaps, else bspline), csaps, bspline or none.")
    ] = "auto",
    param: Annotated[list[str] | None, typer.Option("--param", "-p", help="Optimiser parameter key=value.")] = None,
    figures: Annotated[bool, typer.Option("--figures/--no-figures", help="Write the PNG figures.")] = True,
) -> None:
    """Plan a path with an optimiser, verify its smoothed flight path and write the results."""
    from .errors import ParameterError
    from .planner import budget_for, plan_path, write_plan
    from .scenario import resolve_scenario

    if smoothing not in ("auto", "csaps", "bspline", "none"):
        raise ParameterError(f"--smoothing must be auto, csaps, bspline or none, got '{smoothing}'")
    sc = resolve_scenario(scenario, waypoints, dem)
    budget = budget_for(pop, iters, evals)
    with _progress(budget) as callback:
        result = plan_path(
            sc,
            algorithm,
            pop_size=pop,
            iterations=iters,
            evaluations=evals,
            seed=seed,
            profile=profile,
            params=_parse_params(param),
            smoothing=smoothing,  # type: ignore[arg-type]
            callback=callback,
        )
    res = result.result
    terms = res.info.get("terms", {})
    typer.echo(f"scenario {sc.name} (n = {sc.n_waypoints}), {res.algorithm}, seed {seed}, profile {profile}")
    if res.feasible:
        typer.echo(
            f"best cost {res.cost:.3f}  (length {terms['length']:.3f}, threat {terms['threat']:.3f}, "
            f"altitude {terms['altitude']:.3f}, smoothness {terms['smoothness']:.3f})  feasible"
        )
    else:
        typer.echo("best cost inf: no feasible path found")
    typer.echo(f"evaluations {res.evaluations} / {res.budget}, iterations {res.iterations}, time {res.wall_time:.2f} s")
    safety = result.flight.report()
    chosen = safety["flight_path"]
    poly = safety["polyline"]
    typer.echo(
        f"flight path: {chosen} ({safety['smoothing']}); min clearance to obstacles "
        f"{poly['min_obstacle_clearance']:.1f} m, to ground {poly['min_ground_clearance']:.1f} m (polyline)"
    )
    if safety["why_polyline"] and safety["smoothing"] != "none":
        typer.echo("  smoothed curve not offered: " + "; ".join(safety["why_polyline"]))
    if out is not None:
        files = write_plan(result, out, figures=figures)
        typer.echo(f"wrote {', '.join(str(p) for p in files.values())}")


class _progress:
    """A rich progress bar on a terminal (iteration, evaluations, best cost); silent when piped."""

    def __init__(self, budget: int) -> None:
        self.budget = budget
        self.bar: object | None = None

    def __enter__(self) -> Callable[[Progress], None] | None:
        if not sys.stderr.isatty():
            return None
        from rich.console import Console
        from rich.progress import BarColumn, TextColumn, TimeElapsedColumn
        from rich.progress import Progress as Bar

        bar = Bar(
            TextColumn("[bold]{task.fields[it]:>4} it"),
            BarColumn(),
            TextColumn("{task.completed:>8.0f}/{task.total:.0f} evals"),
            TextColumn("best {task.fields[best]}"),
            TimeElapsedColumn(),
            console=Console(stderr=True),
            transient=True,
        )
        task = bar.add_task("plan", total=self.budget, it=0, best="-")
        bar.start()
        self.bar = bar

        def update(p: object) -> None:
            best = getattr(p, "best_cost", float("inf"))
            bar.update(
                task,
                completed=getattr(p, "evaluations", 0),
                it=getattr(p, "iteration", 0),
                best=f"{best:.2f}" if best < float("inf") else "inf",
            )

        return update

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.stop()  # type: ignore[attr-defined]


@app.command()
def algorithms(
    name: Annotated[str | None, typer.Argument(help="Show one algorithm's parameters.")] = None,
) -> None:
    """List the optimisers with their parameters and references."""
    from .optimisers import REGISTRY, available, get_algorithm

    names = [get_algorithm(name).name] if name else available()
    for n in names:
        info = REGISTRY[n]
        typer.echo(f"{n}: {info.summary}")
        typer.echo(f"    reference: {info.reference}")
        params = ", ".join(f"{k}={v}" for k, v in info.defaults().items())
        typer.echo(f"    parameters: {params}")


def _split(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


@app.command()
def experiment(
    algorithms: Annotated[str, typer.Option("--algorithms", "-a", help="Comma-separated names.")] = "acosrar",
    scenarios: Annotated[
        str, typer.Option("--scenarios", "-s", help="Comma-separated: paper:1,paper:3 or 'paper'.")
    ] = ("paper"),
    waypoints: Annotated[str, typer.Option("--waypoints", "-n", help="Comma-separated waypoint counts.")] = "10",
    seeds: Annotated[int, typer.Option("--seeds", help="Seeds 1..N per cell (the paper uses 30).")] = 30,
    pop: Annotated[int, typer.Option("--pop")] = 500,
    iters: Annotated[int, typer.Option("--iters")] = 200,
    profile: Annotated[str, typer.Option("--profile")] = "paper",
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder; results.jsonl there is appended and resumed.")] = (
        Path("runs/experiment")
    ),
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="Parallel processes.")] = 1,
    reference: Annotated[str | None, typer.Option("--reference", help="Algorithm the rank-sum tests compare to.")] = (
        None
    ),
    dem: DemOpt = None,
) -> None:
    """Run an algorithms × scenarios × seeds grid (resumable) and print mean ± std with Wilcoxon tests."""
    from .experiments import RunSpec, record_key, run_grid, summarise
    from .optimisers import get_algorithm
    from .scenario import resolve_scenario

    algs = [get_algorithm(a).name for a in _split(algorithms)]
    scs = [f"paper:{i}" for i in range(1, 10)] if scenarios == "paper" else _split(scenarios)
    ns = [int(v) for v in _split(waypoints)]
    for sc in scs:  # fail fast on a bad scenario or a missing DEM, before any run starts
        resolve_scenario(sc, ns[0], str(dem) if dem else None)
    specs = [
        RunSpec(a, sc, n, seed, pop, iters, profile)
        for sc in scs
        for n in ns
        for a in algs
        for seed in range(1, seeds + 1)
    ]
    total = len(specs)
    count = 0

    def tick(record: dict[str, object]) -> None:
        nonlocal count
        count += 1
        cost = record["cost"]
        typer.echo(
            f"[{count}] {record['algorithm']} {record['scenario']} n={record['waypoints']} seed={record['seed']}: "
            f"{cost if cost is None else round(float(cost), 2)} ({float(record['wall_time_s']):.2f} s)",  # type: ignore[arg-type]
            err=True,
        )

    records = run_grid(specs, out / "results.jsonl", jobs=jobs, dem=str(dem) if dem else None, on_record=tick)
    wanted = {s.key for s in specs}
    records = [r for r in records if record_key(r) in wanted]
    typer.echo(f"{len(records)} of {total} runs in {out / 'results.jsonl'}")
    rows = summarise(records, reference or algs[0])
    typer.echo(f"{'algorithm':<10} {'scenario':<9} {'n':>3} {'mean ± std':>22} {'best':>9} {'p':>9} {'time s':>7}")
    for r in rows:
        p = "" if r.p_value is None else f"{r.p_value:.2g}"
        typer.echo(
            f"{r.algorithm:<10} {r.scenario:<9} {r.waypoints:>3} {r.cell():>22} {r.best:>9.1f} {p:>9} "
            f"{r.mean_time_s:>7.2f}"
        )


from .local.command import fly as _fly  # noqa: E402 (registered after the commands defined here)

app.command("fly")(_fly)


def main() -> None:
    """Entry point: run the app, turning our typed errors into one line on stderr and exit code 2."""
    try:
        app()
    except UavplanError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
