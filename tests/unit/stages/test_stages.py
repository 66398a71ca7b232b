"""The stages layer: each `run_<stage>(config, inputs, out)` on really generated data, its report against
the files it wrote, and the demo's composition against the recipe it replaced (same configs, so the same
outputs and caches)."""

from __future__ import annotations

import json
import typing

import pytest

from simgrasp.stages.corrupt import MODEL_CHOICES, CorruptConfig, CorruptInputs, corruption_model, run_corrupt
from simgrasp.stages.demo import DemoConfig
from simgrasp.stages.evaluate import EvaluateConfig, EvaluateInputs, run_evaluate
from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes
from simgrasp.stages.stats import StatsConfig, StatsInputs, run_stats
from simgrasp.stages.train import LossName


def test_loss_names_are_the_registry_s():
    from simgrasp.losses import LOSSES
    from simgrasp.losses.spec import LOSS_CHOICES, LOSS_NAMES, PARAM_DEFAULTS, ROBUST_VARIANTS

    assert set(typing.get_args(LossName)) == set(LOSSES) == set(LOSS_NAMES) == set(LOSS_CHOICES)
    assert set(PARAM_DEFAULTS) == set(LOSSES) - {"robust"} and set(ROBUST_VARIANTS) < set(PARAM_DEFAULTS)


def test_each_loss_choice_defaults_to_its_registered_parameters():
    """A choice with no flags resolves to the record of its name with no parameters (the runs of before)."""
    from simgrasp.losses.spec import LOSS_CHOICES, RobustPaper, loss_from_name, resolve_loss

    for kind, cls in LOSS_CHOICES.items():
        assert cls().resolve() == resolve_loss(kind), kind
        assert loss_from_name(kind) == cls()
    assert RobustPaper(gamma=0.9).resolve() == resolve_loss("robust-paper", {"gamma": 0.9})
    assert loss_from_name("robust", {"target": "paper", "xi": 0.5}) == RobustPaper(xi=0.5)
    with pytest.raises(Exception, match="no parameter 'gamma'"):
        loss_from_name("gce", {"gamma": 0.9})


def test_each_corruption_model_is_a_choice_with_its_spec_s_fields():
    """The choices' fields and defaults are the registry's parameter specs (names, order, defaults)."""
    import dataclasses

    from simgrasp.corrupt.models import MODELS, resolve_params

    assert list(MODEL_CHOICES) == list(MODELS)
    for kind, cls in MODEL_CHOICES.items():
        assert cls.kind == kind and cls().params() == resolve_params(kind)
        fields = [(f.name, f.default) for f in dataclasses.fields(cls)]
        assert fields == [(p.name, p.default) for p in MODELS[kind].params], kind
    with pytest.raises(Exception, match="unknown parameter 'factor'"):
        corruption_model("missing", factor=0.5)


def test_demo_trains_with_the_config_it_always_used():
    """The run record of the demo's training (RUN/config.json) is the one evaluate/demo.py wrote, so a
    demo output folder of before resumes / is reused as it was."""
    from simgrasp.losses.spec import loss_from_name
    from simgrasp.train import TrainConfig
    from simgrasp.train.compute import DEFAULT_LOADER_WORKERS, choose_threads

    cfg = DemoConfig()
    for loss in cfg.losses:
        old = TrainConfig(net="cpu", loss=loss_from_name(loss), seed=cfg.seed, threads=choose_threads(),
                          loader_workers=DEFAULT_LOADER_WORKERS, score=cfg.score,
                          bn_recalibrate_samples=8).scaled_to(cfg.train_epochs, decay=cfg.lr_schedule)
        rec = cfg.train_config(loss).train.record("missing_0.5")
        assert rec == old.record("missing_0.5")
        assert (rec["lr_decay_steps"], rec["loader_workers"], rec["corruption"]) == ([7], 1, "missing_0.5")


def test_demo_evaluates_with_the_config_it_always_used():
    from simgrasp.evaluate.config import ClutterConfig, PhysicsEvalConfig
    from simgrasp.io.meta import config_to_dict

    cfg = DemoConfig()
    rec = cfg.evaluate_config().record()
    assert rec["modes"] == ["analytic", "physics", "clutter"] and rec["views"] == list(cfg.eval_views)
    assert rec["physics"] == config_to_dict(PhysicsEvalConfig(top_k=cfg.top_k))
    assert rec["clutter"] == config_to_dict(ClutterConfig(rounds=cfg.clutter_rounds, seeds=cfg.clutter_seeds))


def test_scenes_stage_applies_its_overrides_and_reports_what_it_wrote(small_library_dir, tmp_path):
    from dataset_helpers import tiny_scene_toml

    from simgrasp.io.dataset import SceneDataset
    from simgrasp.scenes.spec import SceneSpec

    family = tmp_path / "tiny.toml"
    family.write_text(tiny_scene_toml(views=1))
    out = tmp_path / "ds"
    rep = run_scenes(ScenesConfig(count=1, seed=2, n_objects=(2, 2), split="seen", no_progress=True),
                     ScenesInputs(family, library=small_library_dir), out)
    ds = SceneDataset(out)
    assert rep.complete and rep.scenes_accepted == len(ds.scene_ids) == 1 and rep.out == str(out)
    spec = SceneSpec.from_json(ds.scene_json(ds.scene_ids[0]))
    assert len(spec.objects) == 2 and spec.split == "seen"
    assert json.loads(json.dumps(rep.to_json()))["scenes_accepted"] == 1


def test_corrupt_and_stats_stages_report_what_the_overlay_holds(synth_dataset, tmp_path):
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(synth_dataset, root)
    rep = run_corrupt(CorruptConfig(corruption_model("missing", kappa=0.5), seed=3), CorruptInputs(root),
                      root / "corruptions" / "m")
    meta = json.loads((root / "corruptions" / "m" / "meta.json").read_text())
    assert rep.model == "missing" and rep.params == meta["config"]["params"] == {"kappa": 0.5, "selection": "exact"}
    assert rep.ratios["hidden"] == meta["ratios"]["hidden"] and rep.scenes == len(meta["scenes"])
    with pytest.raises(Exception, match="already exists"):
        run_corrupt(CorruptConfig(corruption_model("missing")), CorruptInputs(root), root / "corruptions" / "m")
    with pytest.raises(Exception, match="no overlay directory"):
        run_corrupt(CorruptConfig(corruption_model("missing")), CorruptInputs(root), tmp_path / "m")
    st = run_stats(StatsConfig(no_targets=True), StatsInputs(root, corruption="m"), tmp_path / "q.json")
    written = json.loads((tmp_path / "q.json").read_text())
    assert written["corruption"]["model"] == "missing" and written["scenes"] == st.scenes == 2
    assert json.loads(json.dumps(st.to_json())) == written
    assert st.corruption is not None and st.corruption.model == "missing" and st.corruption.scenes == 2
    assert any("corruption overlay 'm'" in line for line in st.lines)


def test_evaluate_stage_pools_datasets_and_tables_several_planners(labelled_dataset, tmp_path):
    """Two datasets pooled per split (one document per planner), two planners one table, in order."""
    cfg = EvaluateConfig(mode="analytic", views=(0,), max_scenes=1, plots=False)
    rep = run_evaluate(cfg, EvaluateInputs(datasets=(labelled_dataset, labelled_dataset), planner=("oracle", "random"),
                                           label=("truth", "dice")), tmp_path / "eval")
    docs = json.loads((tmp_path / "eval" / "results.json").read_text())["runs"]
    assert [d["planner"]["label"] for d in docs] == ["truth", "dice"]
    assert all(len(d["dataset"]) == 2 and len(d["scenes"]) == 2 for d in docs)  # one scene of each dataset
    rows = [ln for ln in rep.markdown.splitlines() if ln.startswith("|")]
    assert rows and rep.markdown.index("truth") < rep.markdown.index("dice")
    assert [r["planner"] for r in rep.table.rows] == ["truth", "dice"] and rep.table.columns[0] == "planner"
    assert set(json.loads(json.dumps(rep.to_json()))["files"]) == {"results", "table", "table_json"}  # no plots
    assert (tmp_path / "eval" / "table.md").read_text() == rep.markdown
    assert json.loads((tmp_path / "eval" / "table.json").read_text()) == rep.table.to_json()
    truth = rep.results[0]  # the typed figures are the document's
    assert truth.planner["label"] == "truth" and truth.splits["all"].views == docs[0]["aggregate"]["all"]["views"] == 2
    assert truth.splits["all"].ap == docs[0]["aggregate"]["all"]["AP"] and truth.splits["all"].phys_ap is None
    named = run_evaluate(cfg, EvaluateInputs(datasets=(labelled_dataset,), planner=("random",), names=("dice",)),
                         tmp_path / "e3")  # a planner's own name: no table label recorded
    assert named.results[0].planner["name"] == "dice" and "label" not in named.results[0].planner
    with pytest.raises(Exception, match="--label"):
        run_evaluate(cfg, EvaluateInputs(datasets=(labelled_dataset,), planner=("oracle",), label=("a", "b")),
                     tmp_path / "e2")


@pytest.mark.slow
def test_a_tiny_demo_runs_every_stage_and_a_rerun_reuses_them(tmp_path):
    """The demo's composition end to end at the smallest sizes (built-in library, small camera): every
    planner in the table, the outputs written, and a rerun reusing the finished training run."""
    from dataset_helpers import tiny_scene_toml

    from simgrasp.stages.demo import DemoInputs, run_demo

    family = tmp_path / "tiny.toml"
    family.write_text(tiny_scene_toml(views=2))
    cfg = DemoConfig(train_scenes=1, test_scenes=1, n_objects=(2, 2), views=2, physics_budget=4, train_epochs=1,
                     losses=("baseline",), eval_views=(0,), top_k=1, clutter_rounds=1)
    lines: list[str] = []
    rep = run_demo(cfg, DemoInputs(family, progress=lines.append), tmp_path / "demo")
    for name in ("network/baseline", "analytic", "random", "oracle"):
        assert name in rep.table
    assert set(rep.timings) == {"scenes_s", "labels_s", "train_s", "evaluate_s", "total_s"}
    summary = tmp_path / "demo" / "runs" / "baseline_missing_0.5" / "summary.json"
    stamp = summary.stat().st_mtime_ns
    again = run_demo(cfg, DemoInputs(family, progress=lines.append), tmp_path / "demo")
    assert summary.stat().st_mtime_ns == stamp and again.table == rep.table
