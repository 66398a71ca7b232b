"""The models beyond the paper, parameter validation, purity, the readers, old overlays refused,
statistics and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from dataset_helpers import corrupt

from simgrasp.core.errors import DatasetError, InputError
from simgrasp.corrupt import (
    MODELS,
    CleanLabels,
    apply_model,
    corruption_stats,
    observed_labels,
)
from simgrasp.corrupt.dataset import CorruptConfig, scene_grid, scene_inputs
from simgrasp.corrupt.models import UNIT, apply_unit_model, corruption_model
from simgrasp.corrupt.visibility import seen_by_views
from simgrasp.io.dataset import SceneDataset
from simgrasp.io.labels import labeled_scene_ids, load_scene_labels
from simgrasp.io.overlays import overlay_dir, unit_masks


def _clean(root, sid, score="analytic", **kw) -> CleanLabels:
    cfg = CorruptConfig(corruption_model(kw.pop("model", "missing-valid"), **kw), score=score)
    return scene_inputs(root, sid, load_scene_labels(root, sid), cfg)[1]


def _grid(root, sid, model="missing", **kw):
    cfg = CorruptConfig(corruption_model(model, **kw))
    return scene_grid(root, sid, load_scene_labels(root, sid), cfg)


def test_models_are_pure_and_seeded(labelled_dataset_master):
    root = labelled_dataset_master
    c = _clean(root, 1)
    copies = {k: v.copy() for k, v in vars(c).items() if isinstance(v, np.ndarray)}
    for name, spec in MODELS.items():
        if spec.unit == UNIT:
            g = _grid(root, 1, name)
            a, b = (apply_unit_model(name, g, np.random.default_rng(7)) for _ in range(2))
            for f in ("hidden", "scaled", "selected"):
                assert np.array_equal(getattr(a, f), getattr(b, f)), (name, f)
            assert a.hidden.shape == g.shape
            continue
        if name == "analytic-as-truth":
            cc = _clean(root, 1, score="physical", model=name)
        else:
            cc = c
        a = apply_model(name, cc, np.random.default_rng(7))
        b = apply_model(name, cc, np.random.default_rng(7))
        for f in ("observed", "angle_index", "width", "score", "changed", "selected"):
            assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=f in ("width", "score")), (name, f)
    for k, v in copies.items():
        assert np.array_equal(getattr(c, k), v, equal_nan=True), f"{k} was modified"
    with pytest.raises(InputError, match="use apply_unit_model"):
        apply_model("missing", c, np.random.default_rng(0))


def test_missing_visibility_hides_invisible_points_first(labelled_dataset_master):
    root = labelled_dataset_master
    for sid in labeled_scene_ids(root):
        g = _grid(root, sid, "missing-visibility", kappa=None)
        inv = np.repeat(~g.visible[:, None], g.n_views, axis=1)
        o = apply_unit_model("missing-visibility", g, np.random.default_rng(0), {"kappa": None})
        assert np.array_equal(o.hidden, inv) and inv.any() and not inv.all()
        k = int(inv.sum()) + 50
        o = apply_unit_model("missing-visibility", g, np.random.default_rng(0), {"kappa": k / g.n_units})
        assert o.hidden.sum() == k and np.all(o.hidden[inv])
        kappa = 0.5 * inv.mean()
        o = apply_unit_model("missing-visibility", g, np.random.default_rng(0), {"kappa": kappa})
        assert not o.hidden[~inv].any() and o.hidden.sum() == int(np.rint(kappa * g.n_units))


def test_visibility_geometry_on_real_views(labelled_dataset_master):
    """Cloud points of a view are seen by that view; points pushed under the table are seen by none."""
    root = labelled_dataset_master
    d = SceneDataset(root)
    for sid in d.scene_ids:
        v = d.views(sid)
        for view in range(len(v["depth"])):
            pts, ids = d.cloud(sid, view)
            seen = seen_by_views(pts, v["depth"], v["K"], v["T_world_camera"], 0.005, v["segmentation"],
                                 ids.astype(np.int64))
            assert seen[view].mean() > 0.99
        L = load_scene_labels(root, sid)
        under = L.points_world.copy()
        under[:, 2] = -0.03
        assert not seen_by_views(under, v["depth"], v["K"], v["T_world_camera"], 0.01).any()
        vis = seen_by_views(L.points_world, v["depth"], v["K"], v["T_world_camera"], 0.01, v["segmentation"],
                            L.point_object_id)
        assert 0.3 < vis.any(axis=0).mean() <= 1.0


def test_missing_object_and_missing_best(labelled_dataset_master):
    g = _grid(labelled_dataset_master, 1, "missing-object")
    o = apply_unit_model("missing-object", g, np.random.default_rng(1), {"kappa": 0.5})
    objs = np.unique(g.point_object_id)
    for i in objs:  # all or nothing per object
        h = o.hidden[g.point_object_id == i]
        assert h.all() or not h.any()
    dropped = [i for i in objs if o.hidden[g.point_object_id == i].all()]
    assert len(dropped) == int(np.rint(0.5 * len(objs)))
    c = _clean(labelled_dataset_master, 1)
    objs = np.unique(c.object_id)
    o = apply_model("missing-best", c, np.random.default_rng(1), {"kappa": 0.6})
    key = np.where(np.isfinite(c.score), c.score, np.inf)
    for i in objs:
        m = c.object_id == i
        assert (~o.observed[m]).sum() == int(np.rint(0.6 * m.sum()))
        assert key[m & o.observed].max() <= key[m & ~o.observed].min()


def test_flips(labelled_dataset_master):
    c = _clean(labelled_dataset_master, 1)
    success = np.isfinite(c.score)
    assert 0.2 < success.mean() < 0.95
    o = apply_model("flip-symmetric", c, np.random.default_rng(2), {"kappa": 0.3})
    s = o.selected
    assert s.sum() == int(np.rint(0.3 * len(c)))
    assert np.all(np.isnan(o.score[s & success]))
    assert np.all(np.isin(o.score[s & ~success], np.float32(c.friction)))
    assert np.array_equal(o.score[~s], c.score[~s], equal_nan=True) and np.array_equal(o.changed, s)
    o = apply_model("flip-asymmetric", c, np.random.default_rng(2), {"kappa_pos": 0.4, "kappa_neg": 0.0,
                                                                     "success_score": "max"})
    assert o.selected.sum() == int(np.rint(0.4 * success.sum())) and not (o.selected & ~success).any()
    o = apply_model("flip-asymmetric", c, np.random.default_rng(2), {"kappa_pos": 0, "kappa_neg": 1,
                                                                     "success_score": "max"})
    assert np.all(o.score[~success] == np.float32(max(c.friction))) and np.array_equal(o.selected, ~success)


def test_gaussian(labelled_dataset_master):
    c = _clean(labelled_dataset_master, 1)
    o = apply_model("gaussian", c, np.random.default_rng(3),
                    {"kappa": 0.5, "sigma_width": 0.004, "sigma_angle": 0.3, "sigma_center": 0.003})
    s = o.selected
    assert abs(s.mean() - 0.5) < 0.01
    assert np.all((o.width >= 0) & (o.width <= 0.1)) and np.all((o.angle_index >= 0) & (o.angle_index < c.n_angles))
    assert not o.center_offset[~s].any() and np.all(np.linalg.norm(o.center_offset[s], axis=1) > 0)
    assert abs(o.center_offset[s].std() - 0.003) < 0.0005
    dw = (o.width - c.width)[s]
    inside = (o.width[s] > 0) & (o.width[s] < 0.1)
    assert abs(dw[inside].std() - 0.004) < 0.0008
    assert np.array_equal(o.width[~s], c.width[~s]) and np.array_equal(o.score, c.score, equal_nan=True)
    o = apply_model("gaussian", c, np.random.default_rng(3), {"sigma_center": 0.0})
    assert o.center_offset is None


def test_analytic_as_truth_on_disk(labelled_dataset):
    root = labelled_dataset
    meta = corrupt(root, "aat", "analytic-as-truth", {}, seed=0)
    assert meta["config"]["score_source"] == "physical"
    diff = total = 0
    for sid in labeled_scene_ids(root):
        o = observed_labels(root, sid, "aat")
        assert np.array_equal(o.score, o.clean.score_analytic, equal_nan=True)
        assert np.array_equal(o.clean.score, o.clean.score_physical, equal_nan=True)
        d = ~((o.score == o.clean.score) | (np.isnan(o.score) & np.isnan(o.clean.score)))
        assert np.array_equal(o.changed, d)
        v = o.clean.verified
        diff += int((d & v).sum())
        total += int(v.sum())
    assert total > 0 and meta["ratios"]["changed_of_verified"] == pytest.approx(diff / total, abs=1e-9)
    with pytest.raises(InputError, match="score source 'physical'"):
        corrupt(root, "aat2", "analytic-as-truth", {}, score="analytic")


@pytest.mark.parametrize("model,params,match", [
    ("missing", {"kappa": 1.5}, r"'kappa' = 1.5 is outside the allowed range \[0, 1\]"),
    ("missing", {"kappa": -0.1}, r"'kappa' .* \[0, 1\]"),
    ("noisy", {"kappa": 0.5, "factor": 2}, r"'factor' = 2 is outside the allowed range \[0, 1\]"),
    ("noisy", {"kappa": "abc", "factor": 0.5}, r"'kappa' = 'abc' is not a number"),
    ("missing", {"kappa": float("nan")}, r"'kappa'"),
    ("missing", {"kapa": 0.5}, r"unknown parameter 'kapa'; its parameters: kappa, selection"),
    ("missing-valid", {"factor": 0.5}, r"unknown parameter 'factor'"),
    ("missing", {"selection": "some"}, r"'selection' = 'some'; allowed: exact, bernoulli"),
    ("gaussian", {"sigma_angle": 4}, r"'sigma_angle' = 4 is outside the allowed range \[0, 3.14159\]"),
    ("nope", {}, r"unknown corruption model 'nope'; known models: missing, noisy"),
])
def test_bad_parameters(labelled_dataset_master, model, params, match):
    with pytest.raises(InputError, match=match):
        corrupt(labelled_dataset_master, "bad", model, params)
    assert not (labelled_dataset_master / "corruptions" / "bad").exists()


def test_bad_names_existing_overlays_and_stale_labels(labelled_dataset):
    root = labelled_dataset
    for bad in ("", "../x", "a/b", "x.tmp-1"):
        with pytest.raises(InputError, match="overlay name"):
            corrupt(root, bad, "missing", {"kappa": 0.5})  # a name that is no single path component
    corrupt(root, "m", "missing", {"kappa": 0.5})
    with pytest.raises(DatasetError, match="already exists"):
        corrupt(root, "m", "missing", {"kappa": 0.6})
    with pytest.raises(DatasetError, match="no corruption overlay 'zzz'"):
        unit_masks(root, 0, "zzz")
    with pytest.raises(DatasetError, match="read it with `unit_masks`"):
        observed_labels(root, 0, "m")
    # The clean labels change after corrupting: the reader refuses the stale overlay.
    p = root / "scenes" / "scene_00000" / "labels.npz"
    p.write_bytes(p.read_bytes())  # same bytes: still fine
    unit_masks(root, 0, "m")
    with np.load(p) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["width"] = arrays["width"] * 1.01
    np.savez_compressed(p, **arrays)
    rerun = r"simgrasp corrupt .* --name m missing --kappa 0.5"
    with pytest.raises(DatasetError, match=r"changed after overlay 'm'.*" + rerun):
        unit_masks(root, 0, "m")


def _make_old(root, name, model, params):
    """An overlay as schema 1 wrote it (rows of valid cells; that meta.json's kind and config)."""
    d = overlay_dir(root, name)
    meta = json.loads((d / "meta.json").read_text())
    meta["overlay_schema_version"] = 1
    meta.pop("unit")
    meta["config"] = {"model": model, "params": params, "score_source": "physical", "max_width": 0.1}
    (d / "meta.json").write_text(json.dumps(meta))


def test_old_overlays_are_refused_with_the_rerun_command(labelled_dataset, capsys, tmp_path):
    from simgrasp.cli import main
    from simgrasp.data import DatasetLabels

    root = labelled_dataset
    corrupt(root, "old-m", "missing", {"kappa": 0.5}, seed=4)
    _make_old(root, "old-m", "missing", {"kappa": 0.5, "selection": "exact"})
    corrupt(root, "old-n", "noisy", {"kappa": 0.5, "factor": 0.6})
    _make_old(root, "old-n", "noisy", {"kappa": 0.5, "factor": 0.6, "selection": "exact"})
    want_m = f"simgrasp corrupt {root} --name old-m missing --kappa 0.5 --seed 4 --force"
    want_n = f"simgrasp corrupt {root} --name old-n noisy --kappa 0.5 --factor 0.6 --force"
    for name, want in (("old-m", want_m), ("old-n", want_n)):
        for read in (lambda n: unit_masks(root, 0, n), lambda n: observed_labels(root, 0, n),
                     lambda n: corruption_stats(root, n), lambda n: DatasetLabels(root, corruption=n)):
            with pytest.raises(DatasetError, match="old corruption models") as e:
                read(name)
            assert want in str(e.value) and "\n" not in str(e.value)
    assert main(["stats", str(root), "--corruption", "old-m", "--no-targets"]) == 2
    got = capsys.readouterr()
    assert want_m in got.err and got.out == ""  # refused before any figure is printed
    assert main(["train", str(root), "--corruption", "old-n", "baseline", "--out", str(tmp_path / "r"),
                 "--epochs", "1", "--no-progress"]) == 2
    assert want_n in capsys.readouterr().err
    # The named rerun command works and the overlay reads again.
    assert main(want_m.split()[1:]) == 0
    assert unit_masks(root, 0, "old-m").hidden.any()


def test_stats_match_meta_and_cli(labelled_dataset, capsys):
    from simgrasp.cli import main

    root = labelled_dataset
    assert main(["corrupt", str(root), "--name", "n", "noisy-cells", "--kappa", "0.6",
                 "--factor", "0.5", "--seed", "9"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "noisy-cells" and out["params"] == {"kappa": 0.6, "factor": 0.5, "selection": "exact"}
    st = corruption_stats(root, "n")
    for k in ("missing", "changed", "selected"):
        if k in st["ratios"]:
            assert st["ratios"][k] == st["recorded"][k]
    for f in ("angle", "width", "score", "center"):
        assert st["ratios"][f] == st["recorded"][f]
    # noisy-cells moves rows to the scaled angle's cell: scores stay per row, the paper's noisy does not move.
    assert st["ratios"]["width"]["mean_abs_change"] > 0 and st["ratios"]["score"]["changed"] == 0
    assert [r["field"] for r in st["rows"]] == ["all", "angle", "width", "score", "center"]
    st_n_changed = st["ratios"]["changed"]
    assert main(["corrupt", str(root), "--name", "g", "gaussian", "--sigma-center", "0.002",
                 "--kappa", "0.5"]) == 0
    capsys.readouterr()
    st = corruption_stats(root, "g")
    assert st["ratios"]["center"]["changed"] == pytest.approx(0.5, abs=0.01)
    assert st["ratios"]["center"]["mean_abs_change_changed"] == pytest.approx(0.002 * np.sqrt(8 / np.pi), rel=0.1)
    # Errors: exit code 2 with a message naming the parameter.
    assert main(["corrupt", str(root), "--name", "x", "missing", "--kappa", "2"]) == 2
    assert "'kappa' = 2.0 is outside the allowed range [0, 1]" in capsys.readouterr().err
    assert main(["corrupt", str(root), "--name", "x", "noisy", "--factor", "1.5"]) == 2
    assert "'factor' = 1.5" in capsys.readouterr().err
    assert main(["corrupt", str(root), "--name", "x", "missing", "--kappa"]) == 2
    capsys.readouterr()
    assert main(["corrupt", "--help"]) == 0  # the models are its subcommands
    listing = capsys.readouterr().out
    assert "missing-visibility" in listing and "missing-valid" in listing
    assert main(["stats", str(root), "--corruption", "n"]) == 0
    text = capsys.readouterr().out
    assert "corruption overlay 'n'" in text and "fraction missing" in text and "width" in text
    assert "score sources over every cell" in text and "hybrid" in text
    assert main(["stats", str(root), "--corruption", "n", "--json", str(root / "q.json")]) == 0
    assert json.loads((root / "q.json").read_text())["corruption"]["ratios"]["changed"] == st_n_changed


def test_scenes_without_labels_are_reported(labelled_dataset, caplog):
    root = labelled_dataset
    (root / "scenes" / "scene_00000" / "labels.npz").unlink()
    with caplog.at_level("WARNING"):
        meta = corrupt(root, "m", "missing", {"kappa": 0.5})
    assert meta["scenes_without_labels"] == [0] and list(meta["scenes"]) == ["1"]
    assert "no complete labels" in caplog.text
