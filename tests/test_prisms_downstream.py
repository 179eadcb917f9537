"""Prisms downstream of the cost: result.json, the figures, the HTML view, export, the flight-path checks, the DWA
and OMPL validity treat ``scenario.prisms`` as they treat the cylinders.

The map is the default scenario's synthetic hills without its cylinders: a tall wall prism stands across the
straight start-goal line, and a concave L-shaped building with a courtyard (a hole) stands off it.
"""

from __future__ import annotations

import json
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from uavplan.resultfile import read_plan_file
from uavplan.scenario import Cylinders, Prisms, Scenario, default_scenario, prisms_from_list, prisms_to_list

# A wall 160 long and 10 thick across the start-goal line at its middle, from below the lowest ground to far above
# the band (no path can climb over it); its corners are not round numbers so that their floats must read back.
_DIR = np.array([340.0, 280.0]) / np.hypot(340.0, 280.0)
_NORMAL = np.array([-_DIR[1], _DIR[0]])
_MID = np.array([200.0, 170.0])
WALL = [_MID + a * 80.0 * _NORMAL + b * 5.0 * _DIR for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
# An L-shaped (concave) building with a square courtyard, off the straight line.
L_SHAPE = [(300.0, 40.0), (380.0, 40.0), (380.0, 70.0), (330.0, 70.0), (330.0, 120.0), (300.0, 120.0)]
COURTYARD = [(305.0, 45.0), (320.0, 45.0), (320.0, 60.0), (305.0, 60.0)]


def wall_prisms() -> Prisms:
    """The wall (to the sky) and the L building with its courtyard."""
    return Prisms.from_footprints(
        [[np.array(WALL)], [np.array(L_SHAPE), np.array(COURTYARD)]],
        base=np.array([0.0, 50.0]),
        height=np.array([1000.0, 150.5]),
        names=["the wall", "L block"],
    )


@cache
def wall_scenario() -> Scenario:
    """The default scenario's hills and mission with the two prisms in place of its cylinders."""
    return replace(default_scenario(), obstacles=Cylinders.from_rows([]), prisms=wall_prisms())


def _same_prisms(a: Prisms, b: Prisms) -> bool:
    """Bit-identical prisms (every array and name)."""
    return a.names == b.names and all(
        np.array_equal(getattr(a, k), getattr(b, k))
        for k in ("vertices", "ring_start", "prism_ring", "base", "height", "pad")
    )


# ----------------------------------------------------------------------------------------------
# result.json


def test_prism_records_round_trip_exactly_through_json() -> None:
    prisms = wall_prisms().inflated(0.1, 0.0)  # a pad that is not a round number either
    text = json.dumps(prisms_to_list(prisms))
    assert _same_prisms(prisms_from_list(json.loads(text)), prisms)
    assert prisms_from_list([]).count == 0


def test_describe_names_prisms_only_when_there_are_some() -> None:
    assert "prisms" not in default_scenario().describe()  # cylinder-only descriptions (and study hashes) unchanged
    rec = wall_scenario().describe()["prisms"]
    assert [r["name"] for r in rec] == ["the wall", "L block"]
    assert len(rec[1]["rings"]) == 2 and rec[1]["height"] == 150.5


@cache
def _planned(out: Path) -> Path:
    """A small plan of the wall scenario written to ``out``; its result.json."""
    from uavplan.planner import plan_path, write_plan

    plan = plan_path(wall_scenario(), "acosrar", pop_size=20, iterations=3, seed=2)
    write_plan(plan, out, figures=False)
    return out / "result.json"


@pytest.fixture(scope="module")
def result_json(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _planned(tmp_path_factory.mktemp("wallplan"))


def test_result_json_reads_back_the_prisms(result_json: Path) -> None:
    back = read_plan_file(result_json)
    assert _same_prisms(back.scenario.prisms, wall_scenario().prisms)


def test_result_json_without_prisms_still_loads(result_json: Path, tmp_path: Path) -> None:
    doc = json.loads(result_json.read_text(encoding="utf-8"))
    del doc["scenario"]["prisms"]
    old = tmp_path / "result.json"
    old.write_text(json.dumps(doc), encoding="utf-8")
    assert read_plan_file(old).scenario.prisms.count == 0


@pytest.mark.parametrize(
    ("damage", "says"),
    [
        (lambda r: r[0]["rings"][0][1].__setitem__(0, float("nan")), "rings"),
        (lambda r: r[0]["rings"][0].__setitem__(slice(2, None), []), "rings"),
        (lambda r: r[1].__setitem__("height", -1.0), "height"),
        (lambda r: r[1].pop("base"), "base"),
        (lambda r: r[0].__setitem__("name", 3), "name"),
    ],
)
def test_damaged_prism_records_are_refused(result_json: Path, tmp_path: Path, damage, says: str) -> None:  # type: ignore[no-untyped-def]
    from uavplan.errors import ExportError

    doc = json.loads(result_json.read_text(encoding="utf-8"))
    damage(doc["scenario"]["prisms"])
    bad = tmp_path / "result.json"
    bad.write_text(json.dumps(doc, allow_nan=True), encoding="utf-8")
    with pytest.raises(ExportError, match=says):
        read_plan_file(bad)
