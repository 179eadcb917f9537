"""The ``uavplan`` command line: parses arguments, checks them, calls the library and prints one line per error.

Exit codes: 0 done, 1 a study with runs still missing, 2 bad input (``error: …``), 70 an internal error
(``internal error: …``; add ``--debug`` anywhere on the command line for the traceback), 130 interrupted.
"""

from __future__ import annotations

import errno
import json
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from typer._click.exceptions import ClickException, NoArgsIsHelpError
from typer.core import TyperGroup

from .errors import ParameterError, ScenarioError, UavplanError

if TYPE_CHECKING:
    from .optimisers.base import Progress
    from .planner import PlanResult

EXIT_INCOMPLETE = 1  # a study that still misses runs (lost to the infrastructure or raised)
EXIT_USAGE = 2
EXIT_INTERNAL = 70  # EX_SOFTWARE of sysexits.h
EXIT_INTERRUPTED = 130
DEBUG_FLAG = "--debug"
DEBUG_ENV = "UAVPLAN_DEBUG"


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


@contextmanager
def _warnings_as_lines() -> Iterator[None]:
    """Show Python warnings (e.g. a DEM checksum mismatch) as one ``warning: …`` line each."""

    def show(message: Warning | str, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        typer.echo(f"warning: {_one_line(str(message))}", err=True)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


class _Commands(TyperGroup):
    """The command group with uavplan's last line of defence: no traceback reaches a user unless asked for."""

    def main(  # type: ignore[override]
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        argv = list(sys.argv[1:] if args is None else args)
        debug = DEBUG_FLAG in argv or os.environ.get(DEBUG_ENV, "") not in ("", "0")
        argv = [a for a in argv if a != DEBUG_FLAG]
        code = 0
        try:
            with _warnings_as_lines():
                rv = super().main(argv, prog_name, complete_var, standalone_mode=False, **extra)
            code = rv if isinstance(rv, int) else 0
            if code == EXIT_INTERRUPTED:  # typer turns Ctrl-C inside a command into this exit code
                typer.echo("interrupted", err=True)
        except UavplanError as exc:
            if debug:
                raise
            typer.echo(f"error: {_one_line(str(exc))}", err=True)
            code = EXIT_USAGE
        except (typer.Abort, KeyboardInterrupt):
            typer.echo("interrupted", err=True)
            code = EXIT_INTERRUPTED
        except ClickException as exc:
            code = self._usage(exc)
        except Exception as exc:
            if isinstance(exc, OSError) and exc.errno == errno.EPIPE:
                code = 0  # the reader of our output went away (| head): nothing to report
            else:
                if debug:
                    raise
                typer.echo(
                    f"internal error: {type(exc).__name__}: {_one_line(str(exc))} "
                    f"(run with {DEBUG_FLAG} for the traceback)",
                    err=True,
                )
                code = EXIT_INTERNAL
        sys.exit(code)

    @staticmethod
    def _usage(exc: ClickException) -> int:
        """A usage error of the argument parser as one line (the bare ``uavplan`` prints its help)."""
        if isinstance(exc, NoArgsIsHelpError):
            typer.echo(exc.format_message())
            return 0
        typer.echo(f"error: {_one_line(exc.format_message())}", err=True)
        return EXIT_USAGE


app = typer.Typer(
    cls=_Commands,
    add_completion=False,
    no_args_is_help=True,
    help="UAV path planning over terrain: flight cost, ACOSRA_R and other optimisers, DWA. "
    f"Errors are one line (exit code 2); add {DEBUG_FLAG} to see the traceback of an internal error (exit code 70).",
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _print_version(value: bool) -> None:
    """``uavplan --version``: the installed package's version, then stop."""
    if value:
        from . import __version__

        typer.echo(f"uavplan {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    show_version: Annotated[
        bool,
        typer.Option("--version", callback=_print_version, is_eager=True, help="Print the version and exit."),
    ] = False,
) -> None:
    """Options of the command group itself (``--version``)."""


ScenarioOpt = Annotated[
    str, typer.Option("--scenario", "-s", help="paper:1 ... paper:9, 'default', or a TOML scenario file.")
]
DemOpt = Annotated[
    Path | None,
    typer.Option(
        "--dem",
        help="ChrismasTerrain.tif for the paper scenarios (else $UAVPLAN_DATA_DIR); any GeoTIFF/COG/VRT with --from.",
    ),
]
SeedOpt = Annotated[int, typer.Option("--seed", min=0, help="Seed of the random generator (>= 0).")]
PopOpt = Annotated[int, typer.Option("--pop", min=1, help="Population / archive size.")]
ProfileOpt = Annotated[str, typer.Option("--profile", help="paper (default) or code (the authors' MATLAB).")]
MarginOpt = Annotated[
    float | None,
    typer.Option("--margin", help="Obstacle margin beyond R + D, sideways and above, map units (default: scenario's)."),
]
ClearanceOpt = Annotated[
    str | None,
    typer.Option(
        "--ground-clearance", help="Least height above ground along the whole path (m), or 'waypoints' (the paper)."
    ),
]
MetricOpt = Annotated[bool, typer.Option("--metric", help="A paper:N case in metres (the DEM's 5 m cells).")]
# The vehicle (issue 20): unset flags keep the scenario's [vehicle] table, else a small multirotor's defaults.
SpeedOpt = Annotated[float | None, typer.Option("--speed", help="Vehicle cruise speed (m/s; default 10).")]
ClimbRateOpt = Annotated[float | None, typer.Option("--climb-rate", help="Vehicle's maximum climb rate (m/s; 3).")]
DescentRateOpt = Annotated[
    float | None, typer.Option("--descent-rate", help="Vehicle's maximum descent rate (m/s; 2).")
]
TurnRadiusOpt = Annotated[
    float | None, typer.Option("--turn-radius", help="Vehicle's least turn radius (m; default from --bank-angle).")
]
BankAngleOpt = Annotated[
    float | None,
    typer.Option("--bank-angle", help="Vehicle's maximum bank angle (°; 30): turn radius v² / (g tan φ)."),
]


# A mission on the Earth with no TOML (issue 22): --dem with --from and --to build a flight scenario.
FromOpt = Annotated[
    str | None, typer.Option("--from", help="Start LAT,LON,AGL (degrees WGS 84, metres above ground); needs --dem.")
]
ToOpt = Annotated[str | None, typer.Option("--to", help="Goal LAT,LON,AGL (with --from and --dem).")]
BandOpt = Annotated[
    str | None, typer.Option("--band", help="Altitude band LO,HI in metres above ground (with --from; 30,120).")
]
ZonesOpt = Annotated[
    list[Path] | None, typer.Option("--zones", help="No-fly zones file (GeoJSON, ED-269, KML); repeatable.")
]
BuildingsOpt = Annotated[
    list[Path] | None, typer.Option("--buildings", help="OSM buildings (.osm or .osm.pbf); repeatable.")
]
BuildingHeightOpt = Annotated[
    float | None,
    typer.Option("--default-building-height", help="Height (m) of a building with no height or levels tag (10)."),
]
CrsOpt = Annotated[
    str | None, typer.Option("--crs", help="The map's CRS, e.g. EPSG:32633 (default: the DEM's, or UTM).")
]
FillNodataOpt = Annotated[
    bool, typer.Option("--fill-nodata", help="Fill the DEM's no-data cells from the nearest valid cell.")
]
CropMarginOpt = Annotated[
    float | None,
    typer.Option("--crop-margin", help="Metres of DEM read around the start-goal box (max(500 m, 20 %) of the span)."),
]
IndexOpt = Annotated[
    str,
    typer.Option("--index", help="auto: the spatial index on dense maps; none: test every obstacle (for comparison)."),
]


def _scenario_of_options(
    scenario: str,
    dem: Path | None,
    metric: bool,
    waypoints: int | None,
    ends: tuple[str | None, str | None],
    band: str | None,
    zones: list[Path] | None,
    buildings: list[Path] | None,
    building_height: float | None,
    crs: str | None,
    fill_nodata: bool,
    crop_margin: float | None = None,
) -> Any:
    """The scenario the options name: ``--dem --from --to`` (world.mission.build_mission_scenario), else
    ``--scenario``."""
    from .scenario import resolve_scenario

    if ends == (None, None):
        options: dict[str, object] = {"--band": band, "--zones": zones, "--buildings": buildings, "--crs": crs}
        options |= {"--default-building-height": building_height, "--fill-nodata": fill_nodata or None}
        options["--crop-margin"] = crop_margin
        given = [name for name, value in options.items() if value is not None and value != []]
        if given:
            raise ScenarioError(f"{', '.join(given)} belong to a mission given with --dem --from --to")
        return resolve_scenario(scenario, waypoints, dem, metric=metric)
    from .world.mission import (
        DEFAULT_BAND,
        DEFAULT_BUILDING_HEIGHT,
        MissionSpec,
        build_mission_scenario,
        parse_band,
        parse_geo_point,
    )

    if scenario != "default" or metric:
        raise ScenarioError("--from/--to build the scenario themselves: give neither --scenario nor --metric")
    if ends[0] is None or ends[1] is None:
        raise ScenarioError("a mission on the Earth needs both --from LAT,LON,AGL and --to LAT,LON,AGL")
    if dem is None:
        raise ScenarioError("--from/--to need the DEM they are on: --dem DEM.tif (any GeoTIFF, COG or VRT)")
    spec = MissionSpec(
        dem=dem,
        start=parse_geo_point(ends[0], "--from"),
        goal=parse_geo_point(ends[1], "--to"),
        band=parse_band(band) if band is not None else DEFAULT_BAND,
        zones=tuple(zones or ()),
        buildings=tuple(buildings or ()),
        default_building_height=DEFAULT_BUILDING_HEIGHT if building_height is None else building_height,
        waypoints=10 if waypoints is None else waypoints,
        crs=crs,
        fill_nodata=fill_nodata,
        crop_margin=crop_margin,
    )
    return build_mission_scenario(spec)


def _with_vehicle(
    sc: Any, speed: float | None, climb: float | None, descent: float | None, radius: float | None, bank: float | None
) -> Any:
    """The scenario flown by its vehicle with the command line's vehicle flags applied."""
    vehicle = sc.vehicle.with_options(
        speed=speed, climb_rate=climb, descent_rate=descent, turn_radius=radius, bank_angle=bank
    )
    return sc.with_vehicle(vehicle)


def _measure(value: object, unit: str = "m", digits: int = 1) -> str:
    """A length or clearance in ``unit`` (the map's ``Terrain.unit`` along the map, ``m`` for heights);
    ``none`` when nothing is near (no obstacle, an empty curve)."""
    if isinstance(value, int | float) and math.isfinite(value):
        return f"{value:.{digits}f} {unit}"
    return "none"


@app.command()
def cost(
    waypoints: Annotated[
        Path,
        typer.Option("--waypoints", "-w", help="CSV with header path,x,y,z (z above ground), or a plan's path.csv."),
    ],
    scenario: ScenarioOpt = "default",
    dem: DemOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="One JSON object per path, one per line.")] = False,
    margin: MarginOpt = None,
    ground_clearance: ClearanceOpt = None,
    metric: MetricOpt = False,
    start_geo: FromOpt = None,
    goal_geo: ToOpt = None,
    band: BandOpt = None,
    zones: ZonesOpt = None,
    buildings: BuildingsOpt = None,
    default_building_height: BuildingHeightOpt = None,
    crs: CrsOpt = None,
    fill_nodata: FillNodataOpt = False,
    crop_margin: CropMarginOpt = None,
    index: IndexOpt = "auto",
) -> None:
    """Evaluate the flight cost of the paths in a waypoint CSV (on the mission of --dem --from --to, if given)."""
    from .cost import evaluate_grouped
    from .pathio import read_waypoint_table
    from .scenario import with_safety_options
    from .spatial_index import index_mode

    mission = (start_geo, goal_geo), band, zones, buildings, default_building_height, crs, fill_nodata, crop_margin
    with index_mode(index):  # type: ignore[arg-type]  # checked there (ParameterError)
        sc = with_safety_options(_scenario_of_options(scenario, dem, metric, None, *mission), margin, ground_clearance)
        table = read_waypoint_table(waypoints, sc.terrain, start=sc.start, goal=sc.goal)
        res = evaluate_grouped(sc, table.points, table.starts, table.counts, check=False)  # checked on reading
    if as_json:
        typer.echo(res.json_text(table.ids), nl=False)
    else:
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
        typer.echo("default    synthetic hills (no file needed), 6 cylinders, margin 5 cells, ground clearance 100 m")
        for case, spec in PAPER_CASES.items():
            typer.echo(
                f"paper:{case}    {len(spec['obstacles'])} cylinders, start {spec['start']}, goal {spec['goal']}"
            )
        typer.echo("(paper:N: one map unit per DEM cell and no safety margins, as in the paper; --metric for metres)")
        return
    typer.echo(json.dumps(resolve_scenario(scenario, dem=dem).describe(), indent=2))


def _parse_params(items: list[str] | None) -> dict[str, object]:
    """``key=value`` pairs; values parsed as JSON when they can be (numbers, true/false, null), else kept as text."""
    out: dict[str, object] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ParameterError(f"--param expects key=value, got '{item}'")
        try:
            # JSON has no NaN or Infinity; Python's json reads them, so refuse them here.
            out[key.strip()] = json.loads(value, parse_constant=_reject_constant)
        except ValueError:  # not JSON (json.JSONDecodeError is a ValueError), or NaN/Infinity
            out[key.strip()] = value
    return out


def _reject_constant(name: str) -> object:
    raise ValueError(name)


@app.command()
def plan(
    scenario: ScenarioOpt = "default",
    waypoints: Annotated[
        int | None, typer.Option("--waypoints", "-n", min=1, help="Interior waypoints (default 10).")
    ] = None,
    algorithm: Annotated[
        str | None,
        typer.Option("--algorithm", "-a", help="See 'uavplan algorithms' (default: auto; acosrar on paper:N)."),
    ] = None,
    pop: PopOpt = 500,
    iters: Annotated[
        int | None, typer.Option("--iters", min=1, help="Iterations after the initial population.")
    ] = None,
    evals: Annotated[
        int | None, typer.Option("--evals", min=1, help="Budget in fitness evaluations (overrides --iters).")
    ] = None,
    seed: SeedOpt = 1,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Folder for path.csv, result.json, figures.")] = None,
    dem: DemOpt = None,
    profile: ProfileOpt = "paper",
    smoothing: Annotated[
        str, typer.Option("--smoothing", help="auto (csaps, else bspline), csaps, bspline or none.")
    ] = "auto",
    param: Annotated[list[str] | None, typer.Option("--param", "-p", help="Optimiser parameter key=value.")] = None,
    figures: Annotated[
        bool, typer.Option("--figures/--no-figures", help="Write the PNG figures (and view.html with plotly).")
    ] = True,
    planner_time: Annotated[
        float | None,
        typer.Option("--time", help="Planner time in s for ompl-* (default: the median ACOSRA_R time at n)."),
    ] = None,
    margin: MarginOpt = None,
    ground_clearance: ClearanceOpt = None,
    metric: MetricOpt = False,
    speed: SpeedOpt = None,
    climb_rate: ClimbRateOpt = None,
    descent_rate: DescentRateOpt = None,
    turn_radius: TurnRadiusOpt = None,
    bank_angle: BankAngleOpt = None,
    start_geo: FromOpt = None,
    goal_geo: ToOpt = None,
    band: BandOpt = None,
    zones: ZonesOpt = None,
    buildings: BuildingsOpt = None,
    default_building_height: BuildingHeightOpt = None,
    crs: CrsOpt = None,
    fill_nodata: FillNodataOpt = False,
    crop_margin: CropMarginOpt = None,
    index: IndexOpt = "auto",
) -> None:
    """Plan a path with an optimiser, verify its smoothed flight path and write the results.

    With --from and --to (and --dem) the mission is built from them, with no TOML."""
    from .figure_worker import FigureWorker
    from .files import prepare_output_dir
    from .planner import budget_for, check_plan_request, check_profile, default_algorithm, plan_path, write_plan
    from .scenario import with_safety_options
    from .spatial_index import index_mode
    from .warmup import compiled_here

    if smoothing not in ("auto", "csaps", "bspline", "none"):
        raise ParameterError(f"--smoothing must be auto, csaps, bspline or none, got '{smoothing}'")
    check_profile(profile)
    with index_mode(index):  # type: ignore[arg-type]  # checked there (ParameterError)
        params = _parse_params(param)
        if planner_time is not None:
            if not (algorithm or "").strip().lower().startswith("ompl"):
                raise ParameterError(
                    "--time is the budget of the ompl-* planners; the optimisers take --iters or --evals"
                )
            params["time"] = planner_time
        budget = budget_for(pop, iters, evals)
        if out is not None:
            prepare_output_dir(out)
        mission = (start_geo, goal_geo), band, zones, buildings, default_building_height, crs, fill_nodata, crop_margin
        sc = with_safety_options(
            _scenario_of_options(scenario, dem, metric, waypoints, *mission), margin, ground_clearance
        )
        sc = _with_vehicle(sc, speed, climb_rate, descent_rate, turn_radius, bank_angle)
        algorithm = algorithm or default_algorithm(sc)
        check_plan_request(sc, algorithm, pop_size=pop, profile=profile, params=params)
        # Started before the search, once the request is known to be good: it imports matplotlib meanwhile.
        figure_worker = FigureWorker.start() if out is not None and figures else None
        try:
            compiled_before = compiled_here()  # the process may have compiled before (a notebook, the tests)
            with _progress(budget) as callback:
                result = plan_path(
                    sc,
                    algorithm,
                    pop_size=pop,
                    iterations=iters,
                    evaluations=evals,
                    seed=seed,
                    profile=profile,
                    params=params,
                    smoothing=smoothing,  # type: ignore[arg-type]
                    callback=callback,
                )
            _print_plan(result, seed, profile, compiled_here() - compiled_before)  # after the (transient) progress bar
            if out is not None:
                written = write_plan(result, out, figures=figures, figure_worker=figure_worker)
                typer.echo(f"wrote {', '.join(str(p) for p in written.files.values())}")
                _report_failures(written.failed)
        finally:
            if figure_worker is not None:
                figure_worker.close()


def _print_plan(result: PlanResult, seed: int, profile: str, compiled: int) -> None:
    """The summary of a plan: cost and its terms, budget (``compiled``: kernel signatures numba compiled during
    it), and the safety of the flight path."""
    sc = result.scenario
    res = result.result
    terms = res.info.get("terms", {})
    mode = f"{sc.mode} mode"
    typer.echo(f"scenario {sc.name} (n = {sc.n_waypoints}, {mode}), {res.algorithm}, seed {seed}, profile {profile}")
    if res.feasible:
        typer.echo(
            f"best cost {res.cost:.3f}  (length {terms['length']:.3f}, threat {terms['threat']:.3f}, "
            f"altitude {terms['altitude']:.3f}, smoothness {terms['smoothness']:.3f})  feasible"
        )
    else:
        typer.echo("best cost inf: no feasible path found")
    if res.info.get("budget_kind") == "time":
        typer.echo(f"budget: planner time {res.info['time_budget_s']:.2f} s, time {res.wall_time:.2f} s")
    else:
        typer.echo(
            f"evaluations {res.evaluations} / {res.budget}, iterations {res.iterations}, time {res.wall_time:.2f} s"
        )
    if compiled:  # the first run after installing: say why its time is several seconds, once
        typer.echo(
            f"  the time includes numba compiling {compiled} kernel signatures into its cache, once after installing "
            "(`uavplan warmup` does it ahead)"
        )
    safety = result.flight.report()
    poly = safety["polyline"]
    kind = safety["flight_path"]
    how = {"smoothed": f" ({safety['smoothing']})", "rounded": " (corners rounded at the vehicle's turn radius)"}
    unit = sc.terrain.unit  # clearances to obstacles are along the map; to ground, heights in metres
    typer.echo(
        f"flight path: {kind}{how.get(kind, '')}; min clearance to obstacles "
        f"{_measure(poly['min_obstacle_clearance'], unit)}, to ground {_measure(poly['min_ground_clearance'])} "
        "(polyline)"
    )
    flown, required = safety["clearance"]["flown"], safety["clearance"]["required"]
    typer.echo(
        f"  flown curve: min clearance to obstacles {_measure(flown['obstacle'], unit)}, to ground "
        f"{_measure(flown['ground'])}; required {_measure(required['obstacle'], unit)} sideways "
        f"({_measure(required['above_top'])} above a top) and "
        f"{_measure(required['ground']) if required['ground'] is not None else 'the band at the waypoints'}"
    )
    if safety["why_polyline"] and safety["smoothing"] != "none":
        typer.echo("  smoothed curve not offered: " + "; ".join(safety["why_polyline"]))
    fig, vehicle = result.flight.figures(), sc.vehicle
    radius = "straight" if fig["min_turn_radius_m"] is None else f"least turn radius {fig['min_turn_radius_m']:.1f} m"
    cleaned = result.flight.cleaned
    dropped = result.flight.given - (cleaned.shape[0] if cleaned is not None else result.flight.given)
    typer.echo(
        f"  flown: {fig['length_m']:.1f} m in {fig['flight_time_s']:.0f} s at {vehicle.cruise_speed:g} m/s, {radius} "
        f"(vehicle {vehicle.min_turn_radius:.1f} m), climb {fig['max_climb_deg']:.0f}°, "
        f"descent {fig['max_descent_deg']:.0f}°; {dropped} waypoints merged or dropped by cleaning"
    )
    for warning in result.flight.warnings:
        typer.echo(f"warning: the flown polyline breaks a limit: {warning}", err=True)


def _report_failures(failed: dict[str, str]) -> None:
    """One warning line per output file that could not be written (the others were)."""
    for name, reason in failed.items():
        typer.echo(f"warning: {name} was not written: {_one_line(reason)}", err=True)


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


def _waypoint_counts(text: str) -> list[int]:
    """``--waypoints 10,20,30`` as integers, each at least 1."""
    counts = []
    for item in _split(text):
        try:
            value = int(item)
        except ValueError:
            raise ParameterError(f"--waypoints expects comma-separated whole numbers, got '{item}'") from None
        if value < 1:
            raise ParameterError(f"--waypoints must be at least 1, got {value}")
        counts.append(value)
    if not counts:
        raise ParameterError("--waypoints names no waypoint count")
    return counts


@app.command()
def experiment(
    config: Annotated[
        Path | None, typer.Argument(help="Study file (TOML), e.g. examples/paper_grid.toml; flags override it.")
    ] = None,
    algorithms: Annotated[
        str | None,
        typer.Option("--algorithms", "-a", help="Comma-separated names (with a study file: keep only these)."),
    ] = None,
    scenarios: Annotated[
        str | None, typer.Option("--scenarios", "-s", help="Comma-separated: paper:1,paper:3, 'paper' or files.")
    ] = None,
    waypoints: Annotated[str | None, typer.Option("--waypoints", "-n", help="Comma-separated waypoint counts.")] = (
        None
    ),
    runs: Annotated[
        int | None, typer.Option("--runs", "--seeds", min=1, help="Runs per cell (the paper uses 30).")
    ] = None,
    base_seed: Annotated[
        int | None, typer.Option("--base-seed", min=0, help="Run i uses SeedSequence([base seed, i]).")
    ] = None,
    pop: Annotated[int | None, typer.Option("--pop", min=1, help="Population / archive size.")] = None,
    iters: Annotated[
        int | None, typer.Option("--iters", min=1, help="Iterations after the initial population.")
    ] = None,
    evals: Annotated[
        int | None, typer.Option("--evals", min=1, help="Budget in fitness evaluations (instead of --iters).")
    ] = None,
    profile: Annotated[str | None, typer.Option("--profile", help="paper (default) or code.")] = None,
    name: Annotated[
        str | None, typer.Option("--name", help="Experiment name in the store (with --export-*: export only it).")
    ] = None,
    store: Annotated[Path | None, typer.Option("--store", help="Results store (SQLite), resumed.")] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Folder for the store (OUT/results.db) if --store is not given.")
    ] = None,
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes (default: every core).")
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Run on a Dask cluster: tcp://HOST:PORT of its scheduler.")
    ] = None,
    reference: Annotated[
        str | None, typer.Option("--reference", help="Variant the summary's rank-sum tests compare to.")
    ] = None,
    dem: DemOpt = None,
    export_jsonl: Annotated[
        Path | None, typer.Option("--export-jsonl", help="Write the store's records as JSON lines, then stop.")
    ] = None,
    export_table: Annotated[
        Path | None,
        typer.Option("--export-csv", help="Write the records as CSV (a .parquet name: Parquet), then stop."),
    ] = None,
    import_jsonl: Annotated[
        Path | None, typer.Option("--import-jsonl", help="Import an old results.jsonl (or its folder), then stop.")
    ] = None,
    adopt: Annotated[
        bool,
        typer.Option(
            "--adopt", help="Re-key stored runs of the same settings made under an older identity (checked by re-runs)."
        ),
    ] = False,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="Check the study, count its runs and those done; run nothing.")
    ] = (False),
    margin: MarginOpt = None,
    ground_clearance: ClearanceOpt = None,
) -> None:
    """Run a study (algorithms × scenarios × waypoints × runs) into a resumable store and print mean ± std per cell.

    Exits 1 while runs are missing (lost with a worker or the scheduler, or raised): rerun to retry them.
    """
    from .files import prepare_output_dir
    from .study.config import load_study, study_from_flags
    from .study.store import Store
    from .study.summary import reference_label, summarise

    if store is None:
        store = (prepare_output_dir(out) if out is not None else Path(".")) / "results.db"
    if import_jsonl is not None or export_jsonl is not None or export_table is not None:
        with Store(store, create=import_jsonl is not None) as db:
            if import_jsonl is not None:
                from .study.legacy import import_jsonl as do_import

                count = do_import(import_jsonl, db, name, str(dem) if dem else None)
                typer.echo(f"imported {count} runs from {import_jsonl} into {store}")
            for target, write in ((export_jsonl, db.export_jsonl), (export_table, db.export_table)):
                if target is not None:
                    typer.echo(f"wrote {write(target, name)} records to {target}")
        return

    overrides: dict[str, Any] = {
        "name": name,
        "algorithms": _split(algorithms) if algorithms is not None else None,
        "scenarios": _split(scenarios) if scenarios is not None else None,
        "waypoints": _waypoint_counts(waypoints) if waypoints is not None else None,
        "runs": runs,
        "base_seed": base_seed,
        "pop_size": pop,
        "iterations": iters,
        "evaluations": evals,
        "profile": profile,
        "margin": margin,
        "ground_clearance": ground_clearance,
    }
    if overrides["scenarios"] == []:
        raise ParameterError("--scenarios names no scenario")
    if config is not None:
        study = load_study(config).with_overrides(**overrides)
    else:
        chosen = overrides.pop("algorithms")
        study = study_from_flags(["acosrar"] if chosen is None else chosen, **overrides)
    from .study.runner import records_of, run_tasks
    from .study.tasks import expand

    tasks = expand(study, str(dem) if dem else None)
    labels = list(dict.fromkeys(t.label for t in tasks))
    ref = reference or labels[0]
    if ref not in labels and ref not in {t.algorithm for t in tasks}:
        raise ParameterError(f"--reference {ref} is not one of the study's variants ({', '.join(labels)})")
    distinct = len({t.run_id for t in tasks})
    typer.echo(f"study {study.name}: {len(tasks)} runs ({distinct} distinct) in {store}", err=True)
    if dry_run:
        if store.is_file():
            with Store(store, create=False) as db:
                there = len({t.run_id for t in tasks} & db.done_ids())
            typer.echo(f"{there} of the {distinct} distinct runs are in {store}")
        return
    with Store(store) as db:
        if adopt:
            from .study.adopt import adopt_runs

            typer.echo(f"adopted {adopt_runs(db, tasks)} runs of an older identity of the same settings", err=True)
        replaced = db.plan(tasks)
        if replaced:
            typer.echo(
                f"warning: experiment {study.name} in {store}: {replaced} runs replace runs of other settings "
                "(those stay in the store; give this study another --name to keep both in view)",
                err=True,
            )
        done = run_tasks(tasks, db, jobs=jobs, scheduler=scheduler)
        records = records_of(db, tasks)
    per_run = sum(r.wall_time_s for r in records) / len(records) if records else 0.0
    typer.echo(
        f"{len(records)} of {len(tasks)} runs in {store}: {done.ran} ran now, {done.skipped} were there, "
        f"{done.failed} failed; {done.seconds:.1f} s, optimiser {per_run:.2f} s per run"
    )
    planned: dict[tuple[str, str, int], int] = {}
    for t in tasks:
        planned[(t.label, t.scenario, t.waypoints)] = planned.get((t.label, t.scenario, t.waypoints), 0) + 1
    _print_summary(summarise(records, ref), planned, reference_label(tasks, ref))
    if done.lost:
        typer.echo(
            f"warning: {done.lost} runs were lost to the infrastructure (a worker process or the Dask scheduler "
            "gone); they are kept as failures: rerun the same command to retry them",
            err=True,
        )
    if done.failed - done.lost:
        typer.echo(
            f"warning: {done.failed - done.lost} runs raised an error (kept in the store with the reason; "
            "rerun to retry them)",
            err=True,
        )
    if len(records) < len(tasks):
        typer.echo(f"error: study {study.name} is incomplete: {len(tasks) - len(records)} runs missing", err=True)
        raise typer.Exit(EXIT_INCOMPLETE)


def _print_summary(rows: Sequence[Any], planned: dict[tuple[str, str, int], int], reference: str) -> None:
    """The experiment's table, partial cells marked (``runs`` done/planned), and a legend of p and *."""
    width = max([len(r.label) for r in rows] + [9])
    typer.echo(
        f"{'variant':<{width}} {'scenario':<9} {'n':>3} {'runs':>7} {'mean ± std':>22} {'best':>9} {'p':>9} "
        f"{'time s':>7}"
    )
    partial = 0
    for r in rows:
        p = "" if r.p_value is None else f"{r.p_value:.2g}"
        want = planned.get((r.label, r.scenario, r.waypoints), r.runs)
        runs = str(r.runs) if r.runs >= want else f"{r.runs}/{want}"
        partial += r.runs < want
        typer.echo(
            f"{r.label:<{width}} {r.scenario:<9} {r.waypoints:>3} {runs:>7} {r.cell():>22} {r.best:>9.1f} {p:>9} "
            f"{r.mean_time_s:>7.2f}" + ("  partial" if r.runs < want else "")
        )
    typer.echo(
        f"p: two-sided Wilcoxon rank-sum p-value against the reference variant {reference} on the same scenario "
        "and n; * after mean ± std: p < 0.05, better or worse (--reference picks the reference)"
    )
    if partial:
        typer.echo(
            f"partial: {partial} cells hold fewer runs than planned (runs done/planned); their statistics are "
            "of the runs done so far"
        )


@app.command()
def report(
    store: Annotated[Path, typer.Argument(help="The results store of `uavplan experiment` (results.db).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for tables/, figures/ and report.md.")] = (
        Path("report")
    ),
    runs: Annotated[
        int | None, typer.Option("--runs", min=1, help="Runs of a complete cell (default: the most any cell has).")
    ] = None,
    figures: Annotated[bool, typer.Option("--figures/--no-figures", help="Draw the figures (PNG and PDF).")] = True,
    doc: Annotated[
        Path | None,
        typer.Option(
            "--doc",
            help="Also write the reproduction document (e.g. docs/reproduction.md); its commands, machine and "
            "dates come from provenance.toml beside the store when there is one.",
        ),
    ] = None,
    made_by: Annotated[
        list[str] | None,
        typer.Option("--made-by", help="With --doc: a command that filled the store (repeat for each)."),
    ] = None,
    note: Annotated[list[str] | None, typer.Option("--note", help="With --doc: a note for the document.")] = None,
    best_known: Annotated[
        Path | None,
        typer.Option("--best-known", help="best_known.csv (benchmarks/best_known.py): adds each variant's gap to it."),
    ] = None,
    dem: DemOpt = None,
) -> None:
    """The paper's Tables 2, 3, 4, 6, 7 and Figs. 5, 6, 8-10 from a results store, beside the published values."""
    from .errors import StoreError
    from .files import require_input_file

    if not store.is_file():  # before sqlite, which would create an empty store
        raise StoreError(f"results store {store} does not exist")
    from .study.report import cells_short, no_start_records, read_best_known, write_report
    from .study.reproduction import RunMetadata, provenance_beside, read_provenance, write_reproduction
    from .study.store import Store

    held = Store(store)
    records = held.records()
    known = read_best_known(require_input_file(best_known, "best-known file", StoreError)) if best_known else None
    rep = write_report(
        records,
        out,
        dem=str(dem) if dem else None,
        expected_runs=runs,
        figures=figures,
        best_known=known,
        no_start=no_start_records(held),
    )
    for line in rep.warnings:
        typer.echo(f"warning: {line}", err=True)
    if rep.gaps:
        typer.echo(f"warning: {cells_short(len(rep.gaps))} (listed in {out / 'report.md'})", err=True)
    if doc is not None:
        provenance = provenance_beside(store)
        if provenance.is_file():  # the committed account of how the store was made: the document regenerates
            meta = read_provenance(provenance)
        else:
            args, skip = [], False
            for a in sys.argv[1:]:  # the report command as run, without the document's own metadata
                if skip or a in ("--made-by", "--note") or a.startswith(("--made-by=", "--note=")):
                    skip = a in ("--made-by", "--note")
                    continue
                args.append(a)
            meta = RunMetadata(commands=[" ".join(["uavplan", *args])])
        meta.commands += made_by or []
        meta.notes += note or []
        write_reproduction(rep, doc, meta, store=held)
    n_figures = sum(1 for files in rep.figures.values() for f in files if f.suffix == ".png")
    typer.echo(f"{len(records)} runs: {len(rep.tables)} tables and {n_figures} figures in {out}")


@app.command()
def fly(
    scenario: ScenarioOpt = "default",
    moving: Annotated[
        Path | None, typer.Option("--moving", "-m", help="TOML file of moving spheres ([[moving]] tables).")
    ] = None,
    obstacle: Annotated[
        list[str] | None,
        typer.Option("--obstacle", help="A moving sphere 'x,y,z,R,vx,vy,vz[,T]' (absolute z; repeatable)."),
    ] = None,
    plan: Annotated[
        Path | None,
        typer.Option(
            "--plan",
            help="result.json to follow (its flight_path, over its own scenario unless --scenario or --dem is given); "
            "else the scenario's default planner plans one.",
        ),
    ] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("fly"),
    dem: DemOpt = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the global plan (auto; acosrar on paper:N).")] = 1,
    dt: Annotated[float, typer.Option("--dt", help="Control step (s), at least 0.001.")] = 0.1,
    sense: Annotated[float, typer.Option("--sense", help="Sensing range for moving spheres (map units).")] = 100.0,
    corridor: Annotated[
        float,
        typer.Option(
            "--corridor",
            help="Largest allowed distance from the followed path: the global path, moved inside the DWA's "
            "hard limits where it leaves them (map units).",
        ),
    ] = 60.0,
    horizon: Annotated[float, typer.Option("--horizon", help="DWA rollout length (s).")] = 3.0,
    max_speed: Annotated[
        float | None,
        typer.Option(
            "--max-speed",
            help="DWA speed limit (map units per s; default: the vehicle's cruise speed, paper:N the paper's 10).",
        ),
    ] = None,
    max_accel: Annotated[float, typer.Option("--max-accel", help="Acceleration limit (map units per s²).")] = 5.0,
    time_limit: Annotated[
        float | None, typer.Option("--time-limit", help="Give up after this many seconds (default 3 L / v + 60).")
    ] = None,
    prediction: Annotated[
        str, typer.Option("--prediction", help="How the DWA predicts spheres: constant_velocity or model.")
    ] = "constant_velocity",
    gif: Annotated[bool, typer.Option("--gif/--no-gif", help="Also write the fly.gif animation.")] = True,
    figures: Annotated[bool, typer.Option("--figures/--no-figures", help="Write fly.png (and fly.gif).")] = True,
    margin: MarginOpt = None,
    ground_clearance: ClearanceOpt = None,
    metric: MetricOpt = False,
    speed: SpeedOpt = None,
    climb_rate: ClimbRateOpt = None,
    descent_rate: DescentRateOpt = None,
    turn_radius: TurnRadiusOpt = None,
    bank_angle: BankAngleOpt = None,
    start_geo: FromOpt = None,
    goal_geo: ToOpt = None,
    band: BandOpt = None,
    zones: ZonesOpt = None,
    buildings: BuildingsOpt = None,
    default_building_height: BuildingHeightOpt = None,
    crs: CrsOpt = None,
    fill_nodata: FillNodataOpt = False,
    crop_margin: CropMarginOpt = None,
    index: IndexOpt = "auto",
) -> None:
    """Fly the global path with the 3-D dynamic window approach, avoiding moving spheres (paper §5.2.4, Fig. 11).

    With --from and --to (and --dem) the mission is built from them as ``plan`` builds it."""
    import importlib.util

    from .files import prepare_output_dir, try_write
    from .limits import check_flight_steps
    from .local.dwa import DwaParams
    from .local.dynamics import vehicle_limits
    from .local.errors import FlightParameterError
    from .local.globalpath import global_path_for
    from .local.obstacles import MovingObstacles, load_moving_file, parse_obstacle_flag
    from .local.simulate import simulate, write_flight_json, write_trajectory_csv
    from .planner import default_algorithm
    from .scenario import with_safety_options
    from .spatial_index import index_mode
    from .warmup import compiled_here

    for flag, value, positive in (
        ("--dt", dt, True),
        ("--sense", sense, False),
        ("--corridor", corridor, True),
        ("--horizon", horizon, True),
        ("--max-speed", max_speed, True),
        ("--max-accel", max_accel, True),
        ("--time-limit", time_limit, True),
    ):
        if value is None:
            continue
        if not math.isfinite(value) or value < 0 or (positive and value == 0):
            raise FlightParameterError(f"{flag} must be a finite number {'> 0' if positive else '>= 0'}, got {value:g}")
    if dt < 1e-3:
        raise FlightParameterError(f"--dt must be at least 0.001 s (a 1 kHz control loop), got {dt:g}")
    if prediction not in ("constant_velocity", "model"):
        raise FlightParameterError(f"--prediction must be constant_velocity or model, got {prediction!r}")
    if horizon < dt:
        raise FlightParameterError(f"--horizon ({horizon:g} s) must be at least --dt ({dt:g} s)")
    if time_limit is not None:
        check_flight_steps(time_limit, dt)

    with index_mode(index):  # type: ignore[arg-type]  # checked there (ParameterError)
        prepare_output_dir(out)
        mission = (start_geo, goal_geo), band, zones, buildings, default_building_height, crs, fill_nodata, crop_margin
        base = None
        if plan is not None and scenario == "default" and dem is None and (start_geo, goal_geo) == (None, None):
            from .resultfile import planned_scenario

            # The plan's own scenario (its prisms, zones, map and mission), not the default one it was not planned on.
            base = planned_scenario(plan)
        if base is None:
            base = _scenario_of_options(scenario, dem, metric, None, *mission)
        sc = with_safety_options(base, margin, ground_clearance)
        sc = _with_vehicle(sc, speed, climb_rate, descent_rate, turn_radius, bank_angle)
        spheres = list(load_moving_file(moving).spheres) if moving is not None else []
        spheres += [parse_obstacle_flag(text, i) for i, text in enumerate(obstacle or [])]
        obstacles = MovingObstacles(spheres)
        limits = vehicle_limits(sc, max_speed=max_speed, max_accel=max_accel, dt=dt)
        params = DwaParams(
            horizon=horizon,
            corridor=corridor,
            sense=sense,
            prediction=prediction,  # type: ignore[arg-type]
        )

        tic = time.perf_counter()
        path = global_path_for(sc, plan, seed=seed)
        plan_s = time.perf_counter() - tic
        source = str(plan) if plan is not None else f"{default_algorithm(sc)} (seed {seed}, {plan_s:.1f} s)"
        unit = sc.terrain.unit
        typer.echo(f"global path: {path.length:.1f} {unit} from {source}; {obstacles.count} moving sphere(s)")

        compiled_before = compiled_here()
        flight = simulate(sc, path, obstacles, limits, params, time_limit)
        compiled = compiled_here() - compiled_before
        extra = {"global_path_source": source, "seed": seed}
        write_trajectory_csv(flight, out / "trajectory.csv")
        write_flight_json(flight, out / "flight.json", extra)
        from .local.plots import animate_flight, plot_flight

        writers: dict[str, Callable[[], object]] = {}
        if figures:
            writers["fly.png"] = lambda: plot_flight(flight, out / "fly.png")
            if gif:
                writers["fly.gif"] = lambda: animate_flight(flight, out / "fly.gif")
            if importlib.util.find_spec("plotly") is not None:  # the interactive view (extra 'view')
                from .view import write_flight_view

                writers["view.html"] = lambda: write_flight_view(flight, out / "view.html")
        failed = {name: reason for name, make in writers.items() if (reason := try_write(make)) is not None}

        m = flight.metrics
        clear = m["min_clearance_m"]
        moving_txt = ", ".join(f"{k} {_measure(v, unit)}" for k, v in clear["moving"].items()) or "none"
        static = [v for v in clear["static"] if v is not None]
        typer.echo(
            f"{'reached the goal' if m['reached_goal'] else 'did NOT reach the goal'} in {m['time_s']:.1f} s, "
            f"flown {m['flown_length_m']:.1f} {unit} (global path {m['global_path_length_m']:.1f} {unit})"
        )
        typer.echo(
            f"min clearance: static {_measure(min(static), unit) if static else 'none'}, moving {moving_txt}, "
            f"ground {_measure(clear['ground'])}"
        )
        typer.echo(
            f"max deviation {m['max_deviation_m']:.1f} {unit}, collisions {m['collisions']}, "
            f"steps without a feasible sample {m['steps_without_feasible_sample']}, brake steps {m['brake_steps']}, "
            f"{m['ms_per_step']['mean']:.2f} ms per control step"
        )
        if compiled:  # the first flight after installing: its first steps waited for numba
            typer.echo(
                f"  the step times include numba compiling {compiled} kernel signatures into its cache, once after "
                "installing (`uavplan warmup` does it ahead)"
            )
        names = ["trajectory.csv", "flight.json", *(n for n in writers if n not in failed)]
        typer.echo(f"wrote {out}/" + ", ".join(names))
        _report_failures(failed)


# --------------------------------------------------------------------------------------------
# Mission export and the interactive view (issue 9).


@app.command("export")
def export_cmd(
    result: Annotated[Path, typer.Argument(help="result.json written by 'uavplan plan --out'.")],
    fmt: Annotated[str, typer.Option("--format", "-f", help="qgc (.plan), wpl, geojson, kml or csv.")] = "qgc",
    out: Annotated[Path | None, typer.Option("--out", "-o", help="File to write (required).")] = None,
    origin: Annotated[
        str | None, typer.Option("--origin", help="LAT,LON,ALT of the map's origin corner (a map without a CRS).")
    ] = None,
    altitude: Annotated[
        str, typer.Option("--altitude", help="terrain (above ground), relative (to home) or amsl.")
    ] = "amsl",
    spacing: Annotated[
        float, typer.Option("--spacing", help="Waypoint spacing along a smoothed curve, map units (>= 1).")
    ] = 20.0,
    speed: SpeedOpt = None,
    climb_rate: ClimbRateOpt = None,
    descent_rate: DescentRateOpt = None,
    turn_radius: TurnRadiusOpt = None,
    bank_angle: BankAngleOpt = None,
) -> None:
    """Export a plan's verified flight path for a ground station (QGroundControl, Mission Planner) or a GIS."""
    from .export import check_format, export_plan
    from .export.mission import check_frame, check_spacing
    from .world.georef import parse_origin

    check_format(fmt)
    check_frame(altitude)
    check_spacing(spacing)
    where = parse_origin(origin) if origin is not None else None
    if out is None:
        raise ParameterError("--out FILE is required")
    report = export_plan(
        result,
        fmt,
        out,
        origin=where,
        altitude=altitude,
        spacing=spacing,
        vehicle_options={
            "speed": speed,
            "climb_rate": climb_rate,
            "descent_rate": descent_rate,
            "turn_radius": turn_radius,
            "bank_angle": bank_angle,
        },
    )
    m, vehicle = report.mission, report.vehicle
    spaced = f" at spacing {m.spacing:g}" if m.spacing else ""
    kind = {"smoothed": "smoothed curve", "rounded": "polyline with rounded corners", "polyline": "cleaned polyline"}
    typer.echo(
        f"wrote {report.path}: {m.points.shape[0]} waypoints from the verified flight path ({kind[m.source]})"
        f"{spaced}, altitudes {m.frame}, placed through {m.georef}"
    )
    typer.echo(
        f"speed {m.speed:g} m/s (MAV_CMD_DO_CHANGE_SPEED), acceptance radius {m.acceptance_radius:.1f} m, "
        f"about {report.seconds:.0f} s of flight "
        f"({vehicle.climb_rate:g} m/s climb, {vehicle.descent_rate:g} m/s descent)"
    )
    typer.echo(
        f"legs: min clearance to obstacles {_measure(m.safety.min_obstacle_clearance, report.unit)}, "
        f"min height above ground {_measure(m.safety.min_ground_clearance)}"
    )
    for note in m.notes:
        typer.echo(f"note: {note}")


@app.command()
def view(
    results: Annotated[list[Path], typer.Argument(help="One or more result.json files (compared on one page).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="HTML file to write.")] = Path("plan.html"),
) -> None:
    """Write an interactive 3-D view (self-contained HTML) of one or more plans."""
    from .view import write_view_files

    path = write_view_files(results, out)
    typer.echo(f"wrote {path}")


@app.command()
def warmup() -> None:
    """Compile the numba kernels into numba's cache once after installing, so the first plan starts fast."""
    from .warmup import warm_up

    done = warm_up()
    typer.echo(
        f"numba kernels: {done.compiled} compiled into numba's cache, {done.loaded} loaded from it "
        f"({done.seconds:.1f} s)"
    )


def main() -> None:
    """Entry point of the ``uavplan`` script (exit codes: 0 done, 1 study incomplete, 2 bad input, 70 internal
    error, 130 interrupted)."""
    try:
        app()
    finally:
        import gc

        # The command is done and its files are closed: leave numba's, LLVM's and matplotlib's objects to
        # the OS instead of collecting them at interpreter exit (0.2 s of a plan, a fifth of a cost call).
        # Only here, in the script: in-process callers (tests, notebooks) keep a normal collector.
        # Not after OMPL ran: its nanobind module reports every bound object still alive at exit as a leak
        # ("nanobind: leaked …"), and objects frozen here are never collected, so it would report them all.
        if "ompl._ompl" not in sys.modules:
            gc.freeze()


if __name__ == "__main__":
    main()
