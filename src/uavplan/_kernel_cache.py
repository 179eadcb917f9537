"""numba's on-disk cache of the package's kernels, cleared whenever a source file that uses numba has changed.

numba ties a cached kernel to its own source file only. A kernel that calls a function of another file compiles
that function into its own cached code, and keeps it when only the other file changes (a ``git pull`` into an
editable install, an edit in a checkout). Old machine code then runs on new data layouts: it can crash the process
or give wrong numbers. So ``import uavplan`` compares a digest of every package file that mentions numba with the
one stored beside the cache, and deletes the cached kernels when they differ; numba compiles them again on first
use (``uavplan warmup`` does it at once).

Only the cache numba keeps in the package's own ``__pycache__`` folders is handled; with ``NUMBA_CACHE_DIR`` set, or
a read-only install (numba then caches per user), clear that folder by hand after an update.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_STAMP = "uavplan-kernels.json"


def _sources(root: Path) -> list[Path]:
    """The package's Python files, in a fixed order."""
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def _stat_key(files: list[Path], root: Path) -> str:
    """A digest of the files' names, sizes and modification times: unchanged files, no reading."""
    h = hashlib.sha256()
    for p in files:
        st = p.stat()
        h.update(f"{p.relative_to(root).as_posix()}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def _kernel_digest(files: list[Path], root: Path) -> str:
    """A digest of the contents of the files that mention numba (those that hold or call kernels)."""
    h = hashlib.sha256()
    for p in files:
        text = p.read_bytes()
        if b"numba" in text:
            h.update(p.relative_to(root).as_posix().encode() + b"\0" + hashlib.sha256(text).digest())
    return h.hexdigest()


def clear_stale_kernels(root: Path = _PACKAGE) -> bool:
    """Delete numba's cache files under ``root`` when a numba source there changed since the last call (or there is
    no record of one); True when it deleted them. Never raises: a folder it cannot write is left as it is."""
    try:
        files = _sources(root)
        stamp_path = root / "__pycache__" / _STAMP
        stat_key = _stat_key(files, root)
        try:
            stamp = json.loads(stamp_path.read_text())
        except (OSError, ValueError):
            stamp = {}
        if isinstance(stamp, dict) and stamp.get("stat") == stat_key:
            return False
        digest = _kernel_digest(files, root)
        stale = not isinstance(stamp, dict) or stamp.get("kernels") != digest
        if stale:
            for cached in root.rglob("*.nb[ic]"):
                if cached.parent.name == "__pycache__":
                    cached.unlink(missing_ok=True)
        stamp_path.parent.mkdir(exist_ok=True)
        partial = stamp_path.with_name(f"{_STAMP}.{os.getpid()}.part")
        partial.write_text(json.dumps({"stat": stat_key, "kernels": digest}))
        os.replace(partial, stamp_path)
        return stale
    except OSError:
        return False
