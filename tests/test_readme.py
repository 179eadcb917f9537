"""The README's commands and its Python example work as written after the quick start, so it cannot drift.

The commands are parsed out of the README's fenced blocks. Every ``.venv/bin/uavplan …`` command must
parse (its command and options exist); the short ones (plan, cost, export, view and fly with
``--no-gif``) run through bash exactly as written, in README order, in a folder where ``.venv/bin/uavplan``
is this environment's script and ``examples/`` the repository's. Long studies and the optional OMPL
planners are only parsed (tests/test_sampling.py runs the latter).
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import typer.main

import uavplan
from uavplan.cli import app

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
SCRIPT = ".venv/bin/uavplan"
SHORT = ("plan", "cost", "export", "view", "fly")


def _fenced_blocks(text: str) -> list[tuple[str, str]]:
    """(section heading, block text) of every fenced block of ``text``."""
    blocks: list[tuple[str, str]] = []
    heading, block = "", None
    for line in text.splitlines():
        if line.startswith("```"):
            if block is None:
                block = []
            else:
                blocks.append((heading, "\n".join(block) + "\n"))
                block = None
        elif block is not None:
            block.append(line)
        elif line.startswith("#"):
            heading = line.lstrip("#").strip()
    return blocks


def _commands() -> list[str]:
    """Every uavplan command of the README's shell blocks, one per line or per ``&&`` part."""
    out = []
    for _, block in _fenced_blocks(README):
        for line in block.splitlines():
            for part in line.split("&&"):
                part = part.strip()
                if part.startswith(SCRIPT + " "):
                    out.append(part)
    return out


def _args(command: str) -> list[str]:
    """The arguments of a README command (its comment removed)."""
    return shlex.split(command, comments=True)[1:]


def _runs_in_test(command: str) -> bool:
    args = _args(command)
    if args[0] not in SHORT or "--help" in args:
        return False
    if args[0] == "fly" and "--no-gif" not in args:
        return False  # the GIF takes longer than the whole test may
    return not any(a.startswith("ompl") or a == "init=ompl" for a in args)  # an optional extra, minutes of BIT*


def test_the_quick_start_has_two_fenced_commands_and_bare_commands_are_explained() -> None:
    quick = [block for heading, block in _fenced_blocks(README) if heading == "Quick start"]
    assert len(quick) == 2 and all(len(b.strip().splitlines()) == 1 for b in quick)
    assert quick[0].strip().startswith("python3 -m venv .venv") and f"{SCRIPT} plan" in quick[0]
    assert "source .venv/bin/activate" in README
    # No fenced command relies on an activated environment.
    for _, block in _fenced_blocks(README):
        for line in block.splitlines():
            assert not line.startswith("uavplan "), line


def test_every_readme_command_parses() -> None:
    commands = _commands()
    assert len(commands) >= 15
    click_group = typer.main.get_command(app)
    for command in commands:
        args = _args(command)
        sub = click_group.commands.get(args[0])  # type: ignore[attr-defined]
        assert sub is not None, command
        sub.make_context(args[0], args[1:])  # raises on an unknown option or a missing argument


def test_version() -> None:
    out = subprocess.run([_script(), "--version"], capture_output=True, text=True, check=True, timeout=60)
    assert out.stdout == f"uavplan {uavplan.__version__}\n" and uavplan.__version__[0].isdigit()


def _script() -> str:
    """This environment's ``uavplan`` script (what ``.venv/bin/uavplan`` is after the quick start)."""
    script = Path(sys.executable).parent / "uavplan"
    if not script.is_file():
        pytest.skip("the uavplan script is not installed in this environment")
    return str(script)


def _workspace(tmp_path: Path) -> Path:
    """A folder laid out as after the quick start: .venv/bin/uavplan and the repository's examples/."""
    (tmp_path / ".venv" / "bin").mkdir(parents=True)
    (tmp_path / ".venv" / "bin" / "uavplan").symlink_to(_script())
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    return tmp_path


@pytest.mark.timeout(180)
def test_the_readme_short_commands_run_as_written(tmp_path: Path, paper_dem: Path) -> None:
    """plan, cost, export, view and fly --no-gif, in README order (export reads what plan wrote)."""
    if shutil.which("bash") is None:
        pytest.skip("needs bash")
    pytest.importorskip("plotly")  # view and export are the 'view' and 'export' extras
    pytest.importorskip("pyproj")
    work = _workspace(tmp_path)
    env = {**os.environ, "UAVPLAN_DATA_DIR": str(paper_dem.parent), "MPLBACKEND": "Agg"}
    ran = []
    for command in filter(_runs_in_test, _commands()):
        res = subprocess.run(
            ["bash", "-c", command], cwd=work, env=env, capture_output=True, text=True, timeout=120, check=False
        )
        assert res.returncode == 0, f"{command}\n{res.stdout}\n{res.stderr}"
        assert "warning" not in res.stderr and "leaked" not in res.stderr, f"{command}\n{res.stderr}"
        ran.append(_args(command)[0])
    assert set(ran) == set(SHORT), ran
    assert (work / "runs" / "case3" / "case3.plan").is_file() and (work / "runs" / "fly3" / "fly.png").is_file()


def test_the_python_api_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = [block for heading, block in _fenced_blocks(README) if heading == "Python API"]
    assert len(blocks) == 2
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {}
    for code in blocks:  # one after the other, as a reader pastes them
        exec(compile(code, "README.md (Python API)", "exec"), namespace)  # the README's own code
    assert (tmp_path / "runs" / "api" / "result.json").is_file() and (tmp_path / "runs" / "api" / "api.plan").is_file()
    with uavplan.Store(tmp_path / "runs" / "tiny.db", create=False) as store:
        assert len(store.records("tiny")) == 6


def test_every_public_name_has_a_docstring_and_import_loads_no_numerics() -> None:
    assert set(uavplan.__all__) == {"UavplanError", "__version__", *uavplan._EXPORTS}
    for name in uavplan.__all__:
        if name == "__version__":
            continue
        doc = getattr(uavplan, name).__doc__
        assert doc and doc.strip(), name
    code = "import sys, uavplan; print(sorted(m for m in ('numpy', 'numba', 'matplotlib') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    assert out.stdout.strip() == "[]"
