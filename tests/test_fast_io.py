"""The numba waypoint-file reader and the column-wise JSON lines agree with the line-by-line code."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uavplan.cost import evaluate_grouped, evaluate_paths
from uavplan.errors import WaypointFileError
from uavplan.pathio import _read_fast, read_waypoint_csv, read_waypoint_table
from uavplan.scenario import default_scenario

SC = default_scenario()


def _same(path: Path) -> None:
    table = read_waypoint_table(path, SC.terrain)
    slow = read_waypoint_csv(path, SC.terrain)
    fast = table.paths()
    assert [pid for pid, _ in fast] == [pid for pid, _ in slow]
    for (_, a), (_, b) in zip(fast, slow, strict=True):
        np.testing.assert_array_equal(a, b)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "w.csv"
    p.write_bytes(text.encode())
    return p


def test_random_file_bit_identical(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    ids = np.repeat(rng.permutation(300), rng.integers(1, 6, 300))
    x = rng.uniform(1, SC.terrain.width, ids.size)
    y = rng.uniform(1, SC.terrain.height, ids.size)
    z = rng.uniform(-50, 400, ids.size)
    lines = [
        f"{i},{a:.6f},{b:.3f},{c!r}" if len(repr(c)) < 17 else f"{i},{a:.6f},{b:.3f},{c:.9f}"
        for i, a, b, c in zip(ids, x, y, z, strict=True)
    ]
    p = _write(tmp_path, "path,x,y,z\n" + "\n".join(lines) + "\n")
    assert _read_fast(p, SC.terrain) is not None
    _same(p)


@pytest.mark.parametrize(
    "body",
    [
        "3,60,60,150\n1,200,40,140\n3,120,110,160\n",  # interleaved paths
        "3,60,60,150\r\n1,200,40,140\r\n",  # CRLF
        "3, 60 ,60,150\n\n1,200,40,-0.0\n",  # blanks, blank line, negative zero
        "3,6e1,60,150\n",  # exponent: line-by-line reader
        "3,60.123456789012345678,60,150\n",  # too many digits: line-by-line reader
        "+3,1.5e0,60.,150\n",
        "3,60,60,150",  # no final newline
        '3,"60",60,150\n',  # quoted: the csv module unquotes
    ],
)
def test_fast_reader_agrees_or_falls_back(tmp_path: Path, body: str) -> None:
    _same(_write(tmp_path, "path,x,y,z\n" + body))


@pytest.mark.parametrize(
    "body",
    ["3,60,60\n", "x,60,60,150\n", "3,60,60,nan\n", "3,9999,60,150\n", "3.5,60,60,150\n"],
)
def test_errors_are_the_line_by_line_readers(tmp_path: Path, body: str) -> None:
    p = _write(tmp_path, "path,x,y,z\n1,10,10,100\n" + body)
    with pytest.raises(WaypointFileError) as fast:
        read_waypoint_table(p, SC.terrain)
    with pytest.raises(WaypointFileError) as slow:
        read_waypoint_csv(p, SC.terrain)
    assert str(fast.value) == str(slow.value)


def test_grouped_cost_and_json_lines_match_per_path() -> None:
    rng = np.random.default_rng(1)
    paths = [
        rng.uniform([1, 1, -20], [SC.terrain.width, SC.terrain.height, 300], (int(k), 3))
        for k in rng.integers(1, 5, 40)
    ]
    counts = np.array([p.shape[0] for p in paths], dtype=np.int64)
    res = evaluate_grouped(SC, np.concatenate(paths), np.cumsum(counts) - counts, counts)
    ids = np.arange(100, 140, dtype=np.int64)
    lines = res.json_lines(ids)
    for i, p in enumerate(paths):
        one = evaluate_paths(SC, p[None])
        assert lines[i] == json.dumps({"path": int(ids[i]), **one.row(0)})
    assert any('"total": null' in line for line in lines)
