"""End to end in about a minute: every stage a user chains, on really generated data, through the public
stage functions and the files they write.

2 settled piles (the small test library, 3 rendered views of 160x120) -> labels (analytic on a small grid,
8 MuJoCo trials per scene) -> a `missing` overlay with kappa 0.5 -> a tiny network trained for a few
optimizer steps with the robust loss on that overlay -> analytic evaluation of the trained network on one
view of one scene, written as results files. Each stage is checked on what the next one (or the user)
reads from disk, not on its return value alone.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from dataset_helpers import generate_tiny_dataset, tiny_scene_toml

from simgrasp.core.vocabulary import FAIL, SUCCESS
from simgrasp.corrupt import corrupt_dataset
from simgrasp.evaluate import EvaluateConfig
from simgrasp.evaluate.report import write_outputs
from simgrasp.evaluate.runner import evaluate_planner
from simgrasp.io.labels import labeled_scene_ids, load_scene_labels, read_labels_meta
from simgrasp.io.overlays import list_overlays, unit_masks
from simgrasp.model import CPU, BinSpec
from simgrasp.train import NetworkPlanner, TrainConfig, train

torch.set_num_threads(1)

# A small PointNet++ (the real GraspNet architecture, narrower), as in tests/unit/train/test_train.py.
TINY = CPU.with_(name="tiny", num_points=1024, sa_npoints=(256, 128, 64, 32), sa_nsamples=(16, 16, 8, 8),
                 sa_mlps=((16, 16, 32), (32, 32, 64), (32, 32, 64), (32, 32, 64)), fp_mlps=((64, 64), (64, 64)),
                 num_view=12, crop_nsample=8, crop_mlp=(16, 32), approach_hidden=64, op_hidden=32,
                 view_bins=BinSpec(0.0, 1.0, 4))
N_SCENES, BUDGET, KAPPA, STEPS = 2, 8, 0.5, 4


@pytest.mark.xdist_group("e2e")
def test_scenes_labels_corrupt_train_evaluate(small_library_dir, tmp_path):
    # scenes + labels
    root = generate_tiny_dataset(tmp_path, small_library_dir, tiny_scene_toml(), count=N_SCENES, seed=0,
                                 n_points=24, n_views=32, physics_budget=BUDGET)
    meta = read_labels_meta(root)
    assert meta["status"] == "complete" and labeled_scene_ids(root) == list(range(N_SCENES))
    outcomes = []
    for sid in range(N_SCENES):
        lab = load_scene_labels(root, sid)
        assert lab.valid.sum() > 0, f"scene {sid}: no valid (annotated) grasp cell"
        fc = lab.fc_score[lab.valid]  # the smallest force-closure friction; NaN: no closure at any
        assert np.isfinite(fc).any() and np.isnan(fc).any(), f"scene {sid}: analytic labels of one kind only"
        assert 0 < len(lab.phys_cell) <= BUDGET and lab.valid.reshape(-1)[lab.phys_cell].all()
        outcomes.append(lab.phys_outcome)
    outcomes = np.concatenate(outcomes)
    assert (outcomes == SUCCESS).any() and (outcomes == FAIL).any(), np.bincount(outcomes)

    # corrupt: the overlay hides about half of the (grasp point, view) units of every scene
    cmeta = corrupt_dataset(root, "missing-0.5", "missing", {"kappa": KAPPA}, seed=0, score_source="analytic")
    assert list_overlays(root) == ["missing-0.5"] and cmeta["ratios"]["kappa_check"]["ok"]
    hidden = np.concatenate([unit_masks(root, sid, "missing-0.5").hidden.reshape(-1) for sid in range(N_SCENES)])
    assert hidden.size > 1000 and abs(hidden.mean() - KAPPA) < 0.02, hidden.mean()

    # train a few steps on the overlay: a finite loss and a checkpoint the planner loads
    cfg = TrainConfig(net=TINY, loss="robust", corruption="missing-0.5", score="analytic", batch_size=2,
                      threads=1, seed=0, epochs=2, views=(0, 1), lr_decay_steps=(), lr_decay_rates=())
    summary = train(root, cfg, tmp_path / "run", progress=False)
    assert summary["steps"] == STEPS and summary["epochs"] == 2
    assert math.isfinite(summary["last"]["loss"]) and summary["last"]["loss"] > 0
    assert (tmp_path / "run" / "checkpoint.pt").is_file()

    # evaluate one view of one scene: a results document with the network's AP in [0, 100]
    planner = NetworkPlanner(tmp_path / "run", name="tiny-robust")
    ecfg = EvaluateConfig(mode="analytic", max_scenes=1, views=(0,), plots=False)
    files = write_outputs(tmp_path / "eval", [evaluate_planner(root, planner, ecfg).document], plots=False)
    doc = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert files["results"].endswith("results.json") and doc["planner"]["name"] == "tiny-robust"
    assert len(doc["scenes"]) == 1 and [v["view"] for v in doc["scenes"][0]["views"]] == [0]
    ap = doc["aggregate"]["all"]["AP"]
    assert isinstance(ap, float) and 0.0 <= ap <= 100.0, ap
    assert "tiny-robust" in (tmp_path / "eval" / "table.md").read_text()
