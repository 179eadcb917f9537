"""Optional compiled kernels: imported once on first use, None when numba is missing or broken."""

from __future__ import annotations

import functools
import importlib
import sys
from types import ModuleType


@functools.cache
def numba_module(name: str) -> ModuleType | None:
    """``uavplan.<name>`` (a numba kernel module), or None: each kernel has a numpy reference with the same numbers."""
    try:
        _load_numba_array_math()
        return importlib.import_module(f"uavplan.{name}")
    except ImportError:
        return None


def _load_numba_array_math() -> None:
    """Import numba's array-math registry without letting it import scipy.linalg.

    numba imports it on the first compile or cache load only to learn whether ``np.correlate`` and
    ``np.convolve`` may call BLAS (~0.1 s of a CLI call; no uavplan kernel uses either, and both still
    work, with a plain loop). Skipped when scipy.linalg is loaded already, where it costs nothing.
    """
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    import numba  # an ImportError here means no kernels

    hidden = [name for name in ("scipy", "scipy.linalg") if name not in sys.modules]
    for name in hidden:
        sys.modules[name] = None  # type: ignore[assignment]  # an import of it now raises ImportError
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        for name in hidden:
            del sys.modules[name]
