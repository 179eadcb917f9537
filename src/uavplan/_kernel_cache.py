"""numba's on-disk cache of the package's kernels, cleared whenever a source file that uses numba has changed.

numba ties a cached kernel to its own source file only. A kernel that calls a function of another file compiles
that function into its own cached code, and keeps it when only the other file changes (a ``git pull`` into an
editable install, an edit in a checkout). Old machine code then runs on new data layouts: it can crash the process
or give wrong numbers. So ``import uavplan`` compares a digest of every package file that mentions numba with the
one stored beside the cache, and deletes the cached kernels when they differ; numba compiles them again on first
use (``uavplan warmup`` does it at once).

numba keeps them in one of three places, the first of these it can write: the folder ``NUMBA_CACHE_DIR`` names,
the package's own ``__pycache__`` folders, numba's per-user cache. Each place has its own record of the sources
its kernels came from (``uavplan-kernels*.json`` in that folder, or ``$XDG_CACHE_HOME/uavplan`` for the per-user
cache), so a process, or a user, with another place than the one that saw the update still clears its own.
Finding the folders under ``NUMBA_CACHE_DIR`` or the per-user cache asks numba, imported then: only after a
numba source changed, never on an unchanged install. A process still running old code can write old kernels
after an update's first import; they go with the next change.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
#: The package's folder as Python imported it (numba names its cache folders after this spelling, symlinks kept).
_PACKAGE_AS_IMPORTED = Path(os.path.abspath(__file__)).parent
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


def _numba_cache_dir() -> str:
    """``NUMBA_CACHE_DIR`` as numba sees it: its config once numba is imported, else the environment (numba is not
    imported for this)."""
    config = sys.modules.get("numba.core.config")
    named = getattr(config, "CACHE_DIR", None) if config is not None else None
    return named if isinstance(named, str) else os.environ.get("NUMBA_CACHE_DIR", "")


def _can_write(folder: Path) -> bool:
    """True when numba could keep cache files in ``folder`` (it creates the folder first, as numba does)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK | os.X_OK)


def _user_folder() -> Path:
    """This package's own per-user folder: ``$XDG_CACHE_HOME/uavplan`` (an absolute one only, as the XDG rules
    say), else ``~/.cache/uavplan``."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    return (Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache") / "uavplan"


def _place(root: Path) -> tuple[str, Path]:
    """Where numba keeps the kernels of the package at ``root`` in this process, found as numba's cache locators
    find it (the first that can be written): "dir" (``NUMBA_CACHE_DIR``), "tree" (the package's ``__pycache__``
    folders) or "user" (numba's per-user cache); and the file that records the sources that place's kernels were
    compiled from (one per place: processes and users with other places keep their own)."""
    key = hashlib.sha256(os.fsencode(root)).hexdigest()[:16]
    named = _numba_cache_dir()
    if named and _can_write(Path(named)):
        return "dir", Path(named) / f"uavplan-kernels-{key}.json"
    if _can_write(root / "__pycache__"):
        return "tree", root / "__pycache__" / _STAMP
    return "user", _user_folder() / f"kernels-{key}.json"


def _cache_folders(place: str, root: Path, folders: list[Path]) -> list[Path]:
    """The folders of ``place`` (see :func:`_place`) that hold the kernels of the modules in ``folders``: each one's
    ``__pycache__``, or under numba's cache folder one per source folder, named as numba names them (asked of
    numba, imported then). Both spellings of the package's path: numba names the folders after the path as
    imported (absolute, links kept), the package finds its files by the resolved one."""
    tops = {root, _PACKAGE_AS_IMPORTED} if root == _PACKAGE else {root}
    spelled = [top / folder.relative_to(root) for top in tops for folder in folders]
    if place == "tree":
        return [folder / "__pycache__" for folder in spelled]
    from numba.core.caching import _CacheLocator

    if place == "dir":
        base = Path(_numba_cache_dir())
    else:
        from numba.misc.appdirs import AppDirs

        base = Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)
    return [base / _CacheLocator.get_suitable_cache_subpath(str(folder / "module.py")) for folder in spelled]


def _delete_kernels(folders: list[Path]) -> None:
    """Delete numba's cache files (index and code) directly in each folder, skipping what it may not read or
    delete."""
    for folder in folders:
        try:
            for cached in folder.glob("*.nb[ic]") if folder.is_dir() else ():
                cached.unlink(missing_ok=True)
        except OSError:
            continue


def _read_record(path: Path) -> dict[str, str]:
    """The record at ``path``, or an empty one (none yet, or broken)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return record if isinstance(record, dict) else {}


def _write_record(path: Path, record: dict[str, str]) -> None:
    """Write the record atomically (a concurrent import reads the old one or the new)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f"{path.name}.{os.getpid()}.part")
    partial.write_text(json.dumps(record))
    os.replace(partial, path)


def clear_stale_kernels(root: Path = _PACKAGE) -> bool:
    """Delete numba's cache files of the package at ``root`` in the place this process's numba uses when a numba
    source there changed since that place's record (or it has none); True when it did. Never raises: ``import
    uavplan`` calls it, and a folder it cannot read or write is left as it is."""
    try:
        files = _sources(root)
        if not files:
            return False
        place, record_path = _place(root)
        stat_key = _stat_key(files, root)
        record = _read_record(record_path)
        if record.get("stat") == stat_key:
            return False
        digest = _kernel_digest(files, root)
        stale = record.get("kernels") != digest
        if stale:
            try:
                _delete_kernels(_cache_folders(place, root, sorted({p.parent for p in files})))
            except Exception:  # numba missing, or no longer naming its folders so: nothing it could load is ours
                pass
        _write_record(record_path, {"stat": stat_key, "kernels": digest})
        return stale
    except Exception:  # never stop the import (an odd path, file system or environment)
        return False
