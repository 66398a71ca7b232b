"""The process-wide defaults: set once by importing simgrasp, a user's own values win, and no other module
of the package sets an environment variable."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[3] / "simgrasp"


def _env_after_import(**env: str) -> dict[str, str]:
    code = "import os, simgrasp; print(os.environ.get('OMP_WAIT_POLICY'), os.environ.get('MUJOCO_GL'))"
    base = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "MUJOCO_GL")}
    out = subprocess.run([sys.executable, "-c", code], env={**base, **env}, capture_output=True, text=True,
                         check=True).stdout.split()
    return {"OMP_WAIT_POLICY": out[0], "MUJOCO_GL": out[1]}


def test_importing_simgrasp_sets_passive_waiting_and_a_headless_backend():
    got = _env_after_import()
    assert got["OMP_WAIT_POLICY"] == "PASSIVE" and got["MUJOCO_GL"] in ("egl", "osmesa")


def test_a_users_settings_win():
    assert _env_after_import(OMP_WAIT_POLICY="ACTIVE", MUJOCO_GL="glfw") == {"OMP_WAIT_POLICY": "ACTIVE",
                                                                             "MUJOCO_GL": "glfw"}


def test_only_the_runtime_package_sets_environment_variables():
    writes = re.compile(r"os\.environ\[[^\]]+\]\s*=|os\.environ\.setdefault|os\.putenv")
    offenders = [str(p.relative_to(PKG)) for p in PKG.rglob("*.py")
                 if p.parent.name != "runtime" and writes.search(p.read_text())]
    assert offenders == [], offenders
