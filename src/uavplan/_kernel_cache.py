"""numba's on-disk cache of the package's kernels, cleared whenever a source file that uses numba has changed.

numba ties a cached kernel to its own source file only. A kernel that calls a function of another file compiles
that function into its own cached code, and keeps it when only the other file changes (a ``git pull`` into an
editable install, an edit in a checkout). Old machine code then runs on new data layouts: it can crash the process
or give wrong numbers. So ``import uavplan`` compares a digest of every package file that mentions numba with the
one stored beside the cache, and deletes the cached kernels when they differ; numba compiles them again on first
use (``uavplan warmup`` does it at once).

numba keeps them, for each folder of sources, in the first of three places it can write: under the folder
``NUMBA_CACHE_DIR`` names (or a ``.numba_config.yaml``'s ``cache_dir``), in the folder's own ``__pycache__``,
under numba's per-user cache; with ``NUMBA_CACHE_LOCATOR_CLASSES`` set, in any of them. The check finds the same
places the same way, as the environment and working folder stand at ``import uavplan`` (numba's ``appdirs``
module is loaded for the per-user cache; numba itself is imported only to read a configuration file that names
a cache), and keeps one record of the sources per set of places, in the package folder's place: another user,
another ``NUMBA_CACHE_DIR`` or another spelling of the package's path keeps its own, and none clears another's
kernels in turn. A process still running old code can write old kernels after an update's first import; they
go with the next change.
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
    """numba's ``CACHE_DIR`` (``NUMBA_CACHE_DIR``, or ``cache_dir`` in a ``.numba_config.yaml`` here): from its
    config when numba is imported or such a file makes numba read it, else from the environment (no import)."""
    config = sys.modules.get("numba.core.config")
    if config is None and _config_file_names_a_cache():
        from numba.core import config
    named = getattr(config, "CACHE_DIR", None) if config is not None else None
    return named if isinstance(named, str) else os.environ.get("NUMBA_CACHE_DIR", "")


def _config_file_names_a_cache() -> bool:
    """True when a ``.numba_config.yaml`` in the working folder may set numba's cache (then numba's own reading of
    it is asked, an import; a file about other settings costs nothing)."""
    try:
        return "cache" in Path(".numba_config.yaml").read_text().lower()
    except (OSError, ValueError):
        return False


def _numba_user_dir() -> Path | None:
    """numba's per-user cache folder, from numba's own ``appdirs`` module, loaded by itself (importing numba for
    it would cost every import of a read-only install); None when there is no such module."""
    import importlib.util

    try:
        spec = importlib.util.find_spec("numba")
        if spec is None or not spec.submodule_search_locations:
            return None
        where = Path(next(iter(spec.submodule_search_locations))) / "misc" / "appdirs.py"
        loader_spec = importlib.util.spec_from_file_location("_uavplan_numba_appdirs", where)
        if loader_spec is None or loader_spec.loader is None:
            return None
        appdirs = importlib.util.module_from_spec(loader_spec)
        loader_spec.loader.exec_module(appdirs)
        return Path(appdirs.AppDirs(appname="numba", appauthor=False).user_cache_dir)
    except Exception:  # moved in a later numba, a zip or frozen install: that folder's place is unknown
        return None


def _subfolder(folder: Path) -> str:
    """The name numba gives, under a cache folder, to the folder of the kernels of the modules in ``folder``: its
    name and the SHA-1 of its absolute path (``numba.core.caching._CacheLocator.get_suitable_cache_subpath``)."""
    return f"{folder.name}_{hashlib.sha1(str(folder).encode()).hexdigest()}"


def _can_write(folder: Path) -> bool:
    """True when numba could keep cache files in ``folder`` (it makes the folder first, as numba does)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK | os.X_OK)


def _places(root: Path, folders: list[Path]) -> list[Path]:
    """For each source folder of the package at ``root``, the folder numba keeps its modules' kernels in, chosen
    as numba's cache locators choose, per folder: under ``NUMBA_CACHE_DIR``, else the folder's ``__pycache__``,
    else under numba's per-user cache (the first it can write). numba names them after the path Python imported
    the modules from (absolute, links kept), so that spelling."""
    top = _PACKAGE_AS_IMPORTED if root == _PACKAGE else root
    named = _numba_cache_dir()
    # Locator classes of the user's choosing: every place any of numba's own locators would use, each folder's.
    every = bool(os.environ.get("NUMBA_CACHE_LOCATOR_CLASSES"))
    user: Path | None = None
    places = []
    for folder in (top / f.relative_to(root) for f in folders):
        if named and _can_write(Path(named) / _subfolder(folder)):
            places.append(Path(named) / _subfolder(folder))
            if not every:
                continue
        if _can_write(folder / "__pycache__"):
            places.append(folder / "__pycache__")
            if not every:
                continue
        user = user or _numba_user_dir()
        if user is not None:
            places.append(user / _subfolder(folder))
    return places


def _delete_kernels(folders: list[Path]) -> None:
    """Delete numba's cache files (index and code) directly in each folder, skipping what it may not read or
    delete."""
    for folder in folders:
        try:
            found = list(folder.glob("*.nb[ic]")) if folder.is_dir() else []
        except OSError:
            continue
        for cached in found:
            try:
                cached.unlink(missing_ok=True)
            except OSError:
                continue


def _read_record(path: Path) -> dict[str, object]:
    """The record at ``path``, or an empty one (none yet, or broken)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return record if isinstance(record, dict) else {}


def _write_record(path: Path, record: dict[str, object]) -> None:
    """Write the record atomically (a concurrent import reads the old one or the new)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f"{path.name}.{os.getpid()}.part")
    partial.write_text(json.dumps(record))
    os.replace(partial, path)


def clear_stale_kernels(root: Path = _PACKAGE) -> bool:
    """Delete the cached kernels of the package at ``root`` from the places this process's numba keeps them in (and,
    for the package's own folders, from their resolved spelling) when a numba source changed since those places'
    record, or they have none; True when it did. Never raises: ``import uavplan`` calls it, and a folder it cannot
    read or write is left as it is."""
    try:
        files = _sources(root)
        if not files:
            return False
        folders = sorted({p.parent for p in files})
        places = _places(root, folders)
        if not places:
            return False
        # One record per set of places, in the root folder's place: setups that share a folder (two users of one
        # NUMBA_CACHE_DIR, two spellings of one path) keep their own and never clear each other in turn.
        where = [str(p) for p in places]
        setup = hashlib.sha256(json.dumps(where).encode(errors="surrogateescape")).hexdigest()[:12]
        record_path = places[0] / f"uavplan-kernels-{setup}.json"
        stat_key = _stat_key(files, root)
        record = _read_record(record_path)
        if record.get("stat") == stat_key:
            return False
        digest = _kernel_digest(files, root)
        stale = record.get("kernels") != digest
        if stale:
            # A place in the package's folders, also by their resolved spelling (kernels cached from there).
            resolved = [f / "__pycache__" for f in folders] if any(p.name == "__pycache__" for p in places) else []
            _delete_kernels([*places, *resolved])
        try:
            _write_record(record_path, {"stat": stat_key, "kernels": digest})
        except OSError:
            pass  # checked again on the next import
        return stale
    except Exception:  # never stop the import (an odd path, file system or environment)
        return False
