"""``uavplan cost``: JSON lines and table output, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavplan import cli
from uavplan.cost import evaluate_paths
from uavplan.scenario import default_scenario, paper_scenario
from uavplan.world.terrain import DATA_DIR_ENV

KEYS = ["path", "total", "length", "threat", "altitude", "smoothness", "feasible"]

# Path 3 (two waypoints, rows split by path 1's), path 1 (one waypoint), path 7 (two, the second
# below the altitude band: infeasible) on the default 400 x 340 map.
CSV_ROWS = [
    ("3", "60", "60", "150"),
    ("1", "200", "40", "140"),
    ("3", "120", "110", "160"),
    ("7", "100", "300", "150"),
    ("7", "200", "300", "20"),
]
PATHS = {
    3: [(60.0, 60.0, 150.0), (120.0, 110.0, 160.0)],
    1: [(200.0, 40.0, 140.0)],
    7: [(100.0, 300.0, 150.0), (200.0, 300.0, 20.0)],
}


def write_csv(path: Path, rows: list[tuple[str, ...]], header: str = "path,x,y,z") -> Path:
    path.write_text(header + "\n" + "".join(",".join(r) + "\n" for r in rows), encoding="utf-8")
    return path


def run_main(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """Run the installed entry point (``uavplan.cli:main``) in-process: exit code, stdout, stderr."""
    monkeypatch.setattr(sys, "argv", ["uavplan", *args])
    with pytest.raises(SystemExit) as info:
        cli.main()
    out = capsys.readouterr()
    code = info.value.code
    return (0 if code is None else int(code)), out.out, out.err


def run_subprocess(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavplan.cli", *args],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=120,
        check=False,
    )


def expected_rows(scenario_paths: dict[int, list[tuple[float, float, float]]]) -> dict[int, dict[str, object]]:
    sc = default_scenario()
    out = {}
    for pid, wps in scenario_paths.items():
        out[pid] = {"path": pid, **evaluate_paths(sc, np.array([wps])).row(0)}
    return out


def assert_one_line_error(code: int, out: str, err: str, *needles: str) -> None:
    assert code == 2, (code, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    for needle in needles:
        assert needle in lines[0], (needle, err)
    assert "Traceback" not in err


# ------------------------------------------------------------------------------------------------
# output


def test_json_lines_subprocess(tmp_path: Path) -> None:
    csv = write_csv(tmp_path / "w.csv", CSV_ROWS)
    proc = run_subprocess("cost", "--scenario", "default", "--waypoints", str(csv), "--json")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 3
    rows = [json.loads(line) for line in lines]
    assert [r["path"] for r in rows] == [3, 1, 7]  # order of first appearance
    expect = expected_rows(PATHS)
    for r in rows:
        assert list(r) == KEYS
        e = expect[r["path"]]
        for k in KEYS[1:-1]:
            if e[k] is None:
                assert r[k] is None, (r, k)
            else:
                assert r[k] == pytest.approx(e[k], rel=1e-12)
        assert r["feasible"] is e["feasible"]
    # Path 7 dips below the band: altitude and total are infinite -> null, and not feasible.
    r7 = rows[2]
    assert r7["altitude"] is None and r7["total"] is None and r7["feasible"] is False
    assert isinstance(r7["length"], float) and math.isfinite(r7["length"])
    assert '"altitude": null' in lines[2] and "Infinity" not in proc.stdout


def test_json_lines_match_hand_values(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # Flat map through a TOML scenario: start (10, 10, 150) -> (40, 50, 150) -> goal (70, 10, 150).
    np.save(tmp_path / "flat.npy", np.zeros((100, 100)))
    toml = tmp_path / "flat.toml"
    toml.write_text(
        '[terrain]\ndem = "flat.npy"\n[mission]\nstart = [10, 10, 150]\ngoal = [70, 10, 150]\nwaypoints = 1\n',
        encoding="utf-8",
    )
    csv = write_csv(tmp_path / "w.csv", [("0", "40", "50", "150"), ("5", "40", "10", "170")])
    code, out, err = run_main(monkeypatch, capsys, "cost", "-s", str(toml), "-w", str(csv), "--json")
    assert code == 0, err
    first, second = (json.loads(line) for line in out.strip().splitlines())
    turn = math.degrees(math.atan2(2400.0, -700.0))
    assert first == pytest.approx(
        {"path": 0, "total": 500 + turn, "length": 100.0, "threat": 0.0, "altitude": 0.0, "smoothness": turn}
        | {"feasible": True}
    )
    # Straight line with a bump of 20 m at the middle: two equal segments climbing then descending.
    seg = math.hypot(30.0, 20.0)
    climb = 2 * math.degrees(math.atan2(20.0, 30.0))
    assert second["length"] == pytest.approx(2 * seg)
    assert second["altitude"] == pytest.approx(20.0)
    assert second["smoothness"] == pytest.approx(climb)
    assert second["total"] == pytest.approx(5 * 2 * seg + 10 * 20 + climb)


def test_table_mode(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    csv = write_csv(tmp_path / "w.csv", CSV_ROWS)
    code, out, err = run_main(monkeypatch, capsys, "cost", "--waypoints", str(csv))
    assert code == 0, err
    assert "flight cost on default" in out
    for col in KEYS:
        assert col in out
    cells = [[c.strip() for c in line.strip().strip("│|").split("│")] for line in out.splitlines()]
    body = [row for row in cells if row and row[0].isdigit()]
    assert [row[0] for row in body] == ["3", "1", "7"]
    expect = expected_rows(PATHS)
    for row in body:
        e = expect[int(row[0])]
        shown = ["inf" if e[k] is None else f"{e[k]:.3f}" for k in KEYS[1:-1]]
        assert row[1:] == [*shown, str(e["feasible"])], row
    assert body[2][1] == "inf" and body[2][-1] == "False"


def test_paper_scenario_with_dem(
    tmp_path: Path, paper_dem: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv(DATA_DIR_ENV, raising=False)
    csv = write_csv(tmp_path / "w.csv", [("1", "400", "400", "150"), ("1", "600", "600", "150")])
    code, out, err = run_main(
        monkeypatch, capsys, "cost", "-s", "paper:1", "--dem", str(paper_dem), "-w", str(csv), "--json"
    )
    assert code == 0, err
    row = json.loads(out)
    sc = paper_scenario(1, dem=paper_dem)
    expect = evaluate_paths(sc, np.array([[(400.0, 400.0, 150.0), (600.0, 600.0, 150.0)]])).row(0)
    assert row == {"path": 1, **expect}


# ------------------------------------------------------------------------------------------------
# errors: one line on stderr, exit code 2


def test_off_map_waypoint_subprocess(tmp_path: Path) -> None:
    csv = write_csv(tmp_path / "w.csv", [("4", "10", "10", "150"), ("9", "401", "10", "150")])
    proc = run_subprocess("cost", "--waypoints", str(csv), "--json")
    assert_one_line_error(proc.returncode, proc.stdout, proc.stderr, "line 3", "path 9", "off the map")
    assert proc.stdout == ""


@pytest.mark.parametrize(
    ("rows", "needles"),
    [
        ([("2", "10", "10", "150"), ("2", "abc", "10", "150")], ["line 3", "path 2", "x", "abc"]),
        ([("5", "10", "", "150")], ["line 2", "path 5", "y"]),
        ([("6", "10", "10", "nan")], ["line 2", "path 6", "z"]),
        ([("6", "10", "10", "inf")], ["line 2", "path 6", "z"]),
        ([("8", "0.5", "10", "150")], ["line 2", "path 8", "off the map"]),
        ([("8", "10", "341", "150")], ["line 2", "path 8", "off the map"]),
        ([("x", "10", "10", "150")], ["line 2", "path id"]),
        ([("1.5", "10", "10", "150")], ["line 2", "path id"]),
        ([("1", "10", "10")], ["line 2", "4 values"]),
        ([], ["no waypoints"]),
    ],
)
def test_bad_waypoint_rows(
    rows: list[tuple[str, ...]],
    needles: list[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    csv = write_csv(tmp_path / "w.csv", rows)
    code, out, err = run_main(monkeypatch, capsys, "cost", "--waypoints", str(csv), "--json")
    assert_one_line_error(code, out, err, *needles)
    assert out == ""


def test_bad_header_and_missing_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = write_csv(tmp_path / "w.csv", [("1", "10", "10", "150")], header="id,x,y,z")
    assert_one_line_error(*run_main(monkeypatch, capsys, "cost", "-w", str(csv)), "path,x,y,z")
    assert_one_line_error(*run_main(monkeypatch, capsys, "cost", "-w", str(tmp_path / "absent.csv")), "does not exist")


def test_unknown_scenario_subprocess(tmp_path: Path) -> None:
    csv = write_csv(tmp_path / "w.csv", [("1", "10", "10", "150")])
    proc = run_subprocess("cost", "--scenario", "nowhere", "--waypoints", str(csv))
    assert_one_line_error(proc.returncode, proc.stdout, proc.stderr, "nowhere")


@pytest.mark.parametrize(("spec", "needle"), [("paper:12", "paper"), ("paper:one", "paper"), ("defaults", "defaults")])
def test_unknown_scenarios(
    spec: str, needle: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = write_csv(tmp_path / "w.csv", [("1", "10", "10", "150")])
    assert_one_line_error(*run_main(monkeypatch, capsys, "cost", "-s", spec, "-w", str(csv)), needle)


def test_paper_scenario_without_dem(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv(DATA_DIR_ENV, raising=False)
    csv = write_csv(tmp_path / "w.csv", [("1", "10", "10", "150")])
    assert_one_line_error(*run_main(monkeypatch, capsys, "cost", "-s", "paper:1", "-w", str(csv)), "duongpm/SPSO")
    assert_one_line_error(
        *run_main(monkeypatch, capsys, "cost", "-s", "paper:1", "--dem", str(tmp_path / "x.tif"), "-w", str(csv)),
        "does not exist",
    )


def test_bad_toml_scenario(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    toml = tmp_path / "bad.toml"
    toml.write_text(
        "[terrain]\nsynthetic = {seed = 1, width = 50, height = 50}\n"
        "[mission]\nstart = [10, 10, 150]\ngoal = [40, 40, 150]\naltitude = [200, 100]\n",
        encoding="utf-8",
    )
    csv = write_csv(tmp_path / "w.csv", [("1", "10", "10", "150")])
    assert_one_line_error(*run_main(monkeypatch, capsys, "cost", "-s", str(toml), "-w", str(csv)), "altitude")
