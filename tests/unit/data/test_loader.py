"""The training data pipeline: loader workers, fixed point subsets, plan and cloud caches."""

import csv

import numpy as np
import torch

from simgrasp.data import DataConfig, GraspDataset
from simgrasp.data.loader import CachedClouds, EpochBatches, PlannedBatches, batch_loader, close_loader
from simgrasp.io.dataset import SceneDataset
from simgrasp.model import CPU, BinSpec, neighbour_plan
from simgrasp.train import TrainConfig, fit

TINY = CPU.with_(name="tiny", num_points=1024, sa_npoints=(256, 128, 64, 32), sa_nsamples=(16, 16, 8, 8),
                 sa_mlps=((16, 16, 32), (32, 32, 64), (32, 32, 64), (32, 32, 64)), fp_mlps=((64, 64), (64, 64)),
                 num_view=12, crop_nsample=8, crop_mlp=(16, 32), approach_hidden=64, op_hidden=32,
                 view_bins=BinSpec(0.0, 1.0, 4))


def _pairwise(points: torch.Tensor) -> torch.Tensor:
    return torch.cdist(points.double(), points.double())


def test_fixed_point_subsets_keep_the_points_and_refresh_the_augmentation(synth_dataset):
    cfg = DataConfig(num_points=TINY.num_points, augment=True, point_subsets=2)
    ds = GraspDataset(synth_dataset, TINY, cfg)
    got = {}
    for epoch in range(3):
        ds.set_epoch(epoch)
        got[epoch] = ds[1]
    assert [got[e]["subset"] for e in range(3)] == [0, 1, 0]
    # epochs 0 and 2: the same points up to the rigid augmentation, which differs
    torch.testing.assert_close(_pairwise(got[0]["points"]), _pairwise(got[2]["points"]), atol=1e-5, rtol=0)
    assert not torch.equal(got[0]["augmentation"], got[2]["augmentation"])
    assert torch.equal(got[0]["point_gp"], got[2]["point_gp"])  # assignment depends on distances only
    assert not torch.allclose(_pairwise(got[0]["points"]), _pairwise(got[1]["points"]), atol=1e-3)
    fresh = GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points, augment=True))
    assert fresh[1]["subset"] == -1


def test_cached_plans_equal_fresh_plans_of_the_augmented_points(synth_dataset):
    ds = GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points, augment=True, point_subsets=1))
    batches = PlannedBatches(ds, TINY)
    keys = [(0, i) for i in range(len(ds))]
    batches[keys]  # fills the plan cache at epoch 0
    later = batches[[(1, i) for i in range(len(ds))]]  # epoch 1: other augmentation, cached plans
    assert batches.hits == len(ds) and batches.misses == len(ds)
    for i in range(len(ds)):
        fresh = neighbour_plan(later["points"][i], TINY)
        for k, v in fresh.items():
            cached = later["plan"][k][i]
            if k == "crop_cand":
                n = int(fresh["crop_count"].max())
                v, cached = v[..., :n], cached[..., :n]
            assert torch.equal(cached, v), (i, k)


def test_cloud_cache_returns_the_stored_views_within_its_budget(synth_dataset):
    scenes = SceneDataset(synth_dataset)
    sid = scenes.scene_ids[0]
    one_view = sum(a.nbytes for a in scenes.cloud(sid, 0))
    cached = CachedClouds(scenes, max_mb=1.5 * one_view / 2**20)  # room for one view only
    for v in (0, 1, 0):
        for a, b in zip(cached.cloud(sid, v), scenes.cloud(sid, v)):
            np.testing.assert_array_equal(a, b)
    assert len(cached._views) == 1 and cached.root == scenes.root


def test_loader_workers_and_plan_cache_train_the_same_weights(synth_dataset, tmp_path):
    base = TrainConfig(net_override=TINY, batch_size=2, threads=1, epochs=2, views=(0,),
                       lr_decay_steps=(1,), lr_decay_rates=(0.5,), bn_recalibrate_samples=2)
    runs = {}
    for name, cfg in {"main": base, "worker": base.replace(loader_workers=1),
                      "subsets": base.replace(point_subsets=1), "subsets+worker": base.replace(
                          point_subsets=1, loader_workers=1)}.items():
        runs[name] = fit(synth_dataset, cfg, tmp_path / name, progress=False).model.state_dict()
    for a, b in (("main", "worker"), ("subsets", "subsets+worker")):
        for k in runs[a]:
            assert torch.equal(runs[a][k], runs[b][k]), (a, b, k)
    rows = list(csv.DictReader((tmp_path / "worker" / "metrics.csv").read_text().splitlines()))
    for col in ("wall_s", "cpu_s", "elapsed_s", "steps_per_s", "samples_per_s"):
        assert all(float(r[col]) > 0 for r in rows), col
    assert float(rows[1]["elapsed_s"]) > float(rows[0]["elapsed_s"])


def test_epoch_batches_and_loader_shutdown(synth_dataset):
    ds = GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points))
    sampler = EpochBatches(3)
    sampler.set_epoch(0, list(range(len(ds)))[::-1])
    assert [len(b) for b in sampler] == [3] * (len(ds) // 3) + ([len(ds) % 3] if len(ds) % 3 else [])
    loader = batch_loader(PlannedBatches(ds, TINY), sampler, workers=1)
    first = next(iter(loader))
    assert first["points"].shape == (3, TINY.num_points, 3) and first["plan"]["fps0"].shape == (3, 256)
    close_loader(loader)
    assert loader._iterator is None
