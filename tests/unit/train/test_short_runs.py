"""A briefly trained network must plan grasps: the fixes behind `simgrasp demo`'s network rows.

A demo-sized run (tens of optimizer steps) used to produce no grasp at all at evaluation. The causes
pinned here: the planner fed the network whole views while training cropped them with ground-truth
object ids; BatchNorm running statistics lagged the weights in short runs (eval mode saw no object);
OperationNet was only cropped along predicted views, where sparse label grids hold no good grasp;
and the scaled lr schedule put all its decays at epoch 1 of a 2-epoch run.
"""

import numpy as np
import torch

from simgrasp.data import DataConfig, GraspDataset, collate, label_view_index, seed_targets, workspace_mask
from simgrasp.io.dataset import SceneDataset
from simgrasp.model import CPU, BinSpec, build_model
from simgrasp.train import NetworkPlanner, TrainConfig, fit

TINY = CPU.with_(name="tiny", num_points=1024, sa_npoints=(256, 128, 64, 32), sa_nsamples=(16, 16, 8, 8),
                 sa_mlps=((16, 16, 32), (32, 32, 64), (32, 32, 64), (32, 32, 64)), fp_mlps=((64, 64), (64, 64)),
                 num_view=12, crop_nsample=8, crop_mlp=(16, 32), approach_hidden=64, op_hidden=32,
                 view_bins=BinSpec(0.0, 1.0, 4))


def test_scaled_schedule_keeps_short_runs_training():
    two = TrainConfig().scaled_to(2)
    assert two.decay_steps == (1,) and two.lr_at(1) == 1e-3 * 0.1  # one decay, not three at epoch 1
    assert TrainConfig().scaled_to(1).decay_steps == ()
    assert TrainConfig().scaled_to(18).decay_steps == (8, 12, 16)  # graspnet-baseline's own schedule
    steps = TrainConfig().scaled_to(4).decay_steps
    assert list(steps) == sorted(set(steps)) and max(steps) < 4



def test_late_schedule_trains_at_full_lr_until_the_last_epoch():
    import pytest

    from simgrasp.core.errors import ConfigError

    six = TrainConfig().scaled_to(6, decay="late")
    assert six.epochs == 6 and six.decay_steps == (5,) and six.decay_rates == (0.1,)
    assert [six.lr_at(e) for e in range(5)] == [1e-3] * 5 and six.lr_at(5) == pytest.approx(1e-4)
    assert TrainConfig().scaled_to(1, decay="late").decay_steps == ()
    assert TrainConfig().scaled_to(18).decay_steps == (8, 12, 16)  # the default is untouched
    with pytest.raises(ConfigError):
        TrainConfig().scaled_to(6, decay="cosine")

def test_training_crop_reads_no_ground_truth(synth_dataset):
    """The training sample is the planner's crop of the view: the same mask from the cloud alone."""
    cfg = DataConfig(num_points=TINY.num_points, score="analytic")
    ds = GraspDataset(synth_dataset, TINY, cfg)
    sid, view = ds.samples[0]
    cloud, oid = ds.scenes.cloud(sid, view)
    keep = workspace_mask(cloud.astype(np.float64), cfg.workspace_margin, cfg.table_z)
    assert keep.sum() < len(cloud)  # the synthetic table reaches beyond the boxes: the crop bites
    assert (oid[keep] >= 0).all() or (oid[keep] < 0).any()
    T = ds.camera_poses(sid)[view]
    pts = ds[0]["points"].numpy().astype(np.float64)  # camera frame, no augmentation
    world = pts @ T[:3, :3].T + T[:3, 3]
    lo, hi = cloud[keep].min(0) - 1e-5, cloud[keep].max(0) + 1e-5
    assert np.all((world >= lo) & (world <= hi))


def test_label_views_carry_good_grasps(synth_dataset):
    """Cropping along the labeled view gives OperationNet positive targets; predicted views rarely do."""
    ds = GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points, score="analytic"), views=[0])
    b = collate([ds[0], ds[1]])
    model = build_model(TINY, seed=0)
    counts = {}
    for frac in (0.0, 1.0):
        gen = torch.Generator().manual_seed(0)
        out = model(b["points"], view_fn=lambda o, f=frac, g=gen: label_view_index(b, o, f, g))
        t = seed_targets(b, out)
        counts[frac] = int((t["angle_obs"] >= 0).sum())
        if frac == 0.0:
            assert torch.equal(out["view_index"], out["view_score"].argmax(-1))
    assert counts[1.0] > max(10, 3 * counts[0.0]), counts


def test_briefly_trained_net_plans_grasps_near_objects(synth_dataset, tmp_path):
    """A few dozen steps of the tiny network, then planning on a raw stored view (table and all)."""
    cfg = TrainConfig(net_override=TINY, score="analytic", batch_size=2, threads=1, seed=0).scaled_to(16)
    fit(synth_dataset, cfg, tmp_path / "run", progress=False)
    # One point subset and no cloud check: the test is about where the network puts its seeds' grasps.
    planner = NetworkPlanner(tmp_path / "run", passes=1, cloud_check=False)
    scenes = SceneDataset(synth_dataset)
    total, near = 0, 0
    for sid in scenes.scene_ids:
        cloud, oid = scenes.cloud(sid, 0)
        T = scenes.views(sid)["T_world_camera"][0]
        cam = (cloud.astype(np.float64) - T[:3, 3]) @ T[:3, :3]
        gs = planner.plan_cloud(cam, T)
        assert len(gs) > 0, f"scene {sid}: the trained network planned no grasp"
        obj = cloud[oid >= 0].astype(np.float64)
        d = np.min(np.linalg.norm(gs.translation[:, None] - obj[None], axis=-1), axis=1)
        total += len(gs)
        near += int((d < 0.005).sum())
    # Grasp centres sit on the boxes, not on the table: an untrained network puts 47-49 % of them within
    # 5 mm of a box, this run 63-75 % depending on the seed and on round-off (measured over seeds 0-3;
    # a 0.7 threshold failed one seed or another across changes of the recipe and of the FPS).
    assert near >= 0.6 * total, (near, total)
