"""`--size graspnet`: an export graspnet-baseline reads with its hard-coded sizes (256 images of 1280 x 720,
the 300 x 12 x 4 grid, scene blocks 0..99 / 100..129 / 130..159 / 160..189, label files 000..087 but 018).

The fast tests check the refusals and the id rule; the slow one generates a real scene at GraspNet's size
(`--family graspnet`, `--grid graspnet` with few label points) and reads the export the way
graspnet-baseline's `load_grasp_labels` (every id of range(88) but 18) and `get_data_label`
(`CameraInfo(1280.0, 720.0, ...)`, `range(256)` images) do.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.io as scio
from PIL import Image

from simgrasp.core.errors import InputError

ROOT = Path(__file__).resolve().parents[3]


def test_graspnet_ids_skip_the_id_graspnet_baseline_skips():
    from simgrasp.assets.library import Library
    from simgrasp.export.graspnet1b import library_object_ids

    lib = Library.load(None)
    plain, gn = library_object_ids(lib), library_object_ids(lib, "graspnet")
    assert sorted(plain.values()) == list(range(len(lib.objects)))
    assert 18 not in gn.values() and len(set(gn.values())) == len(lib.objects)
    assert all(gn[n] == k + (k >= 18) for n, k in plain.items())


def test_a_block_never_overflows_at_graspnet_size():
    from simgrasp.export.graspnet1b import _assign_ids

    scenes = [(s, "test_seen") for s in range(31)]
    assert _assign_ids(None, "x", scenes, None)[30] == 130  # the default layout continues past the block
    with pytest.raises(InputError, match="split test_seen holds GraspNet scenes 100..129"):
        _assign_ids(None, "x", scenes, None, "graspnet")
    assert _assign_ids(None, "x", scenes[:30], None, "graspnet")[29] == 129


def test_a_small_dataset_is_refused_with_the_fix(gn_dataset, tmp_path):
    res = subprocess.run([sys.executable, "-m", "simgrasp", "export", str(gn_dataset), "--format", "graspnet1b",
                          "--size", "graspnet", "--out", str(tmp_path / "gn"), "--no-rgb"], capture_output=True,
                         text=True, cwd=ROOT, timeout=300, check=False)
    assert res.returncode == 2
    assert "graspnet-baseline reads 256 of 1280 x 720: generate with --family graspnet" in res.stderr
    assert not (tmp_path / "gn").exists()


@pytest.mark.slow
def test_graspnet_size_export_reads_with_graspnet_baselines_sizes(tmp_path):
    from simgrasp.candidates import CandidateConfig
    from simgrasp.labels.config import LabelConfig
    from simgrasp.scenes.families import resolve_family
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels
    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    root = tmp_path / "ds"
    cfg = ScenesConfig(count=1, seed=3, n_objects=(2, 3), no_progress=True)  # the built-in library: ids fit 0..87
    run_scenes(cfg, ScenesInputs(resolve_family("graspnet")), root)
    cand = CandidateConfig.graspnet(n_points=8, cache_dir=str(tmp_path / "cand"))
    run_labels(LabelsConfig(LabelConfig(candidates=cand, physics_budget=0), threads=1, no_progress=True),
               LabelsInputs(), root)
    out = tmp_path / "graspnet"
    res = subprocess.run([sys.executable, "-m", "simgrasp", "export", str(root), "--format", "graspnet1b",
                          "--size", "graspnet", "--out", str(out), "--no-rgb", "--no-progress"],
                         capture_output=True, text=True, cwd=ROOT, timeout=1200, check=False)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["graspnet_blocks"]["train"] == {"scenes": 1, "of": 100}
    # load_grasp_labels: every id of range(88) but 18 opens, with its tolerance file
    held = [int(x) for x in (out / "scenes" / "scene_0000" / "object_id_list.txt").read_text().split()]
    for i in range(88):
        if i == 18:
            continue
        label = np.load(out / "grasp_label" / f"{i:03d}_labels.npz")
        tol = np.load(out / "tolerance" / f"{i:03d}_tolerance.npy")
        pts, offsets, scores = label["points"], label["offsets"], label["scores"]
        assert offsets.shape[1:] == (300, 12, 4, 3) and scores.shape == tol.shape == (len(pts), 300, 12, 4)
        assert (len(pts) > 0) == (i in held)  # empty files only for ids no exported scene holds
    assert 18 not in held
    # get_data_label: range(256) images, CameraInfo(1280.0, 720.0, fx, fy, cx, cy, factor_depth)
    base = out / "scenes" / "scene_0000" / "realsense"
    for v in (0, 255):
        depth = np.array(Image.open(base / "depth" / f"{v:04d}.png"))
        meta = scio.loadmat(base / "meta" / f"{v:04d}.mat")
        assert depth.shape == (720, 1280) and meta["poses"].shape == (3, 4, len(held))
        K = meta["intrinsic_matrix"]
        assert (K[0][0], K[1][1], K[0][2], K[1][2]) == (927.17, 927.37, 651.32, 349.62)
    assert len(list((base / "meta").iterdir())) == 256
