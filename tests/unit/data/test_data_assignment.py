"""Label assignment, camera-frame labels, augmentation consistency and missing-label masking."""

import math

import numpy as np
import pytest
import torch

from simgrasp.core.transforms import invert_T
from simgrasp.data import (
    IGNORE,
    MISSING,
    DataConfig,
    DatasetLabels,
    GraspDataset,
    LabelRows,
    collate,
    seed_targets,
)
from simgrasp.data.grid import fibonacci_templates, frames_at_angle0
from simgrasp.model import CPU, BinSpec

TINY = CPU.with_(name="tiny", num_points=1024, sa_npoints=(256, 128, 64, 32), sa_nsamples=(16, 16, 8, 8),
                 sa_mlps=((16, 16, 32), (32, 32, 64), (32, 32, 64), (32, 32, 64)), fp_mlps=((64, 64), (64, 64)),
                 num_view=60, crop_nsample=8, crop_mlp=(16, 32), approach_hidden=64, op_hidden=32,
                 view_bins=BinSpec(0.0, 1.0, 4))


def one_row_provider(base: DatasetLabels, row: int):
    """A provider keeping a single label row of each scene (so the cell it lands in is unambiguous)."""
    def provider(sid):
        lab = base(sid)
        keep = {k: getattr(lab, k)[row:row + 1] for k in LabelRows._ROW_FIELDS}
        return LabelRows(views=lab.views, angles=lab.angles, depths=lab.depths,
                         point_object_id=lab.point_object_id, points_world=lab.points_world,
                         T_world_object=lab.T_world_object, **keep)
    return provider


def test_points_and_grasp_points_in_camera_frame(synth_dataset):
    ds = GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points, score="analytic"))
    s = ds[1]
    sid, view = ds.samples[1]
    T_cw = invert_T(ds.camera_poses(sid)[view])
    lab = ds.labels(sid)
    want = lab.points_world[s["gp_index"].numpy()] @ T_cw[:3, :3].T + T_cw[:3, 3]
    np.testing.assert_allclose(s["gp_xyz"].numpy(), want, atol=1e-5)
    world = s["points"].numpy().astype(np.float64) @ invert_T(T_cw)[:3, :3].T + invert_T(T_cw)[:3, 3]
    cloud, _ = ds.scenes.cloud(sid, view)
    d = np.min(np.linalg.norm(world[:50, None] - cloud[None].astype(np.float64), axis=-1), axis=1)
    assert d.max() < 1e-5  # every input point is a cloud point of that view, moved to the camera frame


def test_assignment_within_radius_and_same_object(synth_dataset):
    cfg = DataConfig(num_points=TINY.num_points, assign_radius=0.01, score="analytic")
    ds = GraspDataset(synth_dataset, TINY, cfg)
    s = ds[0]
    lab = ds.labels(ds.samples[0][0])
    pts, gp, oid = s["points"].numpy(), s["point_gp"].numpy(), s["object_id"].numpy()
    gxyz = s["gp_xyz"].numpy()
    gobj = lab.point_object_id[s["gp_index"].numpy()]
    hit = gp >= 0
    assert hit.any() and (~hit & (oid >= 0)).any()
    assert np.all(np.linalg.norm(pts[hit] - gxyz[gp[hit]], axis=1) < 0.01 + 1e-6)
    assert np.all(gobj[gp[hit]] == oid[hit])
    assert np.all(gp[oid < 0] == -1)  # table points take no grasp labels
    # A point left unlabeled really is farther than the radius from every grasp point of its object.
    lab_cam = lab.points_world @ invert_T(ds.camera_poses(ds.samples[0][0])[ds.samples[0][1]])[:3, :3].T \
        + invert_T(ds.camera_poses(ds.samples[0][0])[ds.samples[0][1]])[:3, 3]
    for i in np.flatnonzero(~hit & (oid >= 0))[:50]:
        mine = lab_cam[lab.point_object_id == oid[i]]
        assert np.min(np.linalg.norm(mine - pts[i], axis=1)) >= 0.01 - 1e-6
    # Seeds: one on a labeled point, one far from every label -> unlabeled (MISSING), or IGNORE.
    b = collate([s])
    lab_i, far_i = int(np.flatnonzero(hit)[0]), int(np.flatnonzero(~hit & (oid >= 0))[0])
    bg_i = int(np.flatnonzero(oid < 0)[0])
    outputs = {"seed_inds": torch.tensor([[lab_i, far_i, bg_i]]), "view_index": torch.zeros(1, 3, dtype=torch.long)}
    t = seed_targets(b, outputs, far_seeds="missing")
    assert (t["view_obs"][0, 0] >= 0).all() and (t["view_obs"][0, 1] == MISSING).all()
    assert (t["view_obs"][0, 2] == IGNORE).all() and (t["score_obs"][0, 2] == IGNORE).all()
    assert t["objectness"].tolist() == [[1, 1, 0]]
    t2 = seed_targets(b, outputs, far_seeds="ignore")
    assert (t2["view_obs"][0, 1] == IGNORE).all() and (t2["score_obs"][0, 1] == IGNORE).all()
    # graspnet-baseline's rule: every object point takes the nearest grasp point of its object, however far;
    # within the radius it is the same assignment.
    near = GraspDataset(synth_dataset, TINY, cfg.replace(far_seeds="nearest"))[0]
    gp_n = near["point_gp"].numpy()
    assert np.all(gp_n[oid >= 0] >= 0) and np.all(gp_n[oid < 0] == -1)
    assert np.array_equal(near["gp_xyz"].numpy()[gp_n[hit]], gxyz[gp[hit]])
    for i in np.flatnonzero(~hit & (oid >= 0))[:50]:
        mine = lab_cam[lab.point_object_id == oid[i]]
        got = np.linalg.norm(near["gp_xyz"].numpy()[gp_n[i]] - pts[i])
        assert got == pytest.approx(np.min(np.linalg.norm(mine - pts[i], axis=1)), abs=1e-5)
    t3 = seed_targets(collate([near]), outputs, far_seeds="nearest")
    assert bool(t3["labeled_seed"][0, :2].all()) and (t3["view_obs"][0, 1] >= 0).all()


def test_hidden_rows_are_exactly_the_overlay_units_with_nearest_assignment(synth_dataset):
    """Invariant of the robust loss's rows on generated data: with every object seed assigned, an observed
    MISSING row is a label the overlay hid (clean known) and the clean run has no MISSING row at all
    (analytic scores: every cell known), so L_u acts on hidden labels only."""
    cfg = DataConfig(num_points=TINY.num_points, score="analytic", far_seeds="nearest")
    clean = GraspDataset(synth_dataset, TINY, cfg)[0]
    miss = GraspDataset(synth_dataset, TINY, cfg, corruption="missing-0.5")[0]
    for k in ("view", "best_angle", "best_score", "best_width", "score"):
        assert int((clean[f"{k}_obs"] == MISSING).sum()) == 0, k
        hidden = miss[f"{k}_obs"] == MISSING
        assert hidden.any() and not bool((miss[f"{k}_clean"][hidden] == MISSING).any()), k


def _positive_cells(sample):
    """(grasp point, model view, depth, angle) of every cell with a positive score code."""
    return [tuple(int(x) for x in c) for c in torch.nonzero(sample["score_clean"] > 0)]


@pytest.mark.parametrize("index", [0, 1, 2, 3])
def test_augmented_labels_follow_the_points(synth_dataset, index):
    base = DatasetLabels(synth_dataset, score="analytic")
    lab0 = base(0)
    good = np.flatnonzero(np.isfinite(lab0.score_clean) & (lab0.score_clean < 0.5))
    provider = one_row_provider(base, int(good[len(good) // 2]))
    plain = GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points, score="analytic",
                                                         assign_radius=0.03), labels=provider)
    aug = GraspDataset(synth_dataset, TINY, DataConfig(num_points=TINY.num_points, score="analytic",
                                                       assign_radius=0.03, augment=True, seed=0), labels=provider)
    aug.set_epoch(3)
    plain.set_epoch(3)
    a, p = aug[index], plain[index]
    A = a["augmentation"].numpy()
    if index == 0:
        assert a["flip"] or abs(a["angle"]) > 0
    # Same sampled points, moved by the augmentation; grasp points too.
    np.testing.assert_allclose(a["points"].numpy(), p["points"].numpy() @ A.T, atol=1e-5)
    np.testing.assert_allclose(a["gp_xyz"].numpy(), p["gp_xyz"].numpy() @ A.T, atol=1e-5)
    assert torch.equal(a["point_gp"], p["point_gp"])
    # The single label lands where its approach and closing axis, moved by the augmentation, point.
    sid, view = aug.samples[index]
    lab = provider(sid)
    T_cw = invert_T(aug.camera_poses(sid)[view])
    o = lab.point_object_id[lab.point_index[0]]
    M = A @ T_cw[:3, :3] @ lab.T_world_object[o][:3, :3]
    v_l, a_l = lab.view_index[0], lab.angle_clean[0]
    approach = M @ -lab.views[v_l]
    y0, z0 = frames_at_angle0(-lab.views[v_l])
    closing = M @ (math.cos(lab.angles[a_l]) * y0 + math.sin(lab.angles[a_l]) * z0)
    templates = fibonacci_templates(TINY.num_view)
    cells = _positive_cells(a)
    if not len(a["gp_xyz"]) or lab.point_index[0] not in a["gp_index"].tolist():
        pytest.skip("the labeled grasp point is not seen from this view")
    assert cells, "the label vanished"
    spacing = np.max(np.min(np.arccos(np.clip(templates @ templates.T - 2 * np.eye(len(templates)), -1, 1)), 1))
    for g, j, d, k in cells:
        assert a["gp_index"][g] == lab.point_index[0] and d == lab.depth_index[0]
        ang = math.acos(np.clip(-templates[j] @ approach, -1, 1))
        assert ang <= spacing + 1e-6
        my0, mz0 = frames_at_angle0(-templates[j])
        theta = k * math.pi / TINY.num_angle
        y = math.cos(theta) * my0 + math.sin(theta) * mz0
        # Closing axes agree mod pi within half an angle class plus the view mismatch.
        err = math.acos(min(1.0, abs(float(y @ closing)) / np.linalg.norm(closing)))
        assert err <= math.pi / (2 * TINY.num_angle) + ang + 1e-6


def test_hidden_rows_do_not_depend_on_their_clean_values(synth_dataset):
    base = DatasetLabels(synth_dataset, score="analytic", corruption=None)
    lab = base(0)
    rng = np.random.default_rng(0)
    hidden = rng.random(len(lab)) < 0.5

    def provider_with(change: bool):
        def provider(sid):
            lb = base(sid)
            f = {k: getattr(lb, k).copy() for k in LabelRows._ROW_FIELDS}
            f["observed"] = ~hidden[: len(lb)] if sid == 0 else f["observed"]
            if change and sid == 0:
                h = ~f["observed"]
                f["score_clean"][h] = 0.2
                f["width_clean"][h] = 0.05
                f["angle_clean"][h] = (f["angle_clean"][h] + 1) % len(lb.angles)
                f["score_obs"][h], f["width_obs"][h], f["angle_obs"][h] = 0.4, 0.03, 0
            return LabelRows(views=lb.views, angles=lb.angles, depths=lb.depths, point_object_id=lb.point_object_id,
                             points_world=lb.points_world, T_world_object=lb.T_world_object, **f)
        return provider

    cfg = DataConfig(num_points=TINY.num_points, score="analytic")
    a = GraspDataset(synth_dataset, TINY, cfg, labels=provider_with(False))[0]
    b = GraspDataset(synth_dataset, TINY, cfg, labels=provider_with(True))[0]
    # The observed codes may not see the hidden rows' values; only their positions (as MISSING)...
    # ...except that changing a hidden row's clean angle moves where it is MISSING: compare the rest.
    for k in ("score_obs", "width_obs"):
        same = (a[k] == b[k]) | (a[k] == MISSING) | (b[k] == MISSING)
        assert bool(same.all()), k
    assert (a["score_obs"] == MISSING).any()
    assert not torch.equal(a["score_clean"], b["score_clean"])  # the clean ones did change


def test_overlay_missing_rows_are_masked(synth_dataset):
    cfg = DataConfig(num_points=TINY.num_points)
    clean = GraspDataset(synth_dataset, TINY, cfg)[0]
    miss = GraspDataset(synth_dataset, TINY, cfg, corruption="missing-0.5")[0]
    assert torch.equal(clean["points"], miss["points"])
    assert torch.equal(clean["score_clean"], miss["score_clean"])
    n_missing_clean = int((clean["score_obs"] == MISSING).sum())
    n_missing = int((miss["score_obs"] == MISSING).sum())
    assert n_missing > n_missing_clean  # unverified physics cells are MISSING in both; the overlay adds more
    known = miss["score_obs"] >= 0
    assert torch.equal(miss["score_obs"][known], clean["score_obs"][known])
    noisy = GraspDataset(synth_dataset, TINY, cfg, corruption="noisy-0.5")[0]
    # The paper's noisy changes the best-angle rotation / width targets only, never a cell's score.
    assert not torch.equal(noisy["best_width_obs"], noisy["best_width_clean"])
    for k in ("score", "width", "tol", "view", "best_score", "best_cell", "best_tol"):
        assert torch.equal(noisy[f"{k}_obs"], noisy[f"{k}_clean"]), k
