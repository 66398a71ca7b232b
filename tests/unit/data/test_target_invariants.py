"""docs/design.md §7's invariants at the level the network receives them, on a really generated dataset:
every target under `missing` is its clean value or MISSING (0 changed targets, every head, samples and
loss rows alike); under `noisy` only the rotation and width targets change, exactly as the paper's
factor says; the score sources; and the `simgrasp stats --corruption` lines that report all of it."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from dataset_helpers import corrupt

from simgrasp.data import DataConfig, DatasetLabels, GraspDataset, collate, label_view_index, seed_targets
from simgrasp.data.grid import IGNORE, MISSING, SOURCE_PHYSICS, to_bin
from simgrasp.data.invariants import target_invariants
from simgrasp.io.labels import labeled_scene_ids
from simgrasp.io.overlays import unit_masks
from simgrasp.model import CPU, BinSpec, build_model
from simgrasp.train.loss import HEADS, head_rows

TINY = CPU.with_(name="tiny", num_points=1024, sa_npoints=(256, 128, 64, 32), sa_nsamples=(16, 16, 8, 8),
                 sa_mlps=((16, 16, 32), (32, 32, 64), (32, 32, 64), (32, 32, 64)), fp_mlps=((64, 64), (64, 64)),
                 num_view=60, crop_nsample=8, crop_mlp=(16, 32), approach_hidden=64, op_hidden=32,
                 view_bins=BinSpec(0.0, 1.0, 4))


@pytest.fixture(scope="module")
def corrupted(labelled_dataset_master, tmp_path_factory):
    """A copy of the generated dataset with missing-0.5 and noisy-0.5 (epsilon 0.5) overlays."""
    import shutil

    root = tmp_path_factory.mktemp("targets") / "ds"
    shutil.copytree(labelled_dataset_master, root)
    corrupt(root, "m", "missing", {"kappa": 0.5}, seed=1)
    corrupt(root, "n", "noisy", {"kappa": 0.5, "factor": 0.5}, seed=1)
    return root


@pytest.mark.parametrize("score", ["hybrid", "physical"])
def test_missing_leaves_every_target_clean_or_missing(corrupted, score):
    inv = target_invariants(corrupted, "m", score=score, net=TINY)
    assert inv["samples"] == 6 and inv["clean_matches_unoverlaid"] and inv["missing_ok"]
    for head, c in inv["heads"].items():
        assert c["changed"] == 0, (head, c)
        assert c["identical"] + c["missing"] == c["n"]
    for head in ("view", "angle", "score", "width", "tol"):
        c = inv["heads"][head]
        # kappa1 = 0.5 of every head's targets; targets cluster by unit (about 4 per (point, view) and
        # depth), hence a loose tolerance that shrinks with the count (physical scores: ~70 angle targets).
        assert c["n"] > 0 and abs(c["missing"] / c["n"] - 0.5) < 0.1 + 2 / c["n"] ** 0.5, (head, c)


def test_noisy_changes_only_rotation_and_width(corrupted):
    inv = target_invariants(corrupted, "n", score="hybrid", net=TINY)
    assert inv["noisy_ok"] and inv["clean_matches_unoverlaid"]
    for head in ("view", "cell", "score", "tol", "score_cells", "tol_cells"):
        assert inv["heads"][head]["changed"] == 0 and inv["heads"][head]["missing"] == 0, head
    assert 0.05 < inv["rotation_changed"] < 0.5 and 0.3 < inv["width_changed"] <= 0.55
    # Exactly the paper's factor on the label grid: a -> floor(0.5 a + 1/2), w -> 0.5 w; nothing else moves.
    ds = GraspDataset(corrupted, TINY, DataConfig(num_points=TINY.num_points, score="hybrid"), corruption="n")
    for sid in labeled_scene_ids(corrupted):
        sl = ds.scene_labels(sid)
        o, c = sl["best_obs"], sl["best_clean"]
        scaled = unit_masks(corrupted, sid, "n").scaled[:, :, None] & (c["angle"] >= 0)
        a_l = len(sl["labels"].angles)
        assert np.array_equal(o["angle"][scaled], np.floor(0.5 * c["angle"][scaled] + 0.5).astype(np.int8) % a_l)
        w = sl["labels"]
        widths = np.full((len(w.point_object_id), len(w.views), a_l, len(w.depths)), np.nan)
        widths[w.point_index, w.view_index, w.angle_clean, w.depth_index] = w.width_clean
        w_best = np.take_along_axis(widths, c["cell"].clip(0)[:, :, None, :].astype(np.int64), 2)[:, :, 0]
        assert np.array_equal(o["width"][scaled], to_bin(0.5 * w_best[scaled], TINY.width_bins))
        for k in ("angle", "width"):
            assert np.array_equal(o[k][~scaled], c[k][~scaled])
        for k in ("cell", "score", "tol"):
            assert np.array_equal(o[k], c[k])


def _assert_loss_rows_clean_or_unlabeled(root, overlay: str, scenes: tuple[int, ...]) -> None:
    """Every supervised row of every head, under every supervision, has its clean label or is unlabeled
    (-1); a row whose ground truth the overlay hid is never labeled (best-angle's extra 0 score targets
    are on observed rows only); every head has unlabeled rows (the robust losses' L_u rows)."""
    ds = GraspDataset(root, TINY, DataConfig(num_points=TINY.num_points, score="hybrid"), corruption=overlay)
    model = build_model(TINY, seed=0)
    batch = collate([ds[i] for i in scenes])
    with torch.no_grad():
        out = model(batch["points"], view_fn=lambda o: label_view_index(batch, o, 1.0))
    t = seed_targets(batch, out)
    supervised = {}
    for supervision in ("graspnet", "best-angle", "all-cells"):
        obs, clean = head_rows(out, t, supervision, "obs"), head_rows(out, t, supervision, "clean")
        for head in HEADS:
            o, c = obs[head], clean[head]
            lab = o.mask & (o.labels >= 0)
            assert torch.equal(o.labels[lab], c.labels[lab]) and bool(c.mask[lab].all()), (supervision, head)
            assert not bool((lab & o.hidden).any()), (supervision, head)  # missing stays missing
            if head != "objectness":
                assert bool((o.mask & (o.labels < 0) & o.hidden).any()), (supervision, head)
        supervised[supervision] = int((obs["score"].mask & (obs["score"].labels >= 0)).sum())
    # best-angle adds 0 score targets where nothing is graspable: more labeled score rows than graspnet's.
    assert supervised["best-angle"] > supervised["graspnet"], supervised
    assert int((t["angle_obs"] == MISSING).sum()) > 0 and int((t["angle_clean"] >= 0).sum()) > 0
    assert bool((t["objectness"] >= 0).all()) and not bool((t["objectness"] == IGNORE).any())


def test_loss_rows_never_carry_a_wrong_label(corrupted):
    """What the loss reads under `missing` (pile scenes of the fixture)."""
    _assert_loss_rows_clean_or_unlabeled(corrupted, "m", (0, 4))


def test_score_sources(labelled_dataset_master):
    root = labelled_dataset_master
    phys, ana, hyb = (DatasetLabels(root, s)(1) for s in ("physical", "analytic", "hybrid"))
    v = phys.score_known
    assert 0 < v.sum() < len(v) and np.array_equal(hyb.score_from_physics, v) and not ana.score_from_physics.any()
    assert np.array_equal(hyb.score_clean[v], phys.score_clean[v], equal_nan=True)
    assert np.array_equal(hyb.score_clean[~v], ana.score_clean[~v], equal_nan=True) and hyb.score_known.all()
    ds = GraspDataset(root, TINY, DataConfig(num_points=TINY.num_points, score="hybrid"))
    sl = ds.scene_labels(1)
    assert (sl["source"] == SOURCE_PHYSICS).sum() == v.sum()
    with pytest.raises(Exception, match="score source 'bad'"):
        DatasetLabels(root, "bad")


def test_stats_prints_the_invariant_lines(corrupted, capsys):
    from simgrasp.cli import main

    assert main(["stats", str(corrupted), "--corruption", "m", "--views", "0"]) == 0
    text = capsys.readouterr().out
    for line in ("invariant hidden fraction: ", "invariant positive rate, hybrid scores", "0 changed targets: ok",
                 "invariant clean targets under the overlay = targets without it: ok"):
        assert line in text, line
    assert "FAILED" not in text
    assert main(["stats", str(corrupted), "--corruption", "n", "--views", "0", "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    c = doc["corruption"]
    assert c["ratios"]["kappa_check"]["ok"] and c["targets"]["noisy_ok"] and c["targets"]["rotation_changed"] > 0
    assert doc["score_sources"]["hybrid"]["positive_physics"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("family", ["packed", "bin"])
def test_invariants_hold_in_the_other_scene_families(family, small_library_dir, small_library, tmp_path):
    """The same invariants on a freshly generated packed / bin scene (the pile family is the fixture's)."""
    from dataset_helpers import generate_tiny_dataset, tiny_scene_toml

    root = generate_tiny_dataset(tmp_path, small_library_dir, tiny_scene_toml(family, views=2), count=1, seed=5,
                                 n_points=32, n_views=32, physics_budget=16)
    m = corrupt(root, "m", "missing", {"kappa": 0.5}, seed=2)["ratios"]
    n = corrupt(root, "n", "noisy", {"kappa": 0.5, "factor": 0.5}, seed=2)["ratios"]
    assert m["kappa_check"]["ok"] and n["kappa_check"]["ok"]
    assert all(r["ok"] is not False for r in m["positive_rate"].values())
    inv = target_invariants(root, "m", net=TINY)
    assert inv["missing_ok"] and all(c["missing"] > 0 for h, c in inv["heads"].items() if c["n"])
    assert target_invariants(root, "n", net=TINY)["noisy_ok"]
    _assert_loss_rows_clean_or_unlabeled(root, "m", (0, 1))
