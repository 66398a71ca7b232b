"""Training: GraspNet's loss with masked labels, determinism, exact resume, overfitting, the planner, the CLI."""

import csv
import json

import numpy as np
import pytest
import torch

from simgrasp.core.errors import ConfigError, DatasetError, InputError
from simgrasp.data import MISSING, DataConfig, GraspDataset, collate, seed_targets
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.losses import DEFAULT_ROBUST
from simgrasp.losses.spec import Robust, RobustTeacher, loss_from_name
from simgrasp.model import CPU, BinSpec, build_model
from simgrasp.train import (
    NetworkPlanner,
    TrainConfig,
    data_config,
    fit,
    graspnet_loss,
    load_checkpoint,
    loss_label,
    loss_record,
)

TINY = CPU.with_(name="tiny", num_points=1024, sa_npoints=(256, 128, 64, 32), sa_nsamples=(16, 16, 8, 8),
                 sa_mlps=((16, 16, 32), (32, 32, 64), (32, 32, 64), (32, 32, 64)), fp_mlps=((64, 64), (64, 64)),
                 num_view=12, crop_nsample=8, crop_mlp=(16, 32), approach_hidden=64, op_hidden=32,
                 view_bins=BinSpec(0.0, 1.0, 4))
FAST = {"net_override": TINY, "batch_size": 2, "threads": 1, "views": (0,), "lr_decay_steps": (1,),
        "lr_decay_rates": (0.5,), "loader_workers": 0}


def _batch(root, corruption=None):
    ds = GraspDataset(root, TINY, DataConfig(num_points=TINY.num_points), corruption=corruption, views=[0])
    b = collate([ds[0], ds[1]])
    out = build_model(TINY, seed=0)(b["points"])
    return out, seed_targets(b, out)


@pytest.mark.parametrize("loss", ["baseline", "sce", "gce", "ls"])
def test_masked_rows_change_nothing_for_labeled_only_losses(synth_dataset, loss):
    out, t = _batch(synth_dataset, "missing-0.5")
    cfg = TrainConfig(net_override=TINY, loss=loss_from_name(loss))
    l0, terms0 = graspnet_loss(out, t, cfg)
    hidden = t["score_obs"] == MISSING
    assert hidden.any()
    changed = dict(out)
    changed["score_logits"] = torch.where(hidden[..., None], torch.randn_like(out["score_logits"]) * 10,
                                          out["score_logits"])
    l1, terms1 = graspnet_loss(changed, t, cfg)
    assert torch.equal(terms0["score"], terms1["score"]) and torch.equal(l0, l1)
    # ...while the robust loss does look at them (L_u on confident unlabeled rows).
    sharp = dict(out)
    sharp["score_logits"] = torch.where(hidden[..., None], out["score_logits"] * 0 + torch.arange(11.0) * 5,
                                        out["score_logits"])
    rob = TrainConfig(net_override=TINY, loss=Robust())
    assert not torch.equal(graspnet_loss(out, t, rob)[1]["score"], graspnet_loss(sharp, t, rob)[1]["score"])


def test_weighting_and_noisy_delta(synth_dataset):
    out, t = _batch(synth_dataset, "noisy-0.5")
    total, terms = graspnet_loss(out, t, TrainConfig(net_override=TINY))
    want = terms["objectness"] + terms["view"] + 0.2 * (terms["score"] + terms["angle"] + terms["width"] + terms["tol"])
    torch.testing.assert_close(total, want)
    _, rn = graspnet_loss(out, t, TrainConfig(net_override=TINY, loss=Robust(noisy_delta=0.8)))
    _, r0 = graspnet_loss(out, t, TrainConfig(net_override=TINY, loss=Robust()))
    for h in ("score", "angle", "width"):
        assert not torch.equal(rn[h], r0[h]), h  # L_n on OperationNet's heads
    for h in ("objectness", "view", "tol"):
        assert torch.equal(rn[h], r0[h]), h


def _state_equal(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_determinism_and_exact_resume(synth_dataset, tmp_path):
    cfg = TrainConfig(loss=RobustTeacher(), epochs=2, **FAST)
    full = fit(synth_dataset, cfg, tmp_path / "full", progress=False)
    again = fit(synth_dataset, cfg, tmp_path / "again", progress=False)
    _state_equal(full.model.state_dict(), again.model.state_dict())
    fit(synth_dataset, cfg.replace(epochs=1), tmp_path / "split", progress=False)
    with pytest.raises(DatasetError, match="--resume"):
        fit(synth_dataset, cfg, tmp_path / "split", progress=False)
    resumed = fit(synth_dataset, cfg, tmp_path / "split", resume=True, progress=False)
    _state_equal(full.model.state_dict(), resumed.model.state_dict())
    a, b = load_checkpoint(tmp_path / "full"), load_checkpoint(tmp_path / "split")
    _state_equal(a["teacher"], b["teacher"])
    assert a["epoch"] == b["epoch"] == 2 and a["dataset_hash"] == b["dataset_hash"]
    assert a["optimizer"]["state"][0]["step"] == b["optimizer"]["state"][0]["step"]
    rows = list(csv.DictReader((tmp_path / "split" / "metrics.csv").read_text().splitlines()))
    assert [r["epoch"] for r in rows] == ["1", "2"] and float(rows[1]["lr"]) == 0.5e-3
    with pytest.raises(DatasetError, match="another config"):
        fit(synth_dataset, cfg.replace(lr=0.1), tmp_path / "split", resume=True, progress=False)


def test_dense_crop_phase_trains_the_last_epochs_resumes_exactly_and_reaches_the_planner(synth_dataset, tmp_path):
    cfg = TrainConfig(epochs=3, dense_crop_epochs=1, dense_crop_nsample=24, **FAST)
    assert [cfg.net_at(e).crop_nsample for e in range(3)] == [8, 8, 24]
    assert TrainConfig(net_override=TINY, epochs=3).net_at(2) is TINY  # no dense phase: the net itself
    with pytest.raises(ConfigError, match="dense_crop_epochs=4"):
        TrainConfig(net_override=TINY, epochs=3, dense_crop_epochs=4)
    full = fit(synth_dataset, cfg, tmp_path / "full", progress=False)
    assert load_checkpoint(tmp_path / "full")["net"]["crop_nsample"] == 24
    # The sparse epochs' checkpoint records the sparse crop; resuming into the dense epoch gives the same weights.
    fit(synth_dataset, cfg.replace(epochs=2, dense_crop_epochs=0), tmp_path / "split", progress=False)
    assert load_checkpoint(tmp_path / "split")["net"]["crop_nsample"] == 8
    resumed = fit(synth_dataset, cfg, tmp_path / "split", resume=True, progress=False)
    _state_equal(full.model.state_dict(), resumed.model.state_dict())
    # The dense epoch did crop 24 points: the same weights cropping 8 predict other scores.
    planner = NetworkPlanner(tmp_path / "full", cloud_check=False)
    assert planner.net.crop_nsample == 24 and planner.model.crop.cfg.crop_nsample == 24
    pts = torch.from_numpy(
        GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points))[0]["points"].numpy())
    model = full.model.eval()
    dense = model(pts[None])["score_logits"]
    model.set_crop_nsample(8)
    assert not torch.allclose(dense, model(pts[None])["score_logits"])


def test_clean_accuracy_on_hidden_rows_is_reported(synth_dataset, tmp_path):
    cfg = TrainConfig(loss=Robust(), epochs=1, **FAST)
    s = fit(synth_dataset, cfg, tmp_path / "run", progress=False, corruption="missing-0.5")
    last = s.last
    assert last["score_changed_rows"] > 0 and 0.0 <= last["score_clean_acc_changed"] <= 1.0
    doc = json.loads((tmp_path / "run" / "config.json").read_text())
    assert doc["overlay_hash"]
    # The run records the resolved loss (never a bare "robust"), its every parameter, score source and
    # supervision; the metrics record the supervised score rows by source and each head's L_u coverage.
    rec = doc["config"]["loss_record"]
    assert rec["loss"] == DEFAULT_ROBUST and rec["requested"] == "robust" and rec["target"] == "hard"
    assert {k: rec[k] for k in ("gamma", "xi", "lambda1", "lambda2", "delta", "alpha1", "alpha2")} == {
        "gamma": 0.95, "xi": 0.99, "lambda1": 1.0, "lambda2": 1.0, "delta": None, "alpha1": 1.0, "alpha2": 1.0}
    assert loss_record(tmp_path / "run") == {**rec, "score": cfg.score, "supervision": cfg.supervision}
    assert loss_label(rec).startswith(f"{DEFAULT_ROBUST} (gamma 0.95")
    assert last["sup_analytic"] + last["sup_physics"] > 0
    # best-angle (the default) also supervises 0 scores where nothing is graspable, certain failures of the
    # geometry stage among them; a geometry cell is never a positive target.
    assert cfg.supervision == "best-angle" and last["sup_geometry"] > 0 and last["sup_geometry_positive"] == 0
    for head in ("view", "score", "angle", "width"):
        assert last[f"lu_rows_{head}"] > 0 and 0.0 <= last[f"lu_cover_{head}"] <= 1.0, head
        assert 0.0 <= last[f"lu_cover_{head}_g0.5"] <= 1.0 and last[f"lu_used_{head}"] <= last[f"lu_rows_{head}"]
    # ToleranceNet keeps GraspNet's loss (the paper modifies ApproachNet and OperationNet only): its hidden
    # rows are counted but no γ gate runs there.
    assert last["lu_rows_tol"] > 0 and "lu_cover_tol" not in last
    assert 0.0 < last["hidden_informative_angle"] < 1.0 and 0.0 < last["hidden_informative_view"] < 1.0


def test_overfits_two_scenes(synth_dataset, tmp_path):
    cfg = TrainConfig(epochs=30, lr=1e-2, augment=False, bn_momentum_init=0.1, bn_decay_rate=1.0,
                      **{**FAST, "lr_decay_steps": (), "lr_decay_rates": ()})
    ds = GraspDataset(synth_dataset, TINY, data_config(cfg).replace(fixed_sampling=True), views=[0])
    fit(ds, cfg, tmp_path / "of", progress=False)
    rows = list(csv.DictReader((tmp_path / "of" / "metrics.csv").read_text().splitlines()))
    acc = [float(r["objectness_acc"]) for r in rows]
    loss = [float(r["loss"]) for r in rows]
    assert max(acc[-3:]) > 0.95, acc
    assert np.mean(loss[-5:]) < 0.5 * np.mean(loss[:3]), loss
    for head in ("view", "score"):  # the grasp heads learn too
        assert float(rows[-1][f"{head}_acc"]) > float(rows[0][f"{head}_acc"]) + 0.2


def test_planner_returns_world_frame_grasps(synth_dataset, tmp_path):
    cfg = TrainConfig(epochs=1, **FAST)
    fit(synth_dataset, cfg, tmp_path / "run", progress=False)
    planner = NetworkPlanner(tmp_path / "run", topk=20, cloud_check=False)
    ds = GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points))
    s = ds[0]
    pts, T = s["points"].numpy(), s["T_world_camera"].numpy()
    gs = planner.plan_cloud(pts, T)
    assert 0 < len(gs) <= 20
    world = pts.astype(np.float64) @ T[:3, :3].T + T[:3, 3]
    d = np.min(np.linalg.norm(gs.translation[:, None] - world[None], axis=-1), axis=1)
    assert d.max() < 1e-5  # grasp centres are seed points, in the world frame
    r = gs.rotation
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-5)
    again = planner.plan_cloud(pts, T)
    np.testing.assert_array_equal(gs.to_graspgroup_array(), again.to_graspgroup_array())


def test_planner_pools_passes_and_scales_widths(synth_dataset, tmp_path):
    """passes=K pools the grasps of K point subsets (pass 0 is the single-pass planner's subset), sorted
    by score; width_scale multiplies the decoded widths (graspnet-baseline's 1.2), clipped to the bins."""
    cfg = TrainConfig(epochs=1, **FAST)
    fit(synth_dataset, cfg, tmp_path / "run", progress=False)
    ds = GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points * 2))
    s = ds[0]
    pts, T = s["points"].numpy(), s["T_world_camera"].numpy()  # twice the network's points: subsets differ
    one = NetworkPlanner(tmp_path / "run", passes=1, width_scale=1.0, cloud_check=False).plan_cloud(pts, T)
    three = NetworkPlanner(tmp_path / "run", passes=3, width_scale=1.0, cloud_check=False).plan_cloud(pts, T)
    assert len(one) > 0 and len(three) > len(one)
    assert np.all(np.diff(three.score) <= 0)  # pooled, then ranked by score
    key = lambda g: {tuple(np.round(r, 9)) for r in g.to_graspgroup_array()}
    assert key(one) <= key(three)  # the first pass is the one-pass planner's
    wide = NetworkPlanner(tmp_path / "run", passes=1, width_scale=1.2, cloud_check=False).plan_cloud(pts, T)
    np.testing.assert_allclose(wide.width, np.minimum(1.2 * one.width, TINY.width_bins.high), rtol=1e-6)
    d = NetworkPlanner(tmp_path / "run").describe()
    assert (d["passes"], d["width_scale"], d["cloud_check"]) == (16, 1.2, True)
    with pytest.raises(InputError, match="passes"):
        NetworkPlanner(tmp_path / "run", passes=0)


def test_evaluate_flags_reach_the_network_planner(synth_dataset, tmp_path):
    """`simgrasp evaluate`'s decoding flags build the network planner they name (its describe() is what
    the results record); the built-in planners ignore them; bad values name the flag."""
    from simgrasp.evaluate.planners import make_planner
    from simgrasp.evaluate.settings import PlannerOptions

    fit(synth_dataset, TrainConfig(epochs=1, **FAST), tmp_path / "run", progress=False)
    cfg = PlannerOptions(passes=3, width_scale=1.1, no_tolerance=True, no_view_weight=True, no_cloud_check=True)
    d = make_planner(str(tmp_path / "run"), network=cfg.network_options()).describe()
    assert (d["passes"], d["width_scale"], d["use_tolerance"], d["view_weight"], d["cloud_check"]) == (
        3, 1.1, False, False, False)
    d = make_planner(str(tmp_path / "run"), network=PlannerOptions().network_options()).describe()
    assert (d["passes"], d["width_scale"], d["use_tolerance"], d["view_weight"], d["cloud_check"]) == (
        16, 1.2, True, True, True)
    assert make_planner("analytic", network=cfg.network_options()).describe()["name"] == "analytic"
    for bad, flag in (({"passes": 0}, "--passes"), ({"width_scale": -1.0}, "--width-scale")):
        with pytest.raises(InputError, match=flag):
            PlannerOptions(**bad)


def test_planner_cloud_check_drops_exactly_the_blocked_grasps(synth_dataset, tmp_path):
    """cloud_check keeps the grasps whose gripper boxes hold no point of the whole observed cloud
    (voxelised, as the analytic planner checks its approaches) and nothing else changes."""
    from simgrasp.gripper.cloud_check import cloud_collides, voxel_mean

    cfg = TrainConfig(epochs=1, **FAST)
    fit(synth_dataset, cfg, tmp_path / "run", progress=False)
    ds = GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points))
    s = ds[0]
    pts, T = s["points"].numpy().astype(np.float64), s["T_world_camera"].numpy().astype(np.float64)
    free = NetworkPlanner(tmp_path / "run", passes=2, cloud_check=False).plan_cloud(pts, T)
    checked = NetworkPlanner(tmp_path / "run", passes=2).plan_cloud(pts, T)
    # A cloud far from every grasp blocks nothing; the observed one blocks those it reaches.
    cloud = voxel_mean(pts @ T[:3, :3].T + T[:3, 3], 0.004)
    blocked = cloud_collides(cloud, free, GripperGeometry(), 0.05)
    np.testing.assert_array_equal(checked.to_graspgroup_array(), free[np.flatnonzero(~blocked)].to_graspgroup_array())
    assert not cloud_collides(cloud + 10.0, free, GripperGeometry(), 0.05).any()
    # topk keeps the best of the unblocked grasps.
    top = NetworkPlanner(tmp_path / "run", passes=2, topk=3).plan_cloud(pts, T)
    np.testing.assert_array_equal(top.to_graspgroup_array(), checked[:3].to_graspgroup_array())


def test_cli_trains_one_epoch(synth_dataset, tmp_path):
    from simgrasp.cli import main

    rc = main(["train", str(synth_dataset), "baseline", "--net", "cpu", "--out", str(tmp_path / "r"),
               "--epochs", "1", "--no-progress", "--corruption", "missing-0.5"])
    assert rc == 0
    assert (tmp_path / "r" / "checkpoint.pt").is_file() and (tmp_path / "r" / "summary.json").is_file()
    assert main(["train", str(synth_dataset), "baseline", "--out", str(tmp_path / "r")]) == 2


@pytest.mark.slow
def test_cpu_config_overfits_two_scenes(synth_dataset, tmp_path):
    cfg = TrainConfig(net="cpu", epochs=40, lr=3e-3, augment=False, bn_momentum_init=0.1,
                      bn_decay_rate=1.0, batch_size=2, views=(0,), lr_decay_steps=(), lr_decay_rates=(),
                      loader_workers=0)
    ds = GraspDataset(synth_dataset, CPU, data_config(cfg).replace(fixed_sampling=True), views=[0])
    fit(ds, cfg, tmp_path / "of", progress=False)
    rows = list(csv.DictReader((tmp_path / "of" / "metrics.csv").read_text().splitlines()))
    assert max(float(r["objectness_acc"]) for r in rows[-3:]) > 0.95


def test_device_choice_and_mixed_precision_policy(monkeypatch):
    import contextlib

    from simgrasp.train.compute import autocast, choose_device

    assert choose_device("cpu") == "cpu"
    assert isinstance(autocast("cpu"), contextlib.nullcontext)  # the CPU trains in float32
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert choose_device("auto") == "cpu"
    with pytest.raises(ConfigError, match="no CUDA GPU"):
        choose_device("cuda")
    with pytest.raises(ConfigError, match="auto, cpu, cuda"):
        choose_device("tpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert choose_device("auto") == "cuda"
    seen = {}
    # The CPU build of torch cannot construct a CUDA autocast, so the call is recorded instead.
    monkeypatch.setattr(torch, "autocast", lambda **kw: seen.update(kw) or contextlib.nullcontext())
    autocast("cuda")
    assert seen == {"device_type": "cuda", "dtype": torch.bfloat16}


def test_cli_device_flag(synth_dataset, tmp_path):
    import subprocess
    import sys

    from simgrasp.cli import main

    rc = main(["train", str(synth_dataset), "robust-paper", "--net", "cpu", "--out", str(tmp_path / "r"),
               "--epochs", "1", "--no-progress", "--corruption", "missing-0.5", "--device", "auto"])
    assert rc == 0
    conf = json.loads((tmp_path / "r" / "config.json").read_text())["config"]
    assert conf["device"] == ("cuda" if torch.cuda.is_available() else "cpu")  # auto is recorded resolved
    if not torch.cuda.is_available():
        res = subprocess.run([sys.executable, "-m", "simgrasp", "train", str(synth_dataset), "--out",
                              str(tmp_path / "c"), "--device", "cuda", "--epochs", "1"], capture_output=True, text=True,
                             check=False)
        assert res.returncode == 2 and "--device cuda" in res.stderr and "no CUDA GPU" in res.stderr
        assert not (tmp_path / "c" / "checkpoint.pt").exists()


def test_roc_auc_by_hand():
    from simgrasp.train.validate import roc_auc

    # positives 0.35, 0.8 vs negatives 0.1, 0.4: 3 of the 4 pairs ranked right
    assert roc_auc(np.array([0.1, 0.4, 0.35, 0.8]), np.array([0, 0, 1, 1])) == pytest.approx(0.75)
    assert roc_auc(np.array([0.5, 0.5]), np.array([0, 1])) == pytest.approx(0.5)  # a tie counts half
    assert np.isnan(roc_auc(np.array([0.2, 0.3]), np.array([1, 1])))


def test_validation_on_held_out_scenes(synth_dataset, tmp_path):
    from simgrasp.train.validate import validate_run

    cfg = TrainConfig(epochs=1, scene_ids=(0,), far_seeds="nearest", **FAST)
    fit(synth_dataset, cfg, tmp_path / "run", progress=False)
    v = validate_run(tmp_path / "run", synth_dataset, [1], views=[0], corruption="missing-0.5", gammas=(0.0, 0.5))
    assert 0.0 <= v["score_auc"] <= 1.0 and 0.0 <= v["angle_acc"] <= 1.0 and v["angle_rows"] > 0
    for head in ("view", "angle", "score", "width"):
        g0 = v["gate"][head]["0"]
        # γ = 0 keeps every hidden row L_u takes; accuracy is over the kept rows with a clean label
        assert g0["rows"] > 0 and g0["confident"] == g0["rows"] and 0.0 <= g0["accuracy"] <= 1.0, head
        assert v["gate"][head]["0.5"]["confident"] <= g0["confident"]
    with pytest.raises(InputError, match="training scenes"):
        validate_run(tmp_path / "run", synth_dataset, [0])
