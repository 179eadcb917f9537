"""Fuzzing what export, view and fly read from a result.json: a damaged file is one ``error:`` line, exit 2.

One small plan on the default scenario is written once; every example damages one value of it (NaN,
infinity, a wrong type or shape, a missing key, a huge or negative number) and runs ``export``, ``view``
(with plotly) and ``fly --plan`` on the result. Each must exit 0 or 2 with no traceback (the contract
``invoke`` checks); an undamaged copy must export, and a NaN in ``flight_path`` (the reported case) must
be refused by every reader.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import math
import tempfile
from functools import cache
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_cli_fuzz import invoke

from uavplan.planner import plan_path, write_plan
from uavplan.scenario import default_scenario

HAS_PLOTLY = importlib.util.find_spec("plotly") is not None
FLY_FAST = ["--no-figures", "--time-limit", "0.5", "--dt", "0.1"]


@cache
def _result_doc() -> dict[str, Any]:
    """result.json of a tiny feasible plan on the default scenario (planned once per session)."""
    plan = plan_path(default_scenario(), "acosrar", pop_size=20, iterations=3, seed=2)
    assert plan.result.feasible
    out = Path(tempfile.mkdtemp(prefix="uavplan-resultfuzz-"))
    write_plan(plan, out, figures=False)
    doc: dict[str, Any] = json.loads((out / "result.json").read_text(encoding="utf-8"))
    return doc


BAD_VALUES = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, None, "x", "", True, [], {}, [1.0], [[1.0, 2.0]], 1e308, -1e308]),
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=True, allow_infinity=True),
)


@st.composite
def damaged(draw: st.DrawFn) -> tuple[str, dict[str, Any]]:
    """The result.json with one value replaced or one key removed, and what was done (for the report)."""
    doc = copy.deepcopy(_result_doc())
    # Walk down from the top, one key or index at a time, so that every block is as likely as the long
    # point lists (a uniform pick over every location would almost always land in flight_path).
    where: tuple[Any, ...] = ()
    parent: Any = None
    node: Any = doc
    last: Any = None
    while isinstance(node, dict | list) and node and (not where or draw(st.booleans())):
        last = draw(st.sampled_from(sorted(node))) if isinstance(node, dict) else draw(st.integers(0, len(node) - 1))
        parent, node, where = node, node[last], (*where, last)
    if isinstance(parent, dict) and draw(st.booleans()):
        del parent[last]
        return f"removed {where}", doc
    value = draw(BAD_VALUES)
    parent[last] = value
    return f"{where} = {value!r}", doc


def _write(doc: dict[str, Any], folder: Path) -> Path:
    path = folder / "result.json"
    # allow_nan: Python's json writes NaN and Infinity, as a damaged or hand-edited file may hold them.
    path.write_text(json.dumps(doc, allow_nan=True), encoding="utf-8")
    return path


def _readers(result: Path, folder: Path) -> list[list[str]]:
    runs = [["export", str(result), "--format", "csv", "--origin", "52,5,0", "--out", str(folder / "p.csv")]]
    if HAS_PLOTLY:
        runs.append(["view", str(result), "--out", str(folder / "v.html")])
    runs.append(["fly", "--plan", str(result), "--out", str(folder / "fly"), *FLY_FAST])
    return runs


@pytest.mark.timeout(180)  # 60 examples take 10-30 s; a loaded machine and hypothesis' shrinking of a failure more
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(damaged())
def test_a_damaged_result_json_is_one_error_line_never_an_internal_error(case: tuple[str, dict[str, Any]]) -> None:
    what, doc = case
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        result = _write(doc, folder)
        for args in _readers(result, folder):
            res = invoke(args)  # exit 0 or 2, one error line, no traceback
            assert res.exit_code in (0, 2), what


@pytest.mark.parametrize("key", ["flight_path", "path_abs", "path"])
def test_nan_coordinates_are_refused_by_every_reader(key: str, tmp_path: Path) -> None:
    doc = copy.deepcopy(_result_doc())
    doc[key][1][0] = math.nan
    result = _write(doc, tmp_path)
    for args in _readers(result, tmp_path):
        if args[0] == "fly" and key != "flight_path":
            continue  # fly follows flight_path (path_abs only without it) and never reads the other two
        res = invoke(args)
        assert res.exit_code == 2, args
        assert f"{key}[1][0]" in res.stderr or f"'{key}'" in res.stderr, res.stderr


def test_the_undamaged_file_is_read_by_every_reader(tmp_path: Path) -> None:
    result = _write(_result_doc(), tmp_path)
    for args in _readers(result, tmp_path):
        assert invoke(args).exit_code == 0, args
    assert (tmp_path / "p.csv").is_file()


def test_a_damaged_terrain_size_is_refused_before_the_terrain_is_made(tmp_path: Path) -> None:
    doc = copy.deepcopy(_result_doc())
    doc["terrain_record"]["synthetic"]["height"] = 100_000  # 40 million cells to generate, were it believed
    res = invoke(["view" if HAS_PLOTLY else "export", str(_write(doc, tmp_path)), "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "terrain_record.synthetic is not the scenario's map_size [400, 340]" in res.stderr
