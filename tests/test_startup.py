"""Start-up cost: the CLI module and ``uavplan --help`` load no numerics (every command imports what it needs)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_cli_cost import run_main  # the in-process CLI runner the CLI tests share


def _run(code: str, timeout: float = 60) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, check=True)
    return out.stdout.strip()


def test_cli_import_and_help_load_no_numerics() -> None:
    code = (
        "import sys\n"
        "from uavplan import cli\n"
        "sys.argv = ['uavplan', '--help']\n"
        "try:\n"
        "    cli.main()\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(sorted(m for m in ('numpy', 'scipy', 'matplotlib', 'numba', 'pydantic') if m in sys.modules))\n"
    )
    assert _run(code).splitlines()[-1] == "[]"


@pytest.mark.timeout(300)  # warm_up compiles every kernel when the cache is empty (a kernel source just changed)
def test_warmup_compiles_every_kernel_signature_a_plan_a_cost_evaluation_and_a_flight_use() -> None:
    """After ``warm_up`` an ACOSRA_R plan (paper settings and the default's), a CMA-ES plan, a cost evaluation,
    ``cost --json``'s reading and writing and a DWA flight past the cylinders with a moving sphere add no kernel
    signature: the first command after ``uavplan warmup`` finds everything in numba's cache."""
    code = (
        "import json, numpy as np\n"
        "from uavplan.warmup import kernel_signatures, warm_up\n"
        "from uavplan.cost import evaluate_paths\n"
        "from uavplan.planner import plan_path\n"
        "from uavplan.scenario import default_scenario, with_safety_options\n"
        "warm_up()\n"
        "before = kernel_signatures()\n"
        "sc = default_scenario()\n"
        "paper_like = with_safety_options(sc, 0.0, 'waypoints')  # no margin, the band at the waypoints only\n"
        "for s in (paper_like, sc):\n"
        "    plan = plan_path(s, 'acosrar', pop_size=100, iterations=20, seed=3)\n"
        "    evaluate_paths(s, plan.points[None, 1:-1])\n"
        "plan_path(sc, 'cmaes', pop_size=20, iterations=3, seed=3)\n"
        "# uavplan cost --json: the CSV reader and the JSON writer\n"
        "import pathlib, tempfile\n"
        "from uavplan.cost import evaluate_grouped\n"
        "from uavplan.pathio import read_waypoint_table\n"
        "csv = pathlib.Path(tempfile.mkdtemp()) / 'p.csv'\n"
        "csv.write_text('path,x,y,z\\n' + ''.join(f'{i},{x!r},{y!r},{z!r}\\n' for i in (1, 2)\n"
        "                for x, y, z in plan.points[1:-1].tolist()))\n"
        "t = read_waypoint_table(csv, sc.terrain, start=sc.start, goal=sc.goal)\n"
        "evaluate_grouped(sc, t.points, t.starts, t.counts).json_text(t.ids)\n"
        "# uavplan fly: the DWA along the plan, with the vehicle's limits and a moving sphere crossing it\n"
        "from uavplan.local.dynamics import vehicle_limits\n"
        "from uavplan.local.globalpath import GlobalPath\n"
        "from uavplan.local.obstacles import MovingObstacles, parse_obstacle_flag\n"
        "from uavplan.local.simulate import simulate\n"
        "moving = MovingObstacles([parse_obstacle_flag('60,60,150,4,-1,0,0')])\n"
        "simulate(sc, GlobalPath(plan.flight_path), moving, vehicle_limits(sc), time_limit=20.0)\n"
        "print(json.dumps([len(before), before == kernel_signatures()]))\n"
    )
    count, unchanged = json.loads(_run(code, timeout=290).splitlines()[-1])
    assert count >= 8 and unchanged


def test_warmup_knows_every_kernel_module() -> None:
    """Every numba kernel module of the package is one ``warm_up`` compiles and counts."""
    import uavplan.warmup

    package = Path(uavplan.warmup.__file__).parent
    found = [".".join(p.relative_to(package).with_suffix("").parts) for p in package.rglob("_*_numba.py")]
    assert sorted(found) == sorted(uavplan.warmup.KERNEL_MODULES)


def test_warmup_command_says_it_in_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run_main(monkeypatch, capsys, "warmup")
    assert code == 0, err
    assert re.fullmatch(r"numba kernels: \d+ compiled into numba's cache, \d+ loaded from it \(\d+\.\d s\)\n", out)


def test_the_script_freezes_the_collector_on_exit_and_in_process_callers_do_not() -> None:
    """``uavplan`` (cli.main) skips the exit-time collection of numba's objects; ``app`` (tests, notebooks) does not."""
    code = (
        "import gc, sys\n"
        "from uavplan import cli\n"
        "calls = []\n"
        "gc.freeze = lambda: calls.append(1)\n"
        "sys.argv = ['uavplan', '--help']\n"
        "try:\n"
        "    cli.app(['--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "after_app = len(calls)\n"
        "try:\n"
        "    cli.main()\n"
        "except SystemExit as exc:\n"
        "    code = exc.code\n"
        "print(after_app, len(calls), code)\n"
    )
    assert _run(code).splitlines()[-1] == "0 1 0"


def test_a_plan_that_compiles_says_so_and_a_warm_one_does_not(tmp_path: Path) -> None:
    """On an empty numba cache the reported time is mostly compiling: the summary says it for that plan only,
    not for a later plan in the same process (a notebook, the tests) nor in a later process."""
    import os

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    argv = ["plan", "--algorithm", "pso", "--pop", "6", "--iters", "1"]
    code = (
        "import json\n"
        "from typer.testing import CliRunner\n"
        "from uavplan.cli import app\n"
        f"runs = [CliRunner().invoke(app, {argv!r}) for _ in range(2)]\n"
        "print(json.dumps([[r.exit_code, r.stdout] for r in runs]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    (first_code, first), (second_code, second) = json.loads(out.stdout.strip().splitlines()[-1])
    assert first_code == second_code == 0
    assert re.search(r"the time includes numba compiling \d+ kernel signatures", first)
    assert "numba compiling" not in second
    later = subprocess.run([sys.executable, "-m", "uavplan.cli", *argv], capture_output=True, text=True, env=env)
    assert later.returncode == 0, later.stderr
    assert "numba compiling" not in later.stdout
