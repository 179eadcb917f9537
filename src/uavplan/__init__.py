"""uavplan: UAV path planning over terrain (flight cost, ACOSRA_R and other optimisers, DWA, studies).

The stable public surface, for scripts and notebooks (the CLI calls the same functions)::

    import uavplan

    scenario = uavplan.load_scenario("paper:3", 10)              # or "default", or a TOML file
    plan = uavplan.plan_path(scenario, "acosrar", pop_size=100, iterations=20, seed=1)
    costs = uavplan.evaluate_paths(scenario, plan.points[None, 1:-1])   # score (m, n, 3) waypoint arrays
    uavplan.write_plan(plan, "runs/case3")                       # path.csv, result.json, figures
    uavplan.export_plan("runs/case3/result.json", "qgc", "runs/case3/case3.plan")

Studies: :func:`load_study` a study file, open a :class:`Store` and :func:`run_study` it. Errors are
:class:`UavplanError` subclasses (:mod:`uavplan.errors`). Names are imported on first use, so
``import uavplan`` itself loads no numerics (it only checks numba's cache: :mod:`uavplan._kernel_cache`).
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

from ._kernel_cache import clear_stale_kernels
from .errors import UavplanError

# Before any kernel loads: drop cached kernels compiled from older sources (see uavplan._kernel_cache).
clear_stale_kernels()

try:
    __version__: str = version("uavplan")
except PackageNotFoundError:  # a source tree that is not installed
    __version__ = "unknown"

#: Public name -> (module, attribute). Each name keeps the docstring of the function or class it is.
_EXPORTS: dict[str, tuple[str, str]] = {
    "load_scenario": ("uavplan.scenario", "resolve_scenario"),
    "Scenario": ("uavplan.scenario", "Scenario"),
    "plan_path": ("uavplan.planner", "plan_path"),
    "PlanResult": ("uavplan.planner", "PlanResult"),
    "write_plan": ("uavplan.planner", "write_plan"),
    "evaluate_paths": ("uavplan.cost", "evaluate_paths"),
    "read_plan_file": ("uavplan.resultfile", "read_plan_file"),
    "export_plan": ("uavplan.export", "export_plan"),
    "load_study": ("uavplan.study.config", "load_study"),
    "run_study": ("uavplan.study.runner", "run_study"),
    "Store": ("uavplan.study.store", "Store"),
}

__all__ = [
    "PlanResult",
    "Scenario",
    "Store",
    "UavplanError",
    "__version__",
    "evaluate_paths",
    "export_plan",
    "load_scenario",
    "load_study",
    "plan_path",
    "read_plan_file",
    "run_study",
    "write_plan",
]

if TYPE_CHECKING:
    from .cost import evaluate_paths
    from .export import export_plan
    from .planner import PlanResult, plan_path, write_plan
    from .resultfile import read_plan_file
    from .scenario import Scenario
    from .scenario import resolve_scenario as load_scenario
    from .study.config import load_study
    from .study.runner import run_study
    from .study.store import Store


def __getattr__(name: str) -> Any:
    """The public names, imported when first used (numpy, numba and pydantic only load then)."""
    try:
        module, attribute = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'uavplan' has no attribute {name!r}") from None
    value = getattr(import_module(module), attribute)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    """The module's names with the lazily imported ones (for completion in a notebook)."""
    return sorted([*globals(), *_EXPORTS])
