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


def test_repr_file_takes_the_fast_path_bit_identical(tmp_path: Path) -> None:
    """Files as our own writers make them (repr, 16-17 digits) are parsed by the kernel, exactly."""
    rng = np.random.default_rng(1)
    m = 20_000
    x = rng.uniform(1, SC.terrain.width, m)
    y = rng.uniform(1, SC.terrain.height, m)
    z = rng.uniform(-50, 400, m) * 10.0 ** rng.integers(-3, 3, m)
    z[:10] = [2.0**60, 2.0**60 + 2**7, 123456789012345678.0, 0.1, 1e-5, 5e-324 * 0, 3.0, 1e15, 9007199254740993, 7.5]
    rows = enumerate(zip(x.tolist(), y.tolist(), z.tolist(), strict=True))
    lines = [f"{i // 5},{a!r},{b!r},{c!r}" for i, (a, b, c) in rows]
    lines = [ln for ln in lines if "e" not in ln]  # exponents go to the line-by-line reader by design
    p = _write(tmp_path, "path,x,y,z\n" + "\n".join(lines) + "\n")
    assert _read_fast(p, SC.terrain) is not None
    _same(p)


def test_long_quotient_exact_or_declines() -> None:
    """16-18 digit decimals: the kernel's quotient equals float() of the text, or it declines (NaN) near a midpoint."""
    from decimal import Decimal

    from uavplan._csv_numba import _POW10
    from uavplan._csv_numba import long_quotient as quotient

    box = np.empty(1)

    def long_quotient(mant: int, scale: float) -> float:
        return float(quotient(mant, scale, box, box.view(np.uint64)))

    rng = np.random.default_rng(2)
    declined = 0
    for _ in range(20_000):
        digits = int(rng.integers(16, 19))
        mant = int(rng.integers(10 ** (digits - 1), 10**digits))
        frac = int(rng.integers(1, 23))
        v = long_quotient(mant, _POW10[frac])
        if np.isnan(v):
            declined += 1
        else:
            assert v == float(Decimal(mant).scaleb(-frac)), (mant, frac)
    assert declined < 100  # exact ties of large values (e.g. k + 0.5 near 2^53) are declined, rightly
    # exact ties: k + 1/2 just below 2^53 (ulp 1) and k + 1/4, k + 3/4 below 2^52 (ulp 1/2)
    for k in rng.integers(2**52, 2**53, 500).tolist():
        got = long_quotient(k * 10 + 5, 10.0)
        assert np.isnan(got) or got == float(f"{k}.5")
    for k in rng.integers(2**51, 2**52, 500).tolist():
        for tail in (25, 75):
            got = long_quotient(k * 100 + tail, 100.0)
            assert np.isnan(got) or got == float(f"{k}.{tail}")
    # exact midpoints between neighbouring doubles, written with 17-18 digits: exact or declined, never wrong
    for v in rng.uniform(1, 1e4, 2000).tolist():
        mid = (Decimal(v) + Decimal(float(np.nextafter(v, np.inf)))) / 2
        for digits in (17, 18):
            frac = digits - 1 - mid.adjusted()
            mant = int(mid.scaleb(frac).to_integral_value())
            got = long_quotient(mant, _POW10[frac])
            assert np.isnan(got) or got == float(Decimal(mant).scaleb(-frac))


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
        "3,60,60,150\r",  # CR at the very end
        "3,60,60,150\n   ",  # blanks after the last line
        "3,60,60,150\n\r\n  \n",  # blank lines of every kind at the end
        "3,60.00001234567890123,60,150\n",  # 21 digits of which 17 count: kernel
        "3,60,60.0000123456789012345678,150\n",  # 19 significant digits: line-by-line reader
        "3,60,60,1234.567890123456\n4,60,60,9007.199254740993\n",  # 16 digits around 2^53
    ],
)
def test_fast_reader_agrees_or_falls_back(tmp_path: Path, body: str) -> None:
    _same(_write(tmp_path, "path,x,y,z\n" + body))


@pytest.mark.parametrize(
    "body",
    ["3,60,60\n", "x,60,60,150\n", "3,60,60,nan\n", "3,9999,60,150\n", "3.5,60,60,150\n", "4,60\x00,60,150\n"],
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


def _hard_doubles(rng: np.random.Generator, m: int) -> np.ndarray:
    """Doubles that exercise every branch of the shortest-repr writer: any bit pattern, powers of two
    (uneven rounding intervals), short decimals, integers past 2^53, subnormals, both zeros, inf, nan."""
    bits = rng.integers(0, 2**64 - 1, m, dtype=np.uint64, endpoint=True)
    exps = rng.integers(-1074, 1024, m)
    parts = [
        bits.view(np.float64),
        np.ldexp(1.0, exps),
        np.ldexp(rng.integers(1, 2**20, m).astype(float), exps - 20),
        np.round(rng.uniform(-5000, 5000, m), 3),
        rng.uniform(0, 2000, m),
        10.0 ** rng.integers(-320, 309, m).astype(float),
        rng.integers(-(2**62), 2**62, m).astype(float),
        np.array(
            [
                0.0,
                -0.0,
                np.inf,
                -np.inf,
                np.nan,
                5e-324,
                2.2250738585072014e-308,
                1.7976931348623157e308,
                1e16,
                1e15,
                9999999999999998.0,
                1e-4,
                1e-5,
                0.1,
                200.0,
                2.0**63,
                1e22,
                1e23,
            ]
        ),
    ]
    return np.concatenate(parts)


def test_json_text_kernel_is_pythons_repr() -> None:
    """The numba JSON writer gives exactly the bytes of the Python lines (floats as repr, null, true/false)."""
    from uavplan.cost import CostBreakdown

    rng = np.random.default_rng(7)
    for _ in range(3):
        values = _hard_doubles(rng, 40_000)
        m = values.shape[0] // 5
        cols = [rng.permutation(values)[:m] for _ in range(5)]
        res = CostBreakdown(*cols)
        ids = rng.integers(-(2**63), 2**63 - 1, m, dtype=np.int64, endpoint=True)
        ids[:3] = [0, -1, 2**63 - 1]
        expected = "".join(line + "\n" for line in res.json_lines(ids)).encode()
        assert res.json_text(ids) == expected
    assert CostBreakdown(*np.empty((5, 0))).json_text(np.empty(0, dtype=np.int64)) == b""


def test_json_text_without_numba(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the kernel module the same bytes come from the Python lines."""
    import uavplan.cost as cost_mod
    from uavplan.cost import CostBreakdown

    rng = np.random.default_rng(8)
    res = CostBreakdown(*rng.uniform(0, 1000, (5, 50)))
    ids = np.arange(50, dtype=np.int64)
    fast = res.json_text(ids)
    monkeypatch.setattr(cost_mod, "numba_module", lambda name: None)
    assert res.json_text(ids) == fast == "".join(line + "\n" for line in res.json_lines(ids)).encode()


def test_kernels_load_without_scipy_linalg(tmp_path: Path) -> None:
    """Reading a file through the kernel does not import scipy.linalg (numba's BLAS probe), and scipy still imports."""
    import subprocess
    import sys

    p = _write(tmp_path, "path,x,y,z\n1,10,10,100\n")
    code = (
        "import sys\n"
        "from uavplan.pathio import _read_fast\n"
        "from uavplan.scenario import default_scenario\n"
        f"assert _read_fast(__import__('pathlib').Path({str(p)!r}), default_scenario().terrain) is not None\n"
        "print('scipy.linalg' in sys.modules)\n"
        "import scipy.linalg\n"
        "print(scipy.linalg.det([[2.0]]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "2.0"]
