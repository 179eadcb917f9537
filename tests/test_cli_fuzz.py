"""Fuzzing the command line in-process: no input, valid or broken, may end in a traceback.

Every command run here must exit 0 or 2, print no traceback, and on failure print exactly one
``error: …`` line on stderr. A scenario built valid must plan a feasible path or say that none
exists. Budgets are tiny (a few ants, one or two iterations) so that a few hundred examples run
in well under a minute.
"""

from __future__ import annotations

import json
import math
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context
from typer.testing import CliRunner

from uavplan.cli import EXIT_INTERNAL, app

UAV_SIZE = 1.0  # D of the default cost; a point within R + D of an axis is inside the cylinder
FAST = ["--pop", "6", "--iters", "1", "--no-figures"]

runner = CliRunner()


def invoke(args: list[str]) -> Any:
    """Run ``uavplan ARGS`` in-process and check the contract every command keeps."""
    res = runner.invoke(app, args)
    out, err = res.stdout, res.stderr
    context = f"uavplan {' '.join(args)}\nstdout: {out}\nstderr: {err}\nexception: {res.exception!r}"
    if currently_in_test_context():
        event(f"{args[0]} exit {res.exit_code}")
    assert res.exit_code in (0, 2), context
    assert "Traceback" not in out + err, context
    assert res.exception is None or isinstance(res.exception, SystemExit), context
    if res.exit_code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), context
    assert "was not written" not in err, context  # a figure that fails is a bug, not a user error
    return res


# ------------------------------------------------------------------------------------ TOML text


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def to_toml(doc: Mapping[str, Any]) -> str:
    """A scenario dict as TOML: scalars first, then tables, then arrays of tables."""
    lines = [f"{k} = {_value(v)}" for k, v in doc.items() if not isinstance(v, Mapping | list) or k == "name"]
    for key, table in doc.items():
        if isinstance(table, Mapping):
            lines.append(f"[{key}]")
            lines += [f"{k} = {_value(v)}" for k, v in table.items()]
    for key, rows in doc.items():
        if isinstance(rows, list) and key != "name":
            for row in rows:
                lines.append(f"[[{key}]]")
                lines += [f"{k} = {_value(v)}" for k, v in row.items()]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------ scenarios

finite = st.floats(-1e3, 1e3, allow_nan=False)
weird_number = st.one_of(
    st.just(math.nan), st.just(math.inf), st.just(-math.inf), st.just(1e308), st.just(-1.0), st.text(max_size=4)
)


@st.composite
def valid_scenario(draw: st.DrawFn) -> dict[str, Any]:
    """A scenario that is valid by construction; obstacles either span every altitude or float far above."""
    width = draw(st.integers(2, 160))
    height = draw(st.integers(2, 120))
    point = st.tuples(st.floats(1, width), st.floats(1, height), st.floats(0, 300))
    start, goal = draw(point), draw(point)
    assume(math.hypot(goal[0] - start[0], goal[1] - start[1]) > 0)
    zmin = draw(st.floats(0, 150))
    zmax = zmin + draw(st.floats(1, 200))
    obstacles = []
    for _ in range(draw(st.integers(0, 4))):
        spans = draw(st.booleans())
        obstacles.append(
            {
                "center": [draw(st.floats(-20, width + 20)), draw(st.floats(-20, height + 20))],
                "base": 0.0 if spans else 5000.0,  # 5 km is above every synthetic hill and band
                "radius": draw(st.floats(0, 40)),
                "height": 1e4 if spans else draw(st.floats(0, 100)),
            }
        )
    # Keep start and goal outside every spanning cylinder (an independent check of the geometry).
    for o in obstacles:
        if o["base"] == 0.0:
            for p in (start, goal):
                assume(math.hypot(p[0] - o["center"][0], p[1] - o["center"][1]) > o["radius"] + UAV_SIZE + 1e-6)
    return {
        "name": "fuzz",
        "terrain": {"synthetic": {"seed": draw(st.integers(0, 5)), "width": width, "height": height}},
        "mission": {
            "start": list(start),
            "goal": list(goal),
            "altitude": [zmin, zmax],
            "waypoints": draw(st.integers(1, 6)),
        },
        "obstacles": obstacles,
    }


@st.composite
def broken_scenario(draw: st.DrawFn) -> tuple[str, str]:
    """A valid scenario with one thing wrong, as (what is wrong, TOML text or not TOML at all)."""
    doc = draw(valid_scenario())
    how = draw(
        st.sampled_from(
            [
                "missing_mission",
                "missing_start",
                "missing_terrain",
                "both_sources",
                "wrong_type",
                "weird_number",
                "unknown_key",
                "huge_map",
                "tiny_map",
                "off_map",
                "inside",
                "same_point",
                "band",
                "waypoints",
                "bad_seed",
                "missing_dem",
                "not_toml",
                "negative_radius",
            ]
        )
    )
    mission = doc["mission"]
    if how == "missing_mission":
        del doc["mission"]
    elif how == "missing_start":
        del mission["start"]
    elif how == "missing_terrain":
        del doc["terrain"]
    elif how == "both_sources":
        doc["terrain"]["dem"] = "x.tif"
    elif how == "wrong_type":
        mission[draw(st.sampled_from(["start", "goal", "altitude", "waypoints"]))] = draw(
            st.sampled_from(["high", True, [1, 2], {"a": 1}])
        )
    elif how == "weird_number":
        field = draw(st.sampled_from(["start", "goal", "altitude"]))
        values = list(mission[field])
        values[draw(st.integers(0, len(values) - 1))] = draw(weird_number)
        if field != "altitude" or not isinstance(values[1], float) or math.isfinite(values[1]):
            assume(not all(isinstance(v, float) and math.isfinite(v) for v in values))
        mission[field] = values
    elif how == "unknown_key":
        doc[draw(st.sampled_from(["mission", "terrain"]))]["colour"] = "red"
    elif how == "huge_map":
        doc["terrain"]["synthetic"].update(width=100_000, height=100_000)
    elif how == "tiny_map":
        doc["terrain"]["synthetic"].update(width=draw(st.integers(-3, 1)))
    elif how == "off_map":
        mission["goal"][0] = doc["terrain"]["synthetic"]["width"] + draw(st.floats(0.01, 1e6))
    elif how == "inside":
        x, y = mission["start"][:2]
        doc["obstacles"].append({"center": [x, y], "base": 0.0, "radius": 5.0, "height": 1e4})
    elif how == "same_point":
        mission["goal"] = [*mission["start"][:2], mission["goal"][2]]
    elif how == "band":
        mission["altitude"] = draw(st.sampled_from([[200.0, 100.0], [150.0, 150.0], [-10.0, 100.0]]))
    elif how == "waypoints":
        mission["waypoints"] = draw(st.sampled_from([0, -2, 10**6]))
    elif how == "bad_seed":
        doc["terrain"]["synthetic"]["seed"] = -1
    elif how == "missing_dem":
        doc["terrain"] = {"dem": "no/such/dem.tif"}
    elif how == "negative_radius" and doc["obstacles"]:
        doc["obstacles"][0]["radius"] = -1.0
    elif how == "negative_radius":
        doc["obstacles"] = [{"center": [1, 1], "base": 0, "radius": -1.0, "height": 10}]
    if how == "not_toml":
        garbage = ["[mission\nstart = 1", "= = =", "\x00\x01binary", "[terrain]\ndem = 'a'\n[terrain]"]
        return how, draw(st.sampled_from(garbage))
    return how, to_toml(doc)


def _scenario_file(text: str) -> Path:
    folder = Path(tempfile.mkdtemp(prefix="uavplan-fuzz-"))
    path = folder / "scenario.toml"
    path.write_text(text, encoding="utf-8")
    return path


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(doc=valid_scenario())
def test_valid_scenarios_plan_or_say_none_exists(doc: dict[str, Any]) -> None:
    res = invoke(["plan", "-s", str(_scenario_file(to_toml(doc))), *FAST])
    if res.exit_code == 0:
        assert "feasible" in res.stdout and "best cost" in res.stdout
        assert "flight path:" in res.stdout
    else:  # or a start or goal closer to the ground or an obstacle than the default safety margins
        # (flight mode: a map where no path was found names the constraint, "no path keeps ..." / "no path stays ...")
        assert any(
            why in res.stderr
            for why in (
                "no feasible path",
                "no path keeps",
                "no path stays",
                "below the ground clearance",
                "obstacle margin",
            )
        )


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=broken_scenario())
def test_broken_scenarios_are_one_line_errors(case: tuple[str, str]) -> None:
    how, text = case
    event(how)
    res = invoke(["plan", "-s", str(_scenario_file(text)), *FAST])
    # A wrong type may still be a valid value (altitude = [1, 2]); every other corruption is an error.
    assert res.exit_code == 2 or (how == "wrong_type" and "feasible" in res.stdout), res.stdout


# ------------------------------------------------------------------------------------ plan options


def rarely(draw: st.DrawFn, good: st.SearchStrategy[Any], bad: st.SearchStrategy[Any]) -> Any:
    """A value from ``good`` five times in six, else from ``bad``: most examples then get past the checks."""
    return draw(bad) if draw(st.sampled_from([False] * 5 + [True])) else draw(good)


bad_flight_number = st.sampled_from(["0", "-1", "nan", "inf", "1e-9", "abc", "1e12"])
bad_int = st.one_of(st.integers(-5, 0), st.just(10**12), st.text(max_size=3))
param_value = st.one_of(
    st.integers(-3, 3).map(str), st.floats(-2, 2).map(repr), st.sampled_from(["abc", "nan", "NaN", "Infinity", "null"])
)


@st.composite
def plan_options(draw: st.DrawFn) -> list[str]:
    from uavplan.optimisers import REGISTRY, available

    available()
    algorithm = rarely(draw, st.sampled_from(sorted(REGISTRY)), st.sampled_from(["nope", "ACO_R", ""]))
    args = ["plan", "-a", algorithm, "--no-figures"]
    args += ["--pop", str(rarely(draw, st.integers(1, 8), bad_int))]
    args += ["--iters", str(rarely(draw, st.integers(1, 2), bad_int))]
    if draw(st.booleans()):
        args += ["--evals", str(rarely(draw, st.integers(1, 40), st.integers(-2, 0)))]
    args += [
        "--seed",
        str(rarely(draw, st.integers(0, 2**70), st.one_of(st.integers(-(2**40), -1), st.text(max_size=2)))),
    ]
    args += ["-n", str(rarely(draw, st.integers(1, 4), st.sampled_from([0, -2, 10**6])))]
    args += ["--profile", rarely(draw, st.sampled_from(["paper", "code"]), st.sampled_from(["matlab", ""]))]
    args += ["--smoothing", rarely(draw, st.sampled_from(["auto", "csaps", "bspline", "none"]), st.just("spline"))]
    if algorithm in REGISTRY and draw(st.booleans()):
        names = sorted(REGISTRY[algorithm].defaults())
        key = draw(st.sampled_from([*names, "bogus", ""]))
        args += ["--param", f"{key}={draw(param_value)}" if draw(st.booleans()) else key]
    return args


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(args=plan_options())
def test_plan_options(args: list[str]) -> None:
    res = invoke(args)
    if res.exit_code == 0:
        assert "best cost" in res.stdout


# ------------------------------------------------------------------------------------ waypoint CSVs

bad_cell = st.sampled_from(["", "nan", "inf", "x", "1e999", "1,2", '"3"', "-1", "1e6"])


@st.composite
def waypoint_csv(draw: st.DrawFn) -> bytes:
    """A waypoint CSV on the default map (400 x 340), usually well formed, sometimes broken in one place."""
    header = rarely(draw, st.just("path,x,y,z"), st.sampled_from(["x,y,z", "", "path;x;y;z", "PATH, X, Y, Z"]))
    rows = []
    for _ in range(draw(st.integers(0, 8))):
        row = [
            str(draw(st.integers(0, 3))),
            repr(draw(st.floats(1, 400))),
            repr(draw(st.floats(1, 340))),
            repr(draw(st.floats(0, 300))),
        ]
        if draw(st.integers(0, 9)) == 0:  # one broken cell, a missing one or an extra one
            i = draw(st.integers(0, 3))
            row = draw(st.sampled_from([[*row[:i], draw(bad_cell), *row[i + 1 :]], row[:i], [*row, "9"]]))
        rows.append(",".join(row))
    data = "\n".join([header, *rows]).encode("utf-8")
    return b"\xff\xfe\x00garbage" + data if draw(st.integers(0, 15)) == 0 else data


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=waypoint_csv())
def test_cost_csv(data: bytes) -> None:
    path = Path(tempfile.mkdtemp(prefix="uavplan-fuzz-")) / "paths.csv"
    path.write_bytes(data)
    res = invoke(["cost", "-w", str(path), "--json"])
    if res.exit_code == 0:
        assert all("total" in json.loads(line) for line in res.stdout.splitlines())


# ------------------------------------------------------------------------------------ fly options

flight_number = st.one_of(st.floats(0.05, 0.5), st.sampled_from(["0", "-1", "nan", "inf", "1e-9", "abc"]))


@pytest.fixture(scope="module")
def straight_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from uavplan.local.globalpath import absolute_point
    from uavplan.scenario import default_scenario

    sc = default_scenario()
    start, goal = absolute_point(sc, sc.start), absolute_point(sc, sc.goal)
    path = tmp_path_factory.mktemp("plan") / "result.json"
    path.write_text(json.dumps({"flight_path": [start.tolist(), goal.tolist()]}))
    return path


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_fly_options(straight_plan: Path, data: st.DataObject) -> None:
    draw = data.draw
    dt = rarely(draw, st.floats(0.05, 0.5), bad_flight_number)
    horizon = rarely(draw, st.floats(0.5, 2.0), bad_flight_number)
    speed = rarely(draw, st.floats(0.5, 20.0), bad_flight_number)
    time_limit = rarely(draw, st.floats(0.1, 2.0), bad_flight_number)
    prediction = rarely(draw, st.sampled_from(["constant_velocity", "model"]), st.just("psychic"))
    obstacle = rarely(
        draw, st.sampled_from([None, "200,170,200,10,1,0,0"]), st.sampled_from(["1,2,3", "a,b,c,d,e,f,g"])
    )
    out = Path(tempfile.mkdtemp(prefix="uavplan-fuzz-"))
    args = ["fly", "--plan", str(straight_plan), "-o", str(out), "--no-figures", "--dt", str(dt)]
    args += ["--horizon", str(horizon)]
    args += ["--max-speed", str(speed), "--time-limit", str(time_limit), "--prediction", prediction]
    if obstacle:
        args += ["--obstacle", obstacle]
    res = invoke(args)
    if res.exit_code == 0:
        assert "the goal" in res.stdout and (out / "flight.json").is_file()


# ------------------------------------------------------------------------------------ experiment


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seeds=st.sampled_from(["1", "0", "-1", "x"]),
    jobs=st.sampled_from(["1", "0"]),
    waypoints=st.sampled_from(["2", "a", "0", "", "2,3"]),
    algorithms=st.sampled_from(["acor", "", "acor,nope", "pso,acor"]),
    reference=st.sampled_from([None, "acor", "cmaes"]),
)
def test_experiment_options(seeds, jobs, waypoints, algorithms, reference) -> None:
    out = Path(tempfile.mkdtemp(prefix="uavplan-fuzz-"))
    args = ["experiment", "-s", "default", "--pop", "5", "--iters", "1", "--seeds", seeds, "--jobs", jobs]
    args += ["-n", waypoints, "-a", algorithms, "-o", str(out)]
    if reference:
        args += ["--reference", reference]
    res = invoke(args)
    if res.exit_code == 0:
        assert (out / "results.db").is_file()


# ------------------------------------------------------------------------------------ fixed cases


def test_reported_crashes_are_one_line_errors(tmp_path: Path) -> None:
    """The inputs that crashed with a traceback before the handler existed (issue 12), one by one."""
    no_obstacles = _scenario_file(
        to_toml(
            {
                "terrain": {"synthetic": {"seed": 3, "width": 200, "height": 150}},
                "mission": {"start": [20, 20, 150], "goal": [180, 130, 150]},
            }
        )
    )
    res = invoke(["plan", "-s", str(no_obstacles), *FAST, "-o", str(tmp_path / "none")])
    assert res.exit_code == 0 and "min clearance to obstacles none" in res.stdout
    assert (tmp_path / "none" / "result.json").is_file()
    same = _scenario_file(no_obstacles.read_text().replace("goal = [180, 130, 150]", "goal = [20, 20, 120]"))
    assert "same map position" in invoke(["plan", "-s", str(same), *FAST]).stderr
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    for out, why in ((a_file, "is an existing file"), (a_file / "sub", "cannot write")):
        for cmd in (["plan", *FAST], ["experiment", "-s", "default", "--seeds", "1", *FAST[:4]]):
            res = invoke([*cmd, "-o", str(out)])
            assert res.exit_code == 2 and why in res.stderr
    cases = [
        (["plan", "-a", "cmaes", "-p", "sigma0=abc", *FAST], "sigma0: Input should be a valid number"),
        (["plan", "-a", "acosrar", "-p", "q=-1", *FAST], "q: Input should be greater than 0"),
        (["plan", "--seed", "-1", *FAST], "--seed"),
        (["experiment", "--seeds", "0", "-s", "default"], "--seeds"),
        (["cost", "-w", str(tmp_path)], "is a folder"),
        (["plan", "--pop", "100000000", "--no-figures"], "is more than the limit"),
    ]
    for args, message in cases:
        res = invoke(args)
        assert res.exit_code == 2 and message in res.stderr, res.stderr
    huge = _scenario_file(
        no_obstacles.read_text().replace("width = 200, height = 150", "width = 100000, height = 100000")
    )
    res = invoke(["plan", "-s", str(huge), *FAST])
    assert res.exit_code == 2 and "cells is more than the limit" in res.stderr


def test_internal_errors_are_one_line_with_exit_70(monkeypatch: pytest.MonkeyPatch) -> None:
    """An unexpected exception becomes one ``internal error`` line and exit 70; --debug shows the traceback."""
    import uavplan.planner

    def broken(*args: Any, **kwargs: Any) -> None:
        raise ZeroDivisionError("simulated bug")

    monkeypatch.setattr(uavplan.planner, "plan_path", broken)
    res = runner.invoke(app, ["plan", *FAST])
    assert res.exit_code == EXIT_INTERNAL
    assert res.stderr.strip() == (
        "internal error: ZeroDivisionError: simulated bug (run with --debug for the traceback)"
    )
    res = runner.invoke(app, ["plan", *FAST, "--debug"])
    assert isinstance(res.exception, ZeroDivisionError)


def test_figure_failure_keeps_the_plan(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A figure that cannot be drawn is reported by name; path.csv and result.json are still written."""
    import uavplan.figure_worker
    import uavplan.plotting

    def broken(*args: Any, **kwargs: Any) -> None:
        raise RuntimeError("no display")

    monkeypatch.setattr(uavplan.plotting, "plot_top", broken)
    # Drawn in this process, where the patch is (tests/test_figure_worker.py fails a figure in the worker).
    monkeypatch.setattr(uavplan.figure_worker, "spare_core", lambda: False)
    res = runner.invoke(app, ["plan", "--pop", "6", "--iters", "1", "-o", str(tmp_path)])
    assert res.exit_code == 0, res.stderr
    # A six-ant plan may also break a flight limit: those warnings name corners, not files.
    written = [line for line in res.stderr.splitlines() if "was not written" in line]
    assert written == ["warning: top.png was not written: RuntimeError: no display"]
    assert all(line.startswith("warning: ") for line in res.stderr.splitlines())
    for name in ("path.csv", "result.json", "view3d.png", "convergence.png"):
        assert (tmp_path / name).is_file()
    assert not (tmp_path / "top.png").exists()


def test_bare_command_and_help_exit_zero_and_mention_debug() -> None:
    assert runner.invoke(app, []).exit_code == 0
    res = runner.invoke(app, ["--help"])
    assert res.exit_code == 0 and "--debug" in res.stdout


@pytest.mark.parametrize(
    ("width", "height", "start", "goal"),
    [
        (200, 150, (20, 20, 150), (180, 130, 150)),  # no obstacles at all
        (3, 3, (1, 1, 150), (3, 3, 150)),  # a 3 x 3 map
        (200, 150, (20, 20, 150), (20.5, 20, 150)),  # start and goal half a cell apart
    ],
)
def test_degenerate_missions_plan_plot_and_fly(tmp_path: Path, width, height, start, goal) -> None:
    """Valid corner cases go through plan (with figures) and fly, clearances reported as 'none'."""
    scenario = _scenario_file(
        to_toml(
            {
                "terrain": {"synthetic": {"seed": 3, "width": width, "height": height}},
                "mission": {"start": list(start), "goal": list(goal)},
                # the 3 x 3 map has a 450 m peak between start and goal: the band at the waypoints only
                "safety": {"ground_clearance": "waypoints"},
            }
        )
    )
    res = invoke(["plan", "-s", str(scenario), "--pop", "8", "--iters", "2", "-o", str(tmp_path)])
    assert res.exit_code == 0 and "min clearance to obstacles none" in res.stdout
    for name in ("path.csv", "result.json", "view3d.png", "top.png", "convergence.png"):
        assert (tmp_path / name).stat().st_size > 0
    res = invoke(["fly", "-s", str(scenario), "--plan", str(tmp_path / "result.json"), "-o", str(tmp_path), "--no-gif"])
    assert res.exit_code == 0 and "static none, moving none" in res.stdout
    assert (tmp_path / "fly.png").stat().st_size > 0


def test_fuzzer_findings_stay_fixed(straight_plan: Path, tmp_path: Path) -> None:
    """Inputs the fuzzer found that allocated without bound or ran for days: now refused up front."""
    fly = ["fly", "--plan", str(straight_plan), "-o", str(tmp_path), "--no-figures", "--time-limit", "1"]
    cases = [
        (["plan", "--pop", "2", "--iters", "1000000000000", "--no-figures"], "more than the limit"),
        ([*fly, "--horizon", "1e12", "--dt", "0.5"], "check points per rollout"),
        ([*fly, "--max-speed", "1e12", "--dt", "0.5", "--horizon", "1"], "stopping from full speed"),
    ]
    for args, message in cases:
        res = invoke(args)
        assert res.exit_code == 2 and message in res.stderr, res.stderr
