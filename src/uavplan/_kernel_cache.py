"""numba's on-disk cache of the package's kernels, cleared whenever a source file that uses numba has changed.

numba ties a cached kernel to its own source file only. A kernel that calls a function of another file compiles
that function into its own cached code, and keeps it when only the other file changes (a ``git pull`` into an
editable install, an edit in a checkout). Old machine code then runs on new data layouts: it can crash the process
or give wrong numbers. So ``import uavplan`` compares a digest of every package file that mentions numba with the
one stored beside the cache, and deletes the cached kernels when they differ; numba compiles them again on first
use (``uavplan warmup`` does it at once).

numba may keep them in three places: the package's own ``__pycache__`` folders, the folder ``NUMBA_CACHE_DIR``
names, and (for a read-only install) its per-user cache; a stale digest clears the package's kernels in all three
(finding the last two asks numba, imported then: once after an update, never on an unchanged install). The digest
is kept beside the package's cache, or in ``~/.cache/uavplan`` (``$XDG_CACHE_HOME``) where that is read-only.
"""

from __future__ import annotations

import hashlib
import json
import os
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


def _numba_cache_folders(root: Path, folders: list[Path]) -> list[Path]:
    """The folders outside the package at ``root`` where numba may keep the kernels of the modules in ``folders``:
    under ``NUMBA_CACHE_DIR`` and its per-user cache, one per source folder (named as numba names them). Empty when
    numba is not importable or no longer names them so."""
    try:
        from numba.core import config
        from numba.core.caching import _CacheLocator
        from numba.misc.appdirs import AppDirs

        named = getattr(config, "CACHE_DIR", "")  # NUMBA_CACHE_DIR, as numba read it
        bases = [Path(named)] if named else []
        bases.append(Path(AppDirs(appname="numba", appauthor=False).user_cache_dir))
        # numba names the folder after the module's path as imported (absolute, not resolved): both spellings.
        roots = {root, _PACKAGE_AS_IMPORTED} if root == _PACKAGE else {root}
        found: list[Path] = []
        for folder in folders:
            for spelling in (top / folder.relative_to(root) for top in roots):
                subpath = _CacheLocator.get_suitable_cache_subpath(str(spelling / "module.py"))
                found.extend(base / subpath for base in bases)
        return found
    except (ImportError, AttributeError):
        return []


def _delete_kernels(folders: list[Path]) -> None:
    """Delete numba's cache files (index and code) directly in each folder, skipping those it may not delete."""
    for folder in folders:
        for cached in folder.glob("*.nb[ic]") if folder.is_dir() else ():
            try:
                cached.unlink(missing_ok=True)
            except OSError:
                pass


def _stamp_paths(root: Path) -> list[Path]:
    """Where the digest of ``root``'s sources is kept: beside its cache, else in the user's cache folder."""
    paths = [root / "__pycache__" / _STAMP]
    try:
        user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "uavplan"
    except RuntimeError:  # no home folder to be found
        return paths
    key = hashlib.sha256(str(root).encode()).hexdigest()[:16]
    return [*paths, user / f"kernels-{key}.json"]


def _read_stamp(paths: list[Path]) -> dict[str, str]:
    """The first readable record, else an empty one."""
    for path in paths:
        try:
            stamp = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(stamp, dict):
            return stamp
    return {}


def _write_stamp(paths: list[Path], stamp: dict[str, str]) -> None:
    """Write the record to the first place that takes it (atomically: a concurrent import reads old or new)."""
    for path in paths:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            partial = path.with_name(f"{path.name}.{os.getpid()}.part")
            partial.write_text(json.dumps(stamp))
            os.replace(partial, path)
            return
        except OSError:
            continue


def clear_stale_kernels(root: Path = _PACKAGE) -> bool:
    """Delete numba's cache files of the package at ``root`` when a numba source there changed since the last call
    (or there is no record of one), wherever numba keeps them; True when it did. Never raises: a folder it cannot
    write is left as it is."""
    try:
        files = _sources(root)
        if not files:
            return False
        stamps = _stamp_paths(root)
        stat_key = _stat_key(files, root)
        stamp = _read_stamp(stamps)
        if stamp.get("stat") == stat_key:
            return False
        digest = _kernel_digest(files, root)
        stale = stamp.get("kernels") != digest
        if stale:
            folders = sorted({p.parent for p in files})
            _delete_kernels([folder / "__pycache__" for folder in folders])
            _delete_kernels(_numba_cache_folders(root, folders))
        _write_stamp(stamps, {"stat": stat_key, "kernels": digest})
        return stale
    except OSError:
        return False
