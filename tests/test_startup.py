"""Start-up cost: the CLI module and ``uavplan --help`` load no numerics (every command imports what it needs)."""

from __future__ import annotations

import subprocess
import sys


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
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
