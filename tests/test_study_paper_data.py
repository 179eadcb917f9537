"""The paper's Tables 2, 3, 4, 6 and 7 as transcribed into the package."""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path

import pytest

from uavplan.study import paper_data as pd

PAPER = Path("/work/shared/paper/acosra_r_paper.md")


def test_spot_checks_against_the_paper_text() -> None:
    # Table 2, case 9: "9466 ± 119*", ACO_R-S "8816 ± 123*", ACOSRA_R "6625 ± 1416"
    assert pd.table2()[(9, "acor")] == pd.PaperCell(9466, 119, True)
    assert pd.table2()[(9, "acor-s")] == pd.PaperCell(8816, 123, True)
    assert pd.table2()[(9, "acosrar")] == pd.PaperCell(6625, 1416, False)
    # Table 3: case 1 "i*" for ACO_R-R, case 3 "–" for ACO_R-S, case 6 "i*" for ACO_R-A
    assert pd.table3()[(1, "acor-r")] == "i*"
    assert pd.table3()[(3, "acor-s")] == pd.NO_DIFFERENCE
    assert pd.table3()[(6, "acor-a")] == "i*"
    assert pd.table3()[(1, "acor-s")] == "s*"  # printed "S**" by the scan
    # Table 4: (0.05, 0.15) 5322 ± 389 (the tuned pair), (0.50, 0.05) 5911 ± 188*
    assert pd.table4()[(0.05, 0.15)] == pd.PaperCell(5322, 389, False)
    assert pd.table4()[(0.5, 0.05)] == pd.PaperCell(5911, 188, True)
    # Table 6: 10D case 9 PSO "5405 ± 530" (best, no star), 20D case 1 HLOA "12 459 ± 1879*",
    # 30D case 9 PSO "25127 ± 2935*", 20D case 4 ACOPA_R "4848 ± 17"
    assert pd.table6()[(10, 9, "pso")] == pd.PaperCell(5405, 530, False)
    assert pd.table6()[(20, 1, "hloa")] == pd.PaperCell(12459, 1879, True)
    assert pd.table6()[(30, 9, "pso")] == pd.PaperCell(25127, 2935, True)
    assert pd.table6()[(20, 4, "acopar")] == pd.PaperCell(4848, 17, False)
    assert pd.table6()[(30, 4, "ccoavoa")] == pd.PaperCell(5320, 172, True)
    # Table 7: 10D case 1 PSO 7.46, 30D case 5 ACOSRA_R 19.12, 20D case 9 SPSO 9.86
    assert pd.table7()[(10, 1, "pso")] == 7.46
    assert pd.table7()[(30, 5, "acosrar")] == 19.12
    assert pd.table7()[(20, 9, "spso")] == 9.86


def test_tables_are_complete() -> None:
    assert len(pd.table2()) == 9 * 5
    assert len(pd.table3()) == 9 * 4
    assert len(pd.table4()) == 10
    cells = {(n, c, a) for n in (10, 20, 30) for c in range(1, 10) for a in pd.TABLE6_ALGORITHMS}
    assert set(pd.table6()) == cells
    assert set(pd.table7()) == cells
    # Table 2's ACO_R and ACOSRA_R columns are Table 6's 10D columns.
    for case in range(1, 10):
        for alg in ("acor", "acosrar"):
            t2, t6 = pd.table2()[(case, alg)], pd.table6()[(10, case, alg)]
            assert (t2.mean, t2.std) == (t6.mean, t6.std)


def test_the_paper_stars_the_entries_that_differ_from_the_best_never_the_best() -> None:
    rows: dict[tuple[int, int], list[tuple[str, pd.PaperCell]]] = defaultdict(list)
    for (n, case, alg), cell in pd.table6().items():
        rows[(n, case)].append((alg, cell))
    for (case, alg), cell in pd.table2().items():
        rows[(0, case)].append((alg, cell))
    rows[(-1, 1)] = [(f"{mu},{lam}", cell) for (mu, lam), cell in pd.table4().items()]
    for cells in rows.values():
        best = min(cells, key=lambda ac: ac[1].mean)
        assert not best[1].star
        # ... and nearly every other entry is starred (the paper found most differences significant)
        assert sum(c.star for _a, c in cells) >= len(cells) - 4
    assert min(pd.table4().values(), key=lambda c: c.mean) == pd.PaperCell(5322, 389, False)


def _numbers(text: str) -> list[tuple[int, int]]:
    """Every 'mean ± std' of a scanned table row, digits re-joined ('12 459' -> 12459)."""
    text = text.replace("\\pm", "±").replace("$", "").replace("\\ ", " ").replace("~", " ")
    return [(int(m.replace(" ", "")), int(s)) for m, s in re.findall(r"(\d[\d ]*?)\s*±\s*(\d+)", text)]


@pytest.mark.skipif(not PAPER.is_file(), reason="the paper's text is not on this machine")
def test_every_table6_value_is_in_its_row_of_the_paper() -> None:
    lines = PAPER.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("**Table 6**"))
    n = 0
    found = 0
    for line in lines[start : start + 40]:
        head = line.strip("| ").split("|")[0].strip()
        if head.endswith("D") and head[:-1].isdigit():
            n = int(head[:-1])
            continue
        if not head.isdigit():
            continue
        expected = [(int(c.mean), int(c.std)) for a in pd.TABLE6_ALGORITHMS for c in [pd.table6()[(n, int(head), a)]]]
        assert _numbers(line) == expected, line
        found += 1
    assert found == 27
