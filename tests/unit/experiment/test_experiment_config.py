"""Experiment files and methods: every method resolves to its full loss record; the shipped configs load;
bad files fail with a message naming the key."""

from pathlib import Path

import pytest

from simgrasp.core.errors import ConfigError
from simgrasp.experiment import METHODS, experiment_from_dict, load_experiment, resolve_method
from simgrasp.experiment.cells import corruptions
from simgrasp.experiment.methods import target_of, train_fields

ROOT = Path(__file__).resolve().parents[3]


def test_every_method_resolves_and_builds_a_train_config():
    from simgrasp.train.config import TrainConfig

    for name in METHODS:
        rec = resolve_method(name)
        assert rec["method"] == name and isinstance(rec["params"], dict)
        TrainConfig(**train_fields(rec))  # the registry and TrainConfig accept it
    paper = resolve_method("robust-paper")
    assert target_of(paper) == "paper" and {"gamma", "xi", "lambda1", "lambda2"} <= set(paper["params"])
    assert target_of(resolve_method("robust-hard")) == "hard" and target_of(resolve_method("sce")) is None
    noisy = resolve_method("robust-noisy")
    assert noisy["noisy_delta"] == 0.9 and noisy["params"]["alpha1"] == 1.0
    assert resolve_method("sce")["params"].keys() >= {"alpha", "beta"}
    assert resolve_method("robust", {"gamma": 0.8})["params"]["gamma"] == 0.8
    with pytest.raises(ConfigError, match="no parameter 'q'"):
        resolve_method("robust", {"q": 0.7})


def test_shipped_configs_load_with_the_papers_grids():
    t1 = load_experiment(ROOT / "experiments" / "table1.toml")
    assert t1.grid.table == "missing" and t1.grid.kappa == (0.5, 0.6, 0.7)
    assert t1.train.net_config.name == "graspnet"
    assert [c.slug for c in corruptions("missing", t1.grid.kappa, ())] == [
        "clean",
        "missing-0.5",
        "missing-0.6",
        "missing-0.7",
    ]
    t2 = load_experiment(ROOT / "experiments" / "table2.toml")
    rows = corruptions("noisy", t2.grid.kappa, t2.grid.factor)
    assert [r.slug for r in rows] == [
        "clean",
        "noisy-0.5x0.5",
        "noisy-0.5x0.6",
        "noisy-0.6x0.5",
        "noisy-0.6x0.6",
    ]
    for name in ("table1_cpu", "table2_cpu"):
        cpu = load_experiment(ROOT / "experiments" / f"{name}.toml")
        assert len(cpu.grid.seeds) >= 3 and cpu.train.net_config.name == "cpu"
        assert cpu.grid.baseline == "baseline"


def test_every_shipped_experiment_loads_and_the_recipe_file_trains_the_recipe():
    for path in sorted((ROOT / "experiments").glob("*.toml")):
        load_experiment(path)
    cfg = load_experiment(ROOT / "experiments" / "label_efficiency_recipe.toml")
    t = cfg.train
    steps = t.epochs * len(t.scene_ids) * len(t.views) // t.batch_size
    assert steps >= 4000 and t.dense_crop_epochs == 9 and t.lr_schedule == "late"
    assert (t.label_view_fraction, t.far_seeds) == (0.0, "nearest")
    assert len(cfg.evaluate.views) >= 4 and cfg.evaluate.max_scenes >= 16


def test_train_fields_bounded_by_epochs_are_checked_against_the_experiments_epochs():
    doc = {"grid": {"kappa": [0.5]}, "train": {"epochs": 20, "dense_crop_epochs": 19}}
    cfg = experiment_from_dict(doc, source="x.toml").train
    assert (cfg.epochs, cfg.dense_crop_epochs, cfg.decay_steps) == (20, 19, (19,))
    assert cfg.net_at(0).crop_nsample == cfg.net_config.crop_nsample and cfg.net_at(1).crop_nsample == 64
    with pytest.raises(ConfigError, match="dense_crop_epochs=5 must lie in \\[0, epochs=4\\]"):
        experiment_from_dict({"grid": {"kappa": [0.5]}, "train": {"epochs": 4, "dense_crop_epochs": 5}},
                             source="x.toml")


@pytest.mark.parametrize(
    "doc, match",
    [
        ({"table": "both"}, "table = 'both'"),
        ({"grid": {"kappa": [0.5], "seed": [0]}}, "unknown field 'grid.seed'"),
        (
            {"grid": {"kappa": [0.5], "methods": ["robust"], "baseline": "baseline"}},
            "baseline = 'baseline' must be",
        ),
        ({"grid": {"kappa": [0.5], "methods": ["baseline", "nope"]}}, "unknown method 'nope'"),
        ({"table": "noisy", "grid": {"kappa": [0.5]}}, "needs factors"),
        ({"grid": {"kappa": [0.5]}, "train": {"loss": "robust"}}, "train.loss is set per cell"),
        ({"grid": {"kappa": [0.5]}, "train": {"epoch": 3}}, "unknown field 'epoch'"),
        ({"grid": {"kappa": [0.5]}, "dataset": {"train": "x"}}, "add \\[dataset.test\\]"),
        ({"grid": {"kappa": [0.5]}, "evaluate": {"modes": ["clutter"]}}, "clutter removal is not part"),
        ({"grid": {"kappa": [0.5]}, "methods": {"sce": {"alpha": 0.2}}}, "not a method of"),
    ],
)
def test_bad_files_name_the_key(doc, match):
    with pytest.raises(ConfigError, match=match):
        experiment_from_dict(doc, source="x.toml")


def test_cli_lists_methods_and_names_missing_arguments(capsys):
    from simgrasp.cli import main

    assert main(["experiment", "--list-methods"]) == 0
    out = capsys.readouterr().out
    assert "robust-paper" in out and "gamma=0.95" in out and "noisy_delta=0.9" in out
    assert (
        main(["experiment", str(ROOT / "experiments" / "table1_cpu.toml")]) == 2
    )  # no --out: one-line error
    assert "give CONFIG.toml and --out DIR" in capsys.readouterr().err


def test_an_existing_data_folder_expands_to_train_and_test_sets():
    cfg = experiment_from_dict(
        {"grid": {"kappa": [0.5]}, "dataset": {"path": "runs/t1/data", "splits": ["seen", "novel"]}}
    )
    assert not cfg.data.generated and cfg.data.train == "runs/t1/data/train"
    assert cfg.data.test == (("seen", "runs/t1/data/test_seen"), ("novel", "runs/t1/data/test_novel"))
    with pytest.raises(ConfigError, match="not both"):
        experiment_from_dict({"grid": {"kappa": [0.5]}, "dataset": {"path": "x", "train": "y"}})


def test_control_rows_come_after_the_kappa_rows_and_bad_ones_name_the_fix():
    doc = {"name": "x", "grid": {"kappa": [0.5], "seeds": [0], "methods": ["baseline"],
                                 "controls": ["missing-object:0.7"]}}
    cfg = experiment_from_dict(doc)
    assert cfg.grid.controls == (("missing-object", 0.7),)
    rows = corruptions("missing", cfg.grid.kappa, (), cfg.grid.controls)
    assert [(r.slug, r.model, r.params) for r in rows] == [
        ("clean", None, {}), ("missing-0.5", "missing", {"kappa": 0.5}),
        ("missing-object-0.7", "missing-object", {"kappa": 0.7})]
    with pytest.raises(ConfigError, match="MODEL:KAPPA"):
        experiment_from_dict({**doc, "grid": {**doc["grid"], "controls": ["missing-object"]}})
    with pytest.raises(ConfigError, match="MODEL:KAPPA"):
        experiment_from_dict({**doc, "grid": {**doc["grid"], "controls": ["no-such-model:0.5"]}})
