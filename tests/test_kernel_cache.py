"""numba's cached kernels are dropped when a numba source changes, and only then (uavplan._kernel_cache)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from pytest import MonkeyPatch

from uavplan._kernel_cache import clear_stale_kernels


def _tree(root: Path) -> list[Path]:
    """A package with a kernel module, a plain module, a sub-package kernel and numba cache files beside them."""
    (root / "sub").mkdir(parents=True)
    (root / "kern.py").write_text("from numba import njit\n\n@njit(cache=True)\ndef f(x):\n    return x + 1\n")
    (root / "plain.py").write_text("VALUE = 1\n")
    (root / "sub" / "walk.py").write_text("import numba\n")
    return _caches(root)


def _caches_in(folder: Path) -> list[Path]:
    made = []
    for name in ("kern.f-4.py311.nbi", "kern.f-4.py311.1.nbc"):
        (folder / name).write_bytes(b"cached")
        made.append(folder / name)
    return made


def _caches(root: Path) -> list[Path]:
    made = []
    for folder in (root / "__pycache__", root / "sub" / "__pycache__"):
        folder.mkdir(exist_ok=True)
        for name in ("kern.f-4.py311.nbi", "kern.f-4.py311.1.nbc"):
            (folder / name).write_bytes(b"cached")
            made.append(folder / name)
    return made


def _bump(path: Path, text: str) -> None:
    """Rewrite ``path`` with a modification time surely after the last one."""
    before = path.stat().st_mtime_ns
    path.write_text(text)
    os.utime(path, ns=(before + 10**9, before + 10**9))


def test_cache_files_go_only_when_a_numba_source_changes(tmp_path: Path) -> None:
    caches = _tree(tmp_path)
    other = tmp_path / "__pycache__" / "plain.cpython-311.pyc"
    other.write_bytes(b"bytecode")
    # No record yet: whatever is cached may come from older sources.
    assert clear_stale_kernels(tmp_path) is True
    assert not any(p.exists() for p in caches) and other.exists()
    caches = _caches(tmp_path)
    assert clear_stale_kernels(tmp_path) is False  # nothing changed
    _bump(tmp_path / "plain.py", "VALUE = 2\n")  # not a numba source
    assert clear_stale_kernels(tmp_path) is False
    _bump(tmp_path / "kern.py", (tmp_path / "kern.py").read_text())  # touched, same contents
    assert clear_stale_kernels(tmp_path) is False
    assert all(p.exists() for p in caches)
    _bump(tmp_path / "sub" / "walk.py", "import numba\nX = 2\n")  # a kernel source changed
    assert clear_stale_kernels(tmp_path) is True
    assert not any(p.exists() for p in caches)
    assert clear_stale_kernels(tmp_path) is False


def test_a_broken_record_clears_and_an_unwritable_tree_is_left_alone(tmp_path: Path) -> None:
    caches = _tree(tmp_path)
    assert clear_stale_kernels(tmp_path) is True
    caches = _caches(tmp_path)
    for record in (tmp_path / "__pycache__").glob("uavplan-kernels-*.json"):
        record.write_text("not json")
    assert clear_stale_kernels(tmp_path) is True
    assert not any(p.exists() for p in caches)
    assert clear_stale_kernels(tmp_path / "missing") is False  # nothing there: no error


def _numba_folders(root: Path, base: Path) -> list[Path]:
    """The folders numba caches the tree's kernels in under ``base`` (NUMBA_CACHE_DIR or its per-user cache):
    ``<folder name>_<sha1 of its absolute path>``."""
    import hashlib

    return [base / f"{d.name}_{hashlib.sha1(str(d).encode()).hexdigest()}" for d in (root, root / "sub")]


def _fake_kernels(folders: list[Path]) -> list[Path]:
    made = []
    for folder in folders:
        folder.mkdir(parents=True, exist_ok=True)
        made.append(folder / "kern.f-4.py311.nbi")
        made[-1].write_bytes(b"cached")
    return made


def test_kernels_under_numba_cache_dir_go_and_another_packages_stay(tmp_path: Path, monkeypatch: MonkeyPatch) -> None:
    """With NUMBA_CACHE_DIR set, numba caches there: the stale kernels go from there (the record is kept there
    too); the kernels of a same-named package elsewhere, cached in the same folder, stay."""
    from numba.core import config

    root = tmp_path / "a" / "pkg"
    _tree(root)
    cache = tmp_path / "numba-dir"
    monkeypatch.setattr(config, "CACHE_DIR", str(cache))
    ours = _fake_kernels(_numba_folders(root, cache))
    theirs = _fake_kernels(_numba_folders(tmp_path / "b" / "pkg", cache))
    assert clear_stale_kernels(root) is True
    assert not any(p.exists() for p in ours) and all(p.exists() for p in theirs)
    assert list(_numba_folders(root, cache)[0].glob("uavplan-kernels-*.json"))  # the record, beside the kernels
    ours = _fake_kernels(_numba_folders(root, cache))
    assert clear_stale_kernels(root) is False and all(p.exists() for p in ours)


def test_a_read_only_package_uses_the_per_user_cache(tmp_path: Path, monkeypatch: MonkeyPatch) -> None:
    """Where the package's ``__pycache__`` cannot be written (here a file of that name: root may write anywhere
    else), numba caches per user: the stale kernels go from there, and the record goes there too, so an
    unchanged install is not cleared again on every import."""
    from numba.core import config

    root = tmp_path / "pkg"
    root.mkdir()
    (root / "kern.py").write_text("import numba\n")
    (root / "__pycache__").write_text("not a folder")
    monkeypatch.setattr(config, "CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))  # numba's per-user cache: xdg/numba
    ours = _fake_kernels(_numba_folders(root, tmp_path / "xdg" / "numba")[:1])
    assert clear_stale_kernels(root) is True
    assert not any(p.exists() for p in ours)
    assert list(_numba_folders(root, tmp_path / "xdg" / "numba")[0].glob("uavplan-kernels-*.json"))
    ours = _fake_kernels(_numba_folders(root, tmp_path / "xdg" / "numba")[:1])
    assert clear_stale_kernels(root) is False and all(p.exists() for p in ours)
    _bump(root / "kern.py", "import numba\nX = 1\n")
    assert clear_stale_kernels(root) is True and not any(p.exists() for p in ours)


def test_odd_paths_and_folders_never_stop_the_import(tmp_path: Path, monkeypatch: MonkeyPatch) -> None:
    """A package path that is not UTF-8, a NUMBA_CACHE_DIR that cannot be made (numba then caches in the
    package's folders, and so does the check): no error, and the record still holds."""
    from numba.core import config

    odd = tmp_path / os.fsdecode(b"caf\xe9")
    _tree(odd)
    assert clear_stale_kernels(odd) is True
    assert clear_stale_kernels(odd) is False
    (tmp_path / "a-file").write_text("")
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "a-file" / "cache"))
    assert clear_stale_kernels(odd) is False


def test_each_folder_has_its_own_place(tmp_path: Path, monkeypatch: MonkeyPatch) -> None:
    """numba chooses the place per folder of sources: a sub-package whose ``__pycache__`` cannot be written has
    its kernels in the per-user cache while the package's stay in the tree; both go when stale."""
    from numba.core import config

    root = tmp_path / "pkg"
    _tree(root)
    monkeypatch.setattr(config, "CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert clear_stale_kernels(root) is True
    shutil.rmtree(root / "sub" / "__pycache__")
    (root / "sub" / "__pycache__").write_text("not a folder")
    in_tree = _caches_in(root / "__pycache__")
    per_user = _fake_kernels(_numba_folders(root, tmp_path / "xdg" / "numba")[1:])
    assert clear_stale_kernels(root) is True  # the places changed: what was cached there may be old
    assert not any(p.exists() for p in in_tree + per_user)
    in_tree = _caches_in(root / "__pycache__")
    per_user = _fake_kernels(_numba_folders(root, tmp_path / "xdg" / "numba")[1:])
    assert clear_stale_kernels(root) is False and all(p.exists() for p in in_tree + per_user)
    _bump(root / "sub" / "walk.py", "import numba\nX = 3\n")
    assert clear_stale_kernels(root) is True and not any(p.exists() for p in in_tree + per_user)


def test_a_stale_record_in_a_tree_gone_read_only_is_not_read_again(tmp_path: Path, monkeypatch: MonkeyPatch) -> None:
    """A package whose ``__pycache__`` held a record and then became read-only (numba then caches per user): the
    per-user place keeps its own record, so later imports take the fast path instead of clearing every time."""
    from numba.core import config

    from uavplan import _kernel_cache

    root = tmp_path / "pkg"
    _tree(root)
    assert clear_stale_kernels(root) is True
    _bump(root / "kern.py", "from numba import njit\n")  # an update, then the tree read-only
    monkeypatch.setattr(config, "CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    writable = _kernel_cache._can_write
    monkeypatch.setattr(_kernel_cache, "_can_write", lambda f: f.name != "__pycache__" and writable(f))
    assert clear_stale_kernels(root) is True
    per_user = _fake_kernels(_numba_folders(root, tmp_path / "xdg" / "numba"))
    assert clear_stale_kernels(root) is False and all(p.exists() for p in per_user)


def test_two_setups_sharing_a_folder_do_not_clear_each_other(tmp_path: Path, monkeypatch: MonkeyPatch) -> None:
    """Two setups whose places differ but share the package folder's (here: with and without a sub-package in the
    per-user cache) each keep their own record: taking turns clears nothing once both have seen the sources."""
    from numba.core import config

    from uavplan import _kernel_cache

    root = tmp_path / "pkg"
    caches = _tree(root)
    monkeypatch.setattr(config, "CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    writable = _kernel_cache._can_write
    other = {"on": False}  # the second setup cannot write the sub-package's __pycache__
    monkeypatch.setattr(
        _kernel_cache, "_can_write", lambda f: writable(f) and not (other["on"] and f == root / "sub" / "__pycache__")
    )
    assert clear_stale_kernels(root) is True
    other["on"] = True
    assert clear_stale_kernels(root) is True  # its first sight of these sources
    caches = _caches(root)
    for turn in (False, True, False, True):
        other["on"] = turn
        assert clear_stale_kernels(root) is False
    assert all(p.exists() for p in caches)


def test_locator_classes_of_the_users_choosing_clear_every_place(tmp_path: Path, monkeypatch: MonkeyPatch) -> None:
    """With NUMBA_CACHE_LOCATOR_CLASSES set, numba may cache in any of its places: all of them are cleared."""
    from numba.core import config

    root = tmp_path / "pkg"
    in_tree = _tree(root)
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "numba-dir"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("NUMBA_CACHE_LOCATOR_CLASSES", "UserWideCacheLocator")
    elsewhere = _fake_kernels(
        _numba_folders(root, tmp_path / "numba-dir") + _numba_folders(root, tmp_path / "xdg" / "numba")
    )
    assert clear_stale_kernels(root) is True
    assert not any(p.exists() for p in in_tree + elsewhere)


def test_the_package_itself_is_recorded() -> None:
    import uavplan

    root = Path(uavplan.__file__).parent
    assert clear_stale_kernels(root) is False  # import uavplan has just checked it


@pytest.mark.parametrize("place", ["tree", "dir", "mixed", "user", "yaml", "relative"])
def test_a_kernel_calling_an_edited_file_runs_the_new_code(tmp_path: Path, place: str) -> None:
    """What the check is for: numba alone keeps a kernel's cached code when only a file it calls into changed,
    wherever numba caches it: the package's folders ("tree"), ``NUMBA_CACHE_DIR`` ("dir"), the per-user cache of a
    package whose ``__pycache__`` cannot be written ("user"; "relative": with a relative XDG_CACHE_HOME, which
    numba takes as given), the ``cache_dir`` of a ``.numba_config.yaml`` in the working folder ("yaml"); and
    "mixed": a run without NUMBA_CACHE_DIR sees the change first, a run with it must still clear its own."""
    import subprocess
    import sys

    pkg = tmp_path / "pk"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from numba import njit\n\n@njit(cache=True)\ndef g(x):\n    return x + 1\n")
    (pkg / "b.py").write_text(
        "from numba import njit\nfrom .a import g\n\n@njit(cache=True)\ndef f(x):\n    return g(x)\n"
    )
    if place in ("user", "relative"):
        (pkg / "__pycache__").write_text("not a folder")  # numba then caches in $XDG_CACHE_HOME/numba
    work = tmp_path / "work"  # the processes' working folder
    work.mkdir()
    if place == "yaml":
        pytest.importorskip("yaml")  # numba reads the file only with pyyaml
        (work / ".numba_config.yaml").write_text(f"cache_dir: {tmp_path / 'yaml-cache'}\n")
    run = "import sys; sys.path.insert(0, {root!r}); {pre}import pk.b; print(pk.b.f(1))".format

    def result(pre: str = "", cache_dir: bool = place in ("dir", "mixed")) -> str:
        code = run(root=str(tmp_path), pre=pre)
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        env["XDG_CACHE_HOME"] = "xdg" if place == "relative" else str(tmp_path / "xdg")
        if cache_dir:
            env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba-cache")
        done = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120, cwd=work
        )
        assert done.returncode == 0, done.stderr
        return done.stdout.strip()

    check = (
        "from pathlib import Path; from uavplan._kernel_cache import clear_stale_kernels; "
        f"clear_stale_kernels(Path({str(pkg)!r})); "
    )
    assert result(check) == "2"
    where = {
        "tree": pkg,
        "dir": tmp_path / "numba-cache",
        "mixed": tmp_path / "numba-cache",
        "user": tmp_path / "xdg",
        "yaml": tmp_path / "yaml-cache",
        "relative": work / "xdg",
    }
    assert list(where[place].rglob("b.f-*.nbc"))  # numba cached the kernel where the check looks
    _bump(pkg / "a.py", "from numba import njit\n\n@njit(cache=True)\ndef g(x):\n    return x + 100\n")
    assert result() == "2"  # numba by itself: b's cached f still adds 1
    if place == "mixed":
        assert result(check, cache_dir=False) == "101"  # sees the change first, in the package's folders
    assert result(check) == "101"
