"""The paper's protocols on a really generated labelled dataset, at the level of the ground truth:
(point, view) units hidden / scaled at kappa, MCAR over every grasp of the grid (the positive rate of
hidden grasps equals that of observed ones), independence of the selection, determinism, identity at
kappa = 0, clean labels untouched, and the MNAR `missing-valid` failing the same invariant.
(The network-target invariants are tests/unit/data/test_target_invariants.py.)"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from dataset_helpers import corrupt
from scipy.stats import chi2_contingency

from simgrasp.corrupt import observed_labels
from simgrasp.corrupt.unit_stats import cell_scores
from simgrasp.io.labels import labeled_scene_ids, load_scene_labels
from simgrasp.io.overlays import overlay_dir, read_overlay_meta, unit_masks


def _tol(kappa: float, n: int, scenes: int = 2) -> float:
    """Binomial tolerance: 4 standard deviations of a Binomial(n, kappa) fraction, plus per-scene rounding."""
    return 4 * math.sqrt(kappa * (1 - kappa) / n) + scenes / (2.0 * n)


def _all_bytes(root: Path, sub: str = "") -> dict[str, bytes]:
    base = root / sub if sub else root
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(base.rglob("*")) if p.is_file()}


def _clean_bytes(root: Path) -> dict[str, bytes]:
    return {k: v for k, v in _all_bytes(root).items() if not k.startswith("corruptions/")}


def _independence_p(mask: np.ndarray, groups: np.ndarray) -> float:
    _, inv = np.unique(groups, return_inverse=True)
    table = np.zeros((2, inv.max() + 1))
    np.add.at(table, (mask.astype(int), inv), 1)
    return float(chi2_contingency(table)[1])


def _pooled_units(root: Path, name: str, which: str = "hidden"):
    """Per (point, view) unit of every scene: the mask, its object, its x position class, and whether it
    holds a positive analytic grasp."""
    mask, obj, x, positive = [], [], [], []
    for sid in labeled_scene_ids(root):
        m = getattr(unit_masks(root, sid, name), which)
        L = load_scene_labels(root, sid)
        v = m.shape[1]
        _, mu = cell_scores(L, "analytic")
        mask.append(m.reshape(-1))
        obj.append(np.repeat(L.point_object_id + 100 * sid, v))
        x.append(np.repeat(L.points_world[:, 0], v))
        positive.append((np.isfinite(mu) & (1.1 - mu > 0)).any((2, 3)).reshape(-1))
    x = np.concatenate(x)
    return (np.concatenate(mask), np.concatenate(obj), np.searchsorted(np.quantile(x, [0.25, 0.5, 0.75]), x),
            np.concatenate(positive))


@pytest.mark.parametrize("selection", ["exact", "bernoulli"])
def test_missing_is_mcar_over_every_grasp(labelled_dataset, selection):
    root = labelled_dataset
    for kappa in (0.5, 0.7):
        name = f"m{kappa}-{selection}"
        meta = corrupt(root, name, "missing", {"kappa": kappa, "selection": selection}, seed=11)
        r = meta["ratios"]
        assert meta["unit"] == "point-view" and r["units"] > 10000 and r["scaled"] == 0
        assert r["kappa_check"]["ok"] and abs(r["hidden"] - kappa) <= _tol(kappa, r["units"])
        if selection == "exact":  # an exact count per scene
            for rec in meta["scenes"].values():
                assert rec["hidden"] == int(np.rint(kappa * rec["units"]))
        # Positive rate among hidden grasps = among observed ones, for every score source.
        for src, pr in r["positive_rate"].items():
            assert pr["ok"], (src, pr)
            assert pr["known_hidden"] > 0 and pr["known_observed"] > 0
        assert r["positive_rate"]["analytic"]["positive_hidden"] > 100
        hidden, obj, xb, pos = _pooled_units(root, name)
        assert abs(hidden.mean() - r["hidden"]) < 1e-9
        for groups in (obj, xb, pos):
            assert _independence_p(hidden, groups) > 1e-3


def test_the_invariants_have_power(labelled_dataset):
    """The same checks flag the MNAR model (hidden valid cells only: hidden grasps are far richer in
    positives than observed ones) and selections that depend on the object."""
    root = labelled_dataset
    corrupt(root, "mv", "missing-valid", {"kappa": 0.5}, seed=1, score="analytic")
    hidden_pos = hidden = observed_pos = observed = 0
    for sid in labeled_scene_ids(root):
        o = observed_labels(root, sid, "mv")
        L = load_scene_labels(root, sid)
        pos_cell = np.isfinite(L.fc_score) & (1.1 - L.fc_score > 0) & L.valid
        h = np.zeros(L.n_cells, dtype=bool)
        h[o.clean.cell[~o.observed]] = True
        hidden_pos += int((pos_cell.reshape(-1) & h).sum())
        hidden += int(h.sum())
        observed_pos += int((pos_cell.reshape(-1) & ~h).sum())
        observed += int((~h).sum())
    assert hidden_pos / hidden > 20 * observed_pos / observed  # MNAR: not the paper's MCAR
    corrupt(root, "obj", "missing-object", {"kappa": 0.5}, seed=1)
    hidden, obj, _, _ = _pooled_units(root, "obj")
    assert _independence_p(hidden, obj) < 1e-6


def test_noisy_scales_a_fraction_of_units_and_stores_no_score(labelled_dataset):
    root = labelled_dataset
    for kappa, eps in ((0.5, 0.5), (0.6, 0.6)):
        name = f"n{kappa}-{eps}"
        meta = corrupt(root, name, "noisy", {"kappa": kappa, "factor": eps}, seed=5)
        r = meta["ratios"]
        assert r["hidden"] == 0 and r["kappa_check"]["fraction"] == "scaled" and r["kappa_check"]["ok"]
        assert abs(r["scaled"] - kappa) <= _tol(kappa, r["units"])
        for src in ("analytic", "hybrid"):
            n = r["noisy"][src]
            # About kappa of the graspable targets are scaled; widths > 0 all change, angle indices
            # a with floor(eps * a + 1/2) = a (0, and 1 at eps >= 0.5) keep their rotation.
            assert abs(n["scaled_targets"] / n["graspable_targets"] - kappa) < 0.1
            assert 0 < n["rotation_changed"] < n["width_changed"] <= kappa + 0.1
        scaled, obj, xb, pos = _pooled_units(root, name, "scaled")
        for groups in (obj, xb, pos):
            assert _independence_p(scaled, groups) > 1e-3
        # The overlay holds only the two unit masks: no score, no width, no angle.
        for sid in labeled_scene_ids(root):
            with np.load(overlay_dir(root, name) / f"scene_{sid:05d}.npz") as z:
                assert sorted(z.files) == ["hidden", "scaled"]
                assert z["hidden"].shape == load_scene_labels(root, sid).grid_shape[:2]


def test_same_seed_same_bytes_different_seed_different_mask(labelled_dataset):
    root = labelled_dataset
    corrupt(root, "a", "missing", {"kappa": 0.5}, seed=3)
    first = _all_bytes(root, "corruptions/a")
    corrupt(root, "a", "missing", {"kappa": 0.5}, seed=3, force=True)
    assert _all_bytes(root, "corruptions/a") == first
    corrupt(root, "b", "missing", {"kappa": 0.5}, seed=4)
    for sid in labeled_scene_ids(root):
        assert not np.array_equal(unit_masks(root, sid, "a").hidden, unit_masks(root, sid, "b").hidden)
    from simgrasp.core.rng import derive_seed

    meta = read_overlay_meta(root, "a")
    assert meta["seed"] == 3 and meta["scenes"]["1"]["seed"] == derive_seed(3, 1)


@pytest.mark.parametrize("model,params", [
    ("missing", {"kappa": 0}), ("noisy", {"kappa": 0, "factor": 0.5}), ("missing-object", {"kappa": 0}),
    ("missing-visibility", {"kappa": 0}),
])
def test_kappa_zero_is_identity_for_unit_models(labelled_dataset, model, params):
    root = labelled_dataset
    meta = corrupt(root, "id", model, params, seed=2)
    assert meta["ratios"]["hidden"] == 0 and meta["ratios"]["scaled"] == 0
    for sid in labeled_scene_ids(root):
        m = unit_masks(root, sid, "id")
        assert not m.hidden.any() and not m.scaled.any()


@pytest.mark.parametrize("model,params", [
    ("missing-valid", {"kappa": 0}), ("noisy-cells", {"kappa": 0.7, "factor": 1}), ("missing-best", {"kappa": 0}),
    ("flip-symmetric", {"kappa": 0}), ("flip-asymmetric", {"kappa_pos": 0, "kappa_neg": 0}),
    ("gaussian", {"kappa": 0, "sigma_center": 0.01}), ("gaussian", {"sigma_width": 0, "sigma_angle": 0}),
])
def test_kappa_zero_is_identity_for_row_models(labelled_dataset, model, params):
    root = labelled_dataset
    meta = corrupt(root, "id", model, params, seed=2)
    assert meta["ratios"]["missing"] == 0 and meta["ratios"]["changed"] == 0
    for sid in labeled_scene_ids(root):
        o = observed_labels(root, sid, "id")
        t = o.clean
        assert o.observed.all() and not o.changed.any()
        assert np.array_equal(o.angle_index, t.angle_index) and np.array_equal(o.width, t.width)
        assert np.array_equal(o.score, t.score, equal_nan=True) and not o.center_offset.any()


def test_clean_labels_byte_identical(labelled_dataset):
    root = labelled_dataset
    before = _clean_bytes(root)
    assert any(k.endswith("labels.npz") for k in before) and "labels_meta.json" in before
    for i, (model, params) in enumerate([("missing", {"kappa": 0.6}), ("noisy", {"kappa": 0.5, "factor": 0.6}),
                                         ("gaussian", {"sigma_center": 0.005}), ("analytic-as-truth", {}),
                                         ("missing-visibility", {}), ("flip-symmetric", {"kappa": 0.3})]):
        corrupt(root, f"c{i}", model, params, seed=i)
    assert _clean_bytes(root) == before
    assert sorted(p.name for p in (root / "corruptions").iterdir()) == [f"c{i}" for i in range(6)]
