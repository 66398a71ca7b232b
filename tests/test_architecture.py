"""The layering of DESIGN section 2 holds: import-linter's contracts in pyproject.toml pass."""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_hold():
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which("lint-imports")
    assert exe, "import-linter is a dev dependency; install with pip install -e .[dev]"
    res = subprocess.run([exe, "--no-cache"], check=False, cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_cli_help_does_not_import_heavy_modules():
    """`simgrasp --help` and every command's `--help` (which imports its module, its stage and tyro)."""
    code = (
        "import contextlib, io, sys; from simgrasp.cli import COMMANDS, main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['--help']) == 0\n"
        "    for name in COMMANDS:\n"
        "        argv = [name, 'list', '--help'] if name == 'assets' else [name, '--help']\n"
        "        assert main(argv) == 0, name\n"
        "heavy = [m for m in ('torch', 'open3d', 'mujoco', 'coacd') if m in sys.modules]\n"
        "print(','.join(heavy))"
    )
    res = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "", f"CLI start-up imported {res.stdout.strip()}"
