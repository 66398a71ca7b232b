"""Scene families ship with the package: `--family pile`, `--family scenes/pile.toml` and a path work from any
folder, and a bad value's error lists the valid ones (the CLI, run outside the repository)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from simgrasp.scenes.families import FAMILY_DIR, family_names, resolve_family

ROOT = Path(__file__).resolve().parents[3]


def _cli(*args, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-m", "simgrasp", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300, check=False)


def test_repository_paths_are_the_packaged_files():
    assert family_names() == ["bin", "graspnet", "packed", "pile"]
    for name in family_names():
        assert (ROOT / "scenes" / f"{name}.toml").resolve() == (FAMILY_DIR / f"{name}.toml").resolve()


@pytest.mark.parametrize("spec", ["pile", "pile.toml", "scenes/pile.toml"])
def test_a_name_resolves_anywhere(spec, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_family(spec) == FAMILY_DIR / "pile.toml"
    own = tmp_path / "scenes" / "pile.toml"  # a file of the user's own, under the same name, wins
    own.parent.mkdir()
    own.write_text((FAMILY_DIR / "pile.toml").read_text())
    assert resolve_family("scenes/pile.toml") == Path("scenes/pile.toml")


def test_scenes_command_outside_the_repository(tmp_path):
    for k, spec in enumerate(("pile", "scenes/pile.toml", FAMILY_DIR / "bin.toml")):
        r = _cli("scenes", "--family", spec, "--count", "1", "--views", "1", "--out", tmp_path / f"d{k}",
                 "--no-progress", cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        assert json.loads((tmp_path / f"d{k}" / "meta.json").read_text())["status"] == "complete"
    r = _cli("scenes", "--family", "scenes/heap.toml", "--count", "1", "--out", tmp_path / "bad", cwd=tmp_path)
    assert r.returncode == 2
    assert "'scenes/heap.toml'" in r.stderr and "bin, graspnet, packed, pile or a path" in r.stderr
    assert "scenes/pile.toml, packed.toml" not in r.stderr
