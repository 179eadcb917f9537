"""Mutation testing for the modules that carry the science: does the suite notice a deliberate bug?

Each mutant is one small AST change (a comparison, arithmetic or boolean operator swapped, a
numeric constant changed, a condition negated, a call statement removed) in one function of one
module. It is written into a temporary copy of ``src/`` and ``tests/``, and only the tests mapped
to that module run against it (``-x``, a per-test timeout, no cache). A mutant is *killed* when
those tests fail (or time out), *survives* when they pass. Mutants are sampled with a seed so that
two runs (say, before and after new tests) judge the same mutants.

Usage (from the repository root, with the venv's python)::

    python tools/mutation.py --per-module 30 --seed 0
    python tools/mutation.py --module repair --per-module 60 --tests /tmp/old_tests

Not part of CI: a run takes tens of minutes. See README.md, "Development".
"""

from __future__ import annotations

import argparse
import ast
import glob
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: module (relative to src/uavplan) -> test files (globs relative to the tests directory) that cover it.
MODULES: dict[str, tuple[str, ...]] = {
    "cost.py": ("test_cost*.py", "test_constants.py"),
    "_cost_numba.py": ("test_cost*.py",),
    "encoding.py": ("test_encoding.py",),
    "repair.py": ("test_repair*.py",),
    "optimisers/aco.py": ("test_aco*.py",),
    "local/dwa.py": ("test_dwa*.py",),
}

_CMP_SWAP: dict[type, type] = {
    ast.Lt: ast.LtE,
    ast.LtE: ast.Lt,
    ast.Gt: ast.GtE,
    ast.GtE: ast.Gt,
    ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq,
    ast.Is: ast.IsNot,
    ast.IsNot: ast.Is,
    ast.In: ast.NotIn,
    ast.NotIn: ast.In,
}
_BIN_SWAP: dict[type, type] = {
    ast.Add: ast.Sub,
    ast.Sub: ast.Add,
    ast.Mult: ast.Div,
    ast.Div: ast.Mult,
    ast.FloorDiv: ast.Mult,
    ast.Pow: ast.Mult,
    ast.Mod: ast.FloorDiv,
    ast.BitAnd: ast.BitOr,
    ast.BitOr: ast.BitAnd,
}


@dataclass(frozen=True)
class Mutant:
    """One deliberate bug: the n-th mutation site of a module and what it does."""

    module: str
    index: int
    line: int
    operator: str
    description: str


def _docstring_nodes(tree: ast.AST) -> set[int]:
    """ids of the constant nodes that are docstrings (never mutated)."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def _in_function(tree: ast.Module) -> set[int]:
    """ids of nodes inside function bodies: module-level tables and dataclass defaults are covered by
    the constants tests, but mutating them in bulk mostly breaks imports, which says nothing."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            for stmt in node.body:
                for sub in ast.walk(stmt):
                    out.add(id(sub))
    return out


def _sites(tree: ast.Module) -> list[tuple[ast.AST, str, str]]:
    """Every mutation site in evaluation order: (node, operator name, description)."""
    docs = _docstring_nodes(tree)
    inside = _in_function(tree)
    sites: list[tuple[ast.AST, str, str]] = []
    for node in ast.walk(tree):
        if id(node) not in inside:
            continue
        if isinstance(node, ast.Compare):
            for k, op in enumerate(node.ops):
                if type(op) in _CMP_SWAP:
                    sites.append((node, f"cmp:{k}", f"{type(op).__name__} -> {_CMP_SWAP[type(op)].__name__}"))
        elif isinstance(node, ast.BinOp) and type(node.op) in _BIN_SWAP:
            sites.append((node, "binop", f"{type(node.op).__name__} -> {_BIN_SWAP[type(node.op)].__name__}"))
        elif isinstance(node, ast.BoolOp):
            sites.append((node, "boolop", "and <-> or"))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            sites.append((node, "not", "drop not"))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            sites.append((node, "neg", "drop unary minus"))
        elif (
            isinstance(node, ast.Constant)
            and id(node) not in docs
            and isinstance(node.value, int | float)
            and not isinstance(node.value, bool)
        ):
            sites.append((node, "const", f"{node.value!r} -> {_new_constant(node.value)!r}"))
        elif isinstance(node, ast.If | ast.While | ast.IfExp):
            sites.append((node, "negate-if", "negate condition"))
        elif isinstance(node, ast.Expr) and isinstance(node.value, ast.Call):
            sites.append((node, "drop-call", f"remove call {ast.unparse(node.value)[:50]}"))
        elif isinstance(node, ast.AugAssign) and type(node.op) in _BIN_SWAP:
            sites.append((node, "augassign", f"{type(node.op).__name__}= -> {_BIN_SWAP[type(node.op)].__name__}="))
    return sites


def _new_constant(v: int | float) -> int | float:
    if isinstance(v, int):
        return v + 1 if v != 1 else 0
    if v == 0.0:
        return 1.0
    return v * 1.1 if abs(v) > 1e-6 else 0.0


def _apply(node: ast.AST, operator: str) -> None:
    """Mutate ``node`` in place."""
    if operator.startswith("cmp:"):
        assert isinstance(node, ast.Compare)
        k = int(operator.split(":")[1])
        node.ops[k] = _CMP_SWAP[type(node.ops[k])]()
    elif operator in ("binop", "augassign"):
        assert isinstance(node, ast.BinOp | ast.AugAssign)
        node.op = _BIN_SWAP[type(node.op)]()
    elif operator == "boolop":
        assert isinstance(node, ast.BoolOp)
        node.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
    elif operator in ("not", "neg"):
        raise ValueError("unary mutants replace their node; see _replacement")
    elif operator == "const":
        assert isinstance(node, ast.Constant)
        node.value = _new_constant(node.value)
    elif operator == "negate-if":
        assert isinstance(node, ast.If | ast.While | ast.IfExp)
        node.test = ast.UnaryOp(op=ast.Not(), operand=node.test)
    elif operator == "drop-call":
        assert isinstance(node, ast.Expr)
        node.value = ast.Constant(value=None)
    else:  # pragma: no cover
        raise ValueError(operator)


def _replacement(node: ast.AST, operator: str) -> ast.AST | None:
    """A new node standing in for ``node`` (unary mutants), or None when ``node`` is mutated in place."""
    if operator == "neg":
        assert isinstance(node, ast.UnaryOp)
        return node.operand
    if operator == "not":
        assert isinstance(node, ast.UnaryOp)
        return ast.Call(func=ast.Name(id="bool", ctx=ast.Load()), args=[node.operand], keywords=[])
    return None


def _replace(tree: ast.AST, old: ast.AST, new: ast.AST) -> None:
    """Put ``new`` where ``old`` sits in ``tree``."""
    for parent in ast.walk(tree):
        for name, value in ast.iter_fields(parent):
            if value is old:
                setattr(parent, name, new)
                return
            if isinstance(value, list):
                for i, item in enumerate(value):
                    if item is old:
                        value[i] = new
                        return


def enumerate_mutants(module: str, src: Path = ROOT / "src") -> list[Mutant]:
    """All mutants of ``module`` (relative to src/uavplan), in a stable order."""
    tree = ast.parse((src / "uavplan" / module).read_text())
    return [Mutant(module, i, getattr(node, "lineno", 0), op, desc) for i, (node, op, desc) in enumerate(_sites(tree))]


def mutant_source(mutant: Mutant, original: str) -> str:
    """``original`` (the module's source) with ``mutant`` applied."""
    tree = ast.parse(original)
    node, op, _ = _sites(tree)[mutant.index]
    new = _replacement(node, op)
    if new is None:
        _apply(node, op)
    else:
        _replace(tree, node, new)
    ast.fix_missing_locations(tree)
    return ast.unparse(tree)


def _test_files(tests_dir: Path, module: str) -> list[str]:
    files: list[str] = []
    for pattern in MODULES[module]:
        files.extend(sorted(glob.glob(str(tests_dir / pattern))))
    return sorted(set(files))


def run_tests(work: Path, files: list[str], timeout: float, env: dict[str, str]) -> tuple[bool, float]:
    """(passed, seconds) for ``files`` against the package in ``work/src``."""
    cmd = [
        sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
        f"--timeout={timeout:g}", "--hypothesis-seed=0", *files,
    ]  # fmt: skip
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=timeout * 10)
        passed = proc.returncode == 0
    except subprocess.TimeoutExpired:
        passed = False
    return passed, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    """Command line: sample mutants per module, run the mapped tests on each, print the survival rates."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--module", action="append", choices=sorted(MODULES), help="modules to mutate (default: all)")
    ap.add_argument("--per-module", type=int, default=30, help="mutants sampled per module (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tests", type=Path, default=ROOT / "tests", help="tests directory to judge with")
    ap.add_argument("--timeout", type=float, default=60.0, help="per-test timeout in seconds")
    ap.add_argument("--list", action="store_true", help="list the sampled mutants and exit")
    ap.add_argument(
        "--lines", type=str, default="", help="comma-separated source lines: only the sampled mutants there"
    )
    args = ap.parse_args(argv)
    modules = args.module or list(MODULES)

    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    total_killed = total = 0
    with tempfile.TemporaryDirectory(prefix="uavplan-mut-") as tmp:
        work = Path(tmp)
        shutil.copytree(ROOT / "src", work / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        shutil.copytree(args.tests, work / "tests", ignore=shutil.ignore_patterns("__pycache__", ".hypothesis"))
        shutil.copy(ROOT / "pyproject.toml", work / "pyproject.toml")
        if (ROOT / "examples").is_dir():  # some tests read the example files next to tests/
            shutil.copytree(ROOT / "examples", work / "examples")
        env["PYTHONPATH"] = str(work / "src")
        for module in modules:
            mutants = enumerate_mutants(module, work / "src")
            sample = list(mutants)
            if args.per_module and len(sample) > args.per_module:
                sample = sorted(
                    random.Random(f"{args.seed}:{module}").sample(sample, args.per_module), key=lambda m: m.index
                )
            if args.lines:
                wanted = {int(v) for v in args.lines.split(",")}
                sample = [m for m in sample if m.line in wanted]
            files = [str(Path("tests") / Path(f).name) for f in _test_files(work / "tests", module)]
            print(f"== {module}: {len(sample)} of {len(mutants)} mutants, tests: {' '.join(files)}", flush=True)
            if args.list:
                for m in sample:
                    print(f"   {m.module}:{m.line} {m.operator} {m.description}")
                continue
            target = work / "src" / "uavplan" / module
            original = target.read_text()
            ok, secs = run_tests(work, files, args.timeout, env)
            if not ok:
                print(f"   the unmutated tests fail ({secs:.0f} s): skipping {module}", flush=True)
                continue
            survivors: list[Mutant] = []
            killed = 0
            try:
                for m in sample:
                    target.write_text(mutant_source(m, original))
                    passed, secs = run_tests(work, files, args.timeout, env)
                    killed += not passed
                    if passed:
                        survivors.append(m)
                    state = "SURVIVED" if passed else "killed"
                    print(f"   {state:8s} {m.module}:{m.line} {m.operator} {m.description} ({secs:.0f} s)", flush=True)
            finally:
                target.write_text(original)
            n = len(sample)
            total += n
            total_killed += killed
            rate = killed / n if n else 1.0
            print(
                f"-- {module}: killed {killed}/{n} = {100 * rate:.0f} %, survival {100 * (1 - rate):.0f} %", flush=True
            )
            for m in survivors:
                print(f"   survivor {m.module}:{m.line} {m.operator} {m.description}")
    if total:
        print(f"== all: killed {total_killed}/{total} = {100 * total_killed / total:.0f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
