"""Optional compiled kernels: imported once on first use, None when numba is missing or broken."""

from __future__ import annotations

import functools
import importlib
from types import ModuleType


@functools.cache
def numba_module(name: str) -> ModuleType | None:
    """``uavplan.<name>`` (a numba kernel module), or None: each kernel has a numpy reference with the same numbers."""
    try:
        return importlib.import_module(f"uavplan.{name}")
    except ImportError:
        return None
