"""The paper's published numbers (Tables 2, 3, 4, 6 and 7), transcribed into CSV files under ``study/data``.

Keys are the optimisers' registry names (``acor``, ``acosrar``, ...), so a table can put a run's
numbers beside the paper's by ``RunRecord.algorithm``. A ``star`` is the paper's ``*``: in all its
tables it sits on the entries that differ significantly (rank-sum, 5 %) from the best of their row,
never on the best itself.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import cache
from importlib import resources

#: Display names of the registry's optimisers, as the paper writes them (modern baselines added).
PAPER_NAMES: dict[str, str] = {
    "pso": "PSO",
    "acor": "ACO_R",
    "acopar": "ACOPA_R",
    "spso": "SPSO",
    "eefo": "EEFO",
    "hloa": "HLOA",
    "ccoavoa": "CCO-AVOA",
    "acosrar": "ACOSRA_R",
    "acor-s": "ACO_R-S",
    "acor-r": "ACO_R-R",
    "acor-a": "ACO_R-A",
    "avoa": "AVOA",
    "cmaes": "CMA-ES",
    "de": "L-SHADE",
}
#: Column order of Tables 6 and 7.
TABLE6_ALGORITHMS: tuple[str, ...] = ("pso", "acor", "acopar", "spso", "eefo", "hloa", "ccoavoa", "acosrar")
#: Column order of Table 2; Table 3 compares ACO_R with each of the others.
ABLATION_ALGORITHMS: tuple[str, ...] = ("acor", "acor-s", "acor-r", "acor-a", "acosrar")
#: Table 3's mark for "no significant difference" (the paper's dash).
NO_DIFFERENCE = "–"


@dataclass(frozen=True)
class PaperCell:
    """A published ``mean ± std`` with the paper's ``*`` (significantly different from its row's best)."""

    mean: float
    std: float
    star: bool

    def text(self) -> str:
        """The cell as the paper prints it."""
        return f"{self.mean:.0f} ± {self.std:.0f}{'*' if self.star else ''}"


def _rows(name: str) -> list[dict[str, str]]:
    with resources.files("uavplan.study").joinpath("data", name).open(encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _cell(row: dict[str, str]) -> PaperCell:
    return PaperCell(float(row["mean"]), float(row["std"]), row["star"] == "1")


@cache
def table2() -> dict[tuple[int, str], PaperCell]:
    """Table 2 (ablations, 10 waypoints): (case, algorithm) -> mean ± std."""
    return {(int(r["case"]), r["algorithm"]): _cell(r) for r in _rows("paper_table2.csv")}


@cache
def table3() -> dict[tuple[int, str], str]:
    """Table 3 (10 waypoints): (case, algorithm B) -> the mark of 'ACO_R vs B': ``s*``, ``i*`` or ``–``."""
    return {
        (int(r["case"]), r["algorithm"]): NO_DIFFERENCE if r["mark"] == "-" else r["mark"]
        for r in _rows("paper_table3.csv")
    }


@cache
def table4() -> dict[tuple[float, float], PaperCell]:
    """Table 4 (ACOSRA_R tuning, case 1, 10 waypoints): (μ of Eq. 21, λ of Eq. 19) -> mean ± std."""
    return {(float(r["mu"]), float(r["lam"])): _cell(r) for r in _rows("paper_table4.csv")}


@cache
def table6() -> dict[tuple[int, int, str], PaperCell]:
    """Table 6: (waypoints, case, algorithm) -> mean ± std of the total cost."""
    return {(int(r["waypoints"]), int(r["case"]), r["algorithm"]): _cell(r) for r in _rows("paper_table6.csv")}


@cache
def table7() -> dict[tuple[int, int, str], float]:
    """Table 7 (10,000 evaluations): (waypoints, case, algorithm) -> mean time per run in seconds."""
    return {
        (int(r["waypoints"]), int(r["case"]), r["algorithm"]): float(r["time_s"]) for r in _rows("paper_table7.csv")
    }


def paper_name(algorithm: str) -> str:
    """The paper's name of a registry optimiser (the registry name when the paper has none)."""
    return PAPER_NAMES.get(algorithm, algorithm)
