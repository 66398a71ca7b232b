"""End to end through the command line, as a user types it: `simgrasp generate` -> `corrupt` -> `train`
-> `evaluate` -> `export` (GraspGroup and GraspNet-1Billion) -> `view`, each a subprocess of the installed
`simgrasp` entry point, each checked on the files the next command (or the user) reads.

The library functions are tested elsewhere; this test is about what the CLI adds on top of them (parsing,
the output-folder guard and lock, early checks, exit codes, the printed JSON). Small settings keep it about a
minute: the small test library, one scene of 3-4 objects, 2 views of 160x120, 8 physics trials, one
optimizer step of the `cpu-small` network.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from dataset_helpers import tiny_scene_toml

SIMGRASP = [sys.executable, "-m", "simgrasp"]


def _run(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "SIMGRASP_THREADS": "1", "OMP_NUM_THREADS": "1",
           "SIMGRASP_CACHE": str(cwd / "cache")}
    res = subprocess.run([*SIMGRASP, *argv], cwd=cwd, env=env, capture_output=True, text=True, check=False,
                         timeout=600)
    assert res.returncode == 0, f"simgrasp {' '.join(argv)} exited {res.returncode}:\n{res.stderr[-3000:]}"
    return res


@pytest.mark.xdist_group("e2e")
def test_the_documented_pipeline_through_the_cli(small_library_dir, tmp_path):
    (tmp_path / "tiny.toml").write_text(tiny_scene_toml(split="seen", views=2))
    data = tmp_path / "data"

    _run("generate", "--family", "tiny.toml", "--library", str(small_library_dir), "--count", "1", "--seed",
         "0", "--out", str(data), "--physics-budget", "8", "--workers", "1", "--no-progress", cwd=tmp_path)
    assert (data / "labels_meta.json").is_file() and (data / "scenes" / "scene_00000" / "labels.npz").is_file()
    stats = json.loads(_run("stats", str(data), "--json", "-", "--no-targets", cwd=tmp_path).stdout)
    assert stats, "stats printed an empty report"

    _run("corrupt", str(data), "--name", "miss50", "missing", "--kappa", "0.5", "--seed", "0", cwd=tmp_path)
    assert (data / "corruptions" / "miss50").is_dir()

    run = tmp_path / "runs" / "robust"
    _run("train", str(data), "--corruption", "miss50", "robust", "--net", "cpu-small", "--epochs",
         "1", "--out", str(run), "--no-progress", cwd=tmp_path)
    assert (run / "checkpoint.pt").is_file()

    ev = tmp_path / "eval"
    _run("evaluate", str(data), "--planner", str(run), "--planner", "analytic", "--split", "all", "--out",
         str(ev), "--mode", "analytic", "--no-plots", "--passes", "1", cwd=tmp_path)
    doc = json.loads((ev / "results.json").read_text())
    rows = doc if isinstance(doc, list) else doc.get("planners", [doc])
    assert rows, "evaluate wrote no planner"
    assert (ev / "table.md").is_file() and "analytic" in (ev / "table.md").read_text()

    grasps, ply = tmp_path / "g.npy", tmp_path / "cloud.ply"
    _run("export", str(data), "--scene", "0", "--out", str(grasps), "--ply", str(ply), cwd=tmp_path)
    arr = np.load(grasps, allow_pickle=False)
    assert arr.ndim == 2 and arr.shape[1] == 17 and len(arr) > 0 and np.isfinite(arr).all()
    assert ply.read_bytes().startswith(b"ply")

    # The GraspNet-1Billion export into a folder that does not exist yet (what docs/interop.md gives).
    gn = tmp_path / "graspnet"
    _run("export", str(data), "--format", "graspnet1b", "--out", str(gn), cwd=tmp_path)
    assert (gn / "simgrasp_export.json").is_file() and (gn / "scenes").is_dir()

    if not _has_rerun():
        pytest.skip("rerun-sdk is not installed (pip install '.[view]')")
    rrd = tmp_path / "scene.rrd"
    shown = json.loads(_run("view", str(data), "--scene", "0", "--planner", "analytic", "--save", str(rrd),
                            cwd=tmp_path).stdout)
    assert rrd.is_file() and rrd.stat().st_size > 0
    assert shown["scene"] == 0 and shown["save"] == str(rrd) and shown["planned"] > 0 and shown["bodies"] > 0


def _has_rerun() -> bool:
    try:
        import rerun  # noqa: F401
    except ImportError:
        return False
    return True
