"""Optimisers on the common protocol; importing a module registers its algorithms."""

from __future__ import annotations

import importlib
import pkgutil

from .base import (
    REGISTRY,
    AlgorithmInfo,
    InitialPopulation,
    Optimiser,
    OptimiseResult,
    Progress,
    Run,
    get_algorithm,
    initial_population,
    make_optimiser,
    register,
)

_loaded = False


def _ensure_loaded() -> None:
    """Import every algorithm module of this package (one file per algorithm family registers itself)."""
    global _loaded
    if not _loaded:
        for mod in sorted(m.name for m in pkgutil.iter_modules(__path__)):
            if not mod.startswith("_") and mod != "base":
                importlib.import_module(f"{__name__}.{mod}")
        _loaded = True


def available(evaluation_budget: bool = False) -> list[str]:
    """Names of every registered optimiser; ``evaluation_budget``: only those whose budget is a number of
    evaluations of a population (not OMPL's time-budgeted planners)."""
    _ensure_loaded()
    names = sorted(REGISTRY)
    return [n for n in names if "pop_size" in REGISTRY[n].defaults()] if evaluation_budget else names


__all__ = [
    "REGISTRY",
    "AlgorithmInfo",
    "InitialPopulation",
    "OptimiseResult",
    "Optimiser",
    "Progress",
    "Run",
    "available",
    "get_algorithm",
    "initial_population",
    "make_optimiser",
    "register",
]
