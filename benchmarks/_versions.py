"""The src/ folder of another checkout as a subprocess can import it, for the benchmarks' --baseline-src.

Since uavplan has an ``__init__.py``, a tree without one (every version before it) on PYTHONPATH is only a
namespace portion, and Python imports the installed regular package instead: a "baseline" that silently ran
this checkout. Such a tree is used through a copy with an empty ``__init__.py`` added (made once, reused).
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
from pathlib import Path


def importable_src(src: str) -> str:
    """A PYTHONPATH entry from which ``import uavplan`` loads the package under ``src`` (itself or a copy)."""
    root = Path(src).resolve()
    if (root / "uavplan" / "__init__.py").is_file():
        return str(root)
    if not (root / "uavplan").is_dir():
        raise SystemExit(f"--baseline-src {src}: no uavplan package there")
    key = hashlib.sha1(str(root).encode()).hexdigest()[:12]
    copy = Path(tempfile.gettempdir()) / f"uavplan-baseline-{key}" / "src"
    if not (copy / "uavplan" / "__init__.py").is_file():
        shutil.rmtree(copy.parent, ignore_errors=True)
        shutil.copytree(root, copy, ignore=shutil.ignore_patterns("__pycache__"))
        (copy / "uavplan" / "__init__.py").write_text('"""A baseline copy (see benchmarks/_versions.py)."""\n')
    return str(copy)
