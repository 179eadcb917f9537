"""numba's cached kernels are dropped when a numba source changes, and only then (uavplan._kernel_cache)."""

from __future__ import annotations

import os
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
    (tmp_path / "__pycache__" / "uavplan-kernels.json").write_text("not json")
    assert clear_stale_kernels(tmp_path) is True
    assert not any(p.exists() for p in caches)
    assert clear_stale_kernels(tmp_path / "missing") is False  # nothing there: no error


def _numba_folders(root: Path, base: Path) -> list[Path]:
    """The folders numba would cache the tree's kernels in under ``base`` (NUMBA_CACHE_DIR or its user cache)."""
    from numba.core.caching import _CacheLocator

    return [base / _CacheLocator.get_suitable_cache_subpath(str(d / "kern.py")) for d in (root, root / "sub")]


def test_kernels_under_numba_cache_dir_and_the_user_cache_go_too(tmp_path: Path, monkeypatch: MonkeyPatch) -> None:
    """With NUMBA_CACHE_DIR set, or a read-only install (numba's per-user cache), the stale kernels go as well;
    another package's cached kernels there stay."""
    from numba.core import config

    root = tmp_path / "pkg"
    _tree(root)
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "numba-dir"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))  # numba's per-user cache: xdg/numba
    ours = []
    for folder in _numba_folders(root, tmp_path / "numba-dir") + _numba_folders(root, tmp_path / "xdg" / "numba"):
        folder.mkdir(parents=True)
        ours.append(folder / "kern.f-4.py311.nbi")
        ours[-1].write_bytes(b"cached")
    theirs = tmp_path / "numba-dir" / "other_0123" / "k.f-1.py311.nbi"
    theirs.parent.mkdir()
    theirs.write_bytes(b"cached")
    assert clear_stale_kernels(root) is True
    assert not any(p.exists() for p in ours) and theirs.exists()


def test_a_read_only_package_keeps_its_record_in_the_user_cache(tmp_path: Path, monkeypatch: MonkeyPatch) -> None:
    """Where the package's ``__pycache__`` cannot be written (here a file of that name: root may write anywhere
    else), the record goes to ~/.cache/uavplan, so an unchanged install is not cleared again on every import."""
    root = tmp_path / "pkg"
    root.mkdir()
    (root / "kern.py").write_text("import numba\n")
    (root / "__pycache__").write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert clear_stale_kernels(root) is True
    assert list((tmp_path / "xdg" / "uavplan").glob("kernels-*.json"))
    assert clear_stale_kernels(root) is False
    _bump(root / "kern.py", "import numba\nX = 1\n")
    assert clear_stale_kernels(root) is True


def test_the_package_itself_is_recorded() -> None:
    import uavplan

    root = Path(uavplan.__file__).parent
    assert clear_stale_kernels(root) is False  # import uavplan has just checked it


@pytest.mark.parametrize("cache_dir", [None, "numba-cache"])
def test_a_kernel_calling_an_edited_file_runs_the_new_code(tmp_path: Path, cache_dir: str | None) -> None:
    """What the check is for: numba alone keeps a kernel's cached code when only a file it calls into changed (in
    the package's folders, or under ``NUMBA_CACHE_DIR``)."""
    import subprocess
    import sys

    pkg = tmp_path / "pk"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from numba import njit\n\n@njit(cache=True)\ndef g(x):\n    return x + 1\n")
    (pkg / "b.py").write_text(
        "from numba import njit\nfrom .a import g\n\n@njit(cache=True)\ndef f(x):\n    return g(x)\n"
    )
    run = "import sys; sys.path.insert(0, {root!r}); {pre}import pk.b; print(pk.b.f(1))".format

    def result(pre: str = "") -> str:
        code = run(root=str(tmp_path), pre=pre)
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        if cache_dir is not None:
            env["NUMBA_CACHE_DIR"] = str(tmp_path / cache_dir)
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
        assert done.returncode == 0, done.stderr
        return done.stdout.strip()

    check = (
        "from pathlib import Path; from uavplan._kernel_cache import clear_stale_kernels; "
        f"clear_stale_kernels(Path({str(pkg)!r})); "
    )
    assert result(check) == "2"
    _bump(pkg / "a.py", "from numba import njit\n\n@njit(cache=True)\ndef g(x):\n    return x + 100\n")
    assert result() == "2"  # numba by itself: b's cached f still adds 1
    assert result(check) == "101"
