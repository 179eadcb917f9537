"""The short summary ``uavplan experiment`` prints: mean ± std per cell and a rank-sum test against one reference.

(The paper's tables with their own significance rules are the report's job.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class Run(Protocol):
    """What the summary reads of a run (a :class:`~uavplan.study.records.RunRecord` has it all)."""

    @property
    def label(self) -> str: ...
    @property
    def algorithm(self) -> str: ...
    @property
    def scenario(self) -> str: ...
    @property
    def waypoints(self) -> int: ...
    @property
    def cost(self) -> float: ...
    @property
    def wall_time_s(self) -> float: ...


@dataclass(frozen=True)
class Summary:
    """Mean ± std of the best cost of one variant on one scenario and waypoint count, with the test."""

    label: str
    scenario: str
    waypoints: int
    runs: int
    feasible: int
    mean: float
    std: float
    best: float
    mean_time_s: float
    p_value: float | None  # Wilcoxon rank-sum against the reference variant

    def cell(self) -> str:
        """``mean ± std`` as in the paper's tables (``inf`` when any run is infeasible)."""
        if self.feasible < self.runs:
            return f"inf ({self.feasible}/{self.runs} feasible)"
        star = "*" if self.p_value is not None and self.p_value < 0.05 else ""
        return f"{self.mean:.0f} ± {self.std:.0f}{star}"


class Labelled(Protocol):
    """A run or a task: its variant's label and its algorithm's registry name."""

    @property
    def label(self) -> str: ...
    @property
    def algorithm(self) -> str: ...


def reference_label(runs: Sequence[Labelled], reference: str) -> str:
    """The label ``reference`` names: itself when it is a label, else the one label of the algorithm it names."""
    if reference in {r.label for r in runs}:
        return reference
    labels = {r.label for r in runs if r.algorithm == reference}
    return labels.pop() if len(labels) == 1 else reference


def summarise(records: Sequence[Run], reference: str | None = None) -> list[Summary]:
    """Per (label, scenario, waypoints): mean ± sample std (n - 1, as MATLAB's ``std``) and the rank-sum p-value.

    ``reference`` is a label (or an algorithm's registry name when that names one label).
    """
    from scipy.stats import ranksums

    groups: dict[tuple[str, str, int], list[Run]] = {}
    for r in records:
        groups.setdefault((r.label, r.scenario, r.waypoints), []).append(r)
    reference = reference_label(records, reference) if reference is not None else None

    def costs(rows: list[Run]) -> np.ndarray:
        return np.array([r.cost for r in rows], dtype=float)

    out = []
    for (label, sc, n), rows in sorted(groups.items()):
        c = costs(rows)
        fin = c[np.isfinite(c)]
        p_value = None
        if reference is not None and label != reference and (reference, sc, n) in groups:
            ref = costs(groups[(reference, sc, n)])
            if len(c) > 1 and len(ref) > 1:
                # ranksums handles +inf as the largest value, which is what an infeasible run is.
                p_value = float(
                    ranksums(np.where(np.isfinite(c), c, 1e300), np.where(np.isfinite(ref), ref, 1e300)).pvalue
                )
        out.append(
            Summary(
                label=label,
                scenario=sc,
                waypoints=n,
                runs=len(rows),
                feasible=int(fin.size),
                mean=float(fin.mean()) if fin.size else math.inf,
                std=float(fin.std(ddof=1)) if fin.size > 1 else 0.0,
                best=float(fin.min()) if fin.size else math.inf,
                mean_time_s=float(np.mean([r.wall_time_s for r in rows])),
                p_value=p_value,
            )
        )
    return out
