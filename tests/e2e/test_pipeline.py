"""End to end in about a minute: every stage a user chains, on really generated data, through the stage
functions (`simgrasp.stages.run_*`) and the files they write.

2 settled piles (the small test library, 3 rendered views of 160x120) -> labels (analytic on a small grid,
8 MuJoCo trials per scene) -> a `missing` overlay with kappa 0.5 -> the `cpu-small` network trained for one
epoch (3 optimizer steps) with the robust loss on that overlay -> analytic evaluation of the trained network
on one view of one scene, written as results files. Each stage is checked on what the next one (or the user)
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
from simgrasp.io.labels import labeled_scene_ids, load_scene_labels, read_labels_meta
from simgrasp.io.overlays import list_overlays, read_overlay_meta, unit_masks
from simgrasp.losses.spec import loss_from_name
from simgrasp.stages.corrupt import CorruptConfig, CorruptInputs, corruption_model, run_corrupt
from simgrasp.stages.evaluate import EvaluateConfig, EvaluateInputs, PlannerOptions, run_evaluate
from simgrasp.stages.train import TrainInputs, TrainStageConfig, run_train
from simgrasp.train.config import TrainConfig

torch.set_num_threads(1)

N_SCENES, BUDGET, KAPPA, STEPS = 2, 8, 0.5, 3  # 2 scenes x 3 views, batch 2: 3 steps an epoch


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
    rep = run_corrupt(CorruptConfig(corruption_model("missing", kappa=KAPPA), score="analytic"), CorruptInputs(root),
                      root / "corruptions" / "missing-0.5")
    assert list_overlays(root) == ["missing-0.5"] and rep.scenes == N_SCENES
    assert read_overlay_meta(root, "missing-0.5")["ratios"]["kappa_check"]["ok"]
    hidden = np.concatenate([unit_masks(root, sid, "missing-0.5").hidden.reshape(-1) for sid in range(N_SCENES)])
    assert hidden.size > 1000 and abs(hidden.mean() - KAPPA) < 0.02, hidden.mean()

    # train one epoch on the overlay: a finite loss and a checkpoint the planner loads
    cfg = TrainStageConfig(TrainConfig(net="cpu-small", loss=loss_from_name("robust"), score="analytic", epochs=1,
                                       lr_schedule="late", threads=1, seed=0, bn_recalibrate_samples=2,
                                       loader_workers=0), no_progress=True)
    train = run_train(cfg, TrainInputs(root, corruption="missing-0.5"), tmp_path / "run")
    assert train.steps == STEPS and train.epochs == 1
    assert train.final_loss is not None and math.isfinite(train.final_loss) and train.final_loss > 0
    assert (tmp_path / "run" / "checkpoint.pt").is_file()

    # evaluate one view of one scene: a results document with the network's AP in [0, 100]
    ev = run_evaluate(EvaluateConfig(mode="analytic", max_scenes=1, views=(0,), plots=False,
                                     planner=PlannerOptions(passes=1)),
                      EvaluateInputs(datasets=(root,), planner=(str(tmp_path / "run"),), label=("tiny-robust",)),
                      tmp_path / "eval")
    doc = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert ev.files["results"].endswith("results.json") and doc["planner"]["label"] == "tiny-robust"
    assert len(doc["scenes"]) == 1 and [v["view"] for v in doc["scenes"][0]["views"]] == [0]
    ap = doc["aggregate"]["all"]["AP"]
    assert isinstance(ap, float) and 0.0 <= ap <= 100.0, ap
    assert "tiny-robust" in (tmp_path / "eval" / "table.md").read_text()
