"""The experiment's one adapter per stage: how it runs the scenes, labels, corrupt, train and evaluate
stages with the settings of its file. When a stage's API changes, only its adapter here changes
(docs/experiments.md lists which adapter serves which stage).

* `scenes`, `labels`: the generated datasets (`generate_data`), on the experiment's backend and workers;
* `corrupt`: one overlay per (corruption, seed), reused while its config, seed and parent labels are the
  same (`ensure_overlay`);
* `train`: a cell's training run, continued from its last epoch when a cell was interrupted;
* `evaluate`: a cell's network on one test split with the network planner.

Every stage goes through `simgrasp.stages` (`write_family_scenes`: the scenes stage on a loaded family
with the [dataset.scene] / [dataset.camera] overrides; `run_labels`; `run_corrupt`; `run_train` with the
cell's `TrainConfig`, which carries a custom network too; `run_evaluate` with the cell's `EvaluateConfig`,
whose `PlannerOptions` carry [evaluate.planner], the cell's seed and one thread per worker).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

from simgrasp.experiment.config import ExperimentConfig
from simgrasp.stages.base import ParallelOptions

log = logging.getLogger(__name__)


def scenes(family: Any, count: int, seed: int, library: Path | None, out: Path, parallel: ParallelOptions) -> None:
    """Write (or resume) the scenes dataset `out` of a loaded `SceneFamily` (the experiment's overrides applied)."""
    from simgrasp.stages.scenes import ScenesConfig, write_family_scenes

    write_family_scenes(family, ScenesConfig(count=count, seed=seed, no_progress=True, parallel=parallel), library, out)


def labels(label_config: Any, out: Path, parallel: ParallelOptions) -> Any:
    """Label (or resume labelling) dataset `out` with a ready `LabelConfig`; the `LabelsReport`."""
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels

    return run_labels(LabelsConfig(label_config, no_progress=True, parallel=parallel), LabelsInputs(), out)


def corrupt(train: Path, name: str, model: str, params: dict[str, Any], seed: int, score: str) -> None:
    """Write overlay `name` of `train` (replacing one of that name)."""
    from simgrasp.stages.corrupt import CorruptInputs, run_corrupt

    run_corrupt(_corrupt_config(model, params, seed, score), CorruptInputs(train), train / "corruptions" / name)


def _corrupt_config(model: str, params: dict[str, Any], seed: int, score: str) -> Any:
    """The `CorruptConfig` of a corruption named in the experiment file (force: replace an overlay of that name)."""
    from simgrasp.corrupt.dataset import CorruptConfig
    from simgrasp.corrupt.models import corruption_model

    return CorruptConfig(corruption_model(model, **params), seed=seed, score=cast(Any, score), force=True)


def train(dataset: str | Path, config: Any, corruption: str | None, run_dir: Path) -> dict[str, Any]:
    """Train a `TrainConfig` on `dataset` (overlay `corruption`) into `run_dir` through the train stage,
    continuing an interrupted run; returns its summary.json."""
    from simgrasp.stages.train import TrainInputs, TrainStageConfig, run_train

    summary = run_dir / "summary.json"
    if not summary.is_file():
        stage = TrainStageConfig(train=config, resume=(run_dir / "checkpoint.pt").is_file(), no_progress=True)
        run_train(stage, TrainInputs(Path(dataset), corruption), run_dir)
    return cast(dict[str, Any], json.loads(summary.read_text()))


def evaluate(run_dir: Path, test: Any, config: Any, planner: dict[str, Any], name: str) -> dict[str, Any]:
    """The network of `run_dir`, named `name`, evaluated on one test split (a `TestSet`) with an
    `EvaluateConfig` and the cell's network planner options (`planner`: [evaluate.planner], its seed and
    threads); the results document."""
    import dataclasses
    import tempfile

    from simgrasp.evaluate.settings import PlannerOptions
    from simgrasp.stages.evaluate import EvaluateInputs, run_evaluate

    cfg = dataclasses.replace(config, split=test.split, planner=PlannerOptions.from_network_options(planner),
                              no_progress=True)
    inputs = EvaluateInputs((Path(test.path),), (str(run_dir),), names=(name,),
                            library=None if test.library is None else Path(test.library))
    # A cell keeps its results document (with its key) as eval_<split>.json; the stage's results.json and
    # tables of one planner on one split are not part of it.
    with tempfile.TemporaryDirectory(prefix="simgrasp-cell-eval-") as out:
        report = run_evaluate(cfg, inputs, Path(out))
    return report.results[0].document


def generate_data(cfg: ExperimentConfig, out: Path, parallel: ParallelOptions,
                  say: Callable[[str], None]) -> tuple[Path, dict[str, Path]]:
    """The scenes and labels stages into `out` (OUT/data): the training set, labelled, and the test sets."""
    from simgrasp.experiment.data import generated_splits, label_config, scene_family

    lib = Path(cfg.data.library) if cfg.data.library is not None else None
    (name, split, count, seed), *test_sets = generated_splits(cfg)
    train_ds = out / name
    say(f"data: {count} training scenes (seen objects) -> {train_ds}")
    scenes(scene_family(cfg, split), count, seed, lib, train_ds, parallel)
    rep = labels(label_config(cfg), train_ds, parallel)
    if rep.scenes_failed:
        say(f"data: {rep.scenes_failed} training scene(s) failed to label: {dict(rep.failed)}")
    tests = {}
    for name, split, count, seed in test_sets:
        root = out / name
        say(f"data: {count} test scenes ({split} objects) -> {root}")
        scenes(scene_family(cfg, split), count, seed, lib, root, parallel)
        tests[split] = root
    return train_ds, tests


def ensure_overlay(train: str | Path, model: str, params: dict[str, Any], seed: int, score_source: str,
                   name: str) -> dict[str, Any]:
    """Overlay `name` of the training set (written unless an identical one exists); returns its record:
    config, seed, achieved ratios and the hash of its files."""
    from simgrasp.io.overlays import clean_labels_hash, list_overlays, read_overlay_meta
    from simgrasp.train.checkpoint import overlay_hash

    want = _corrupt_config(model, params, seed, score_source).record()
    parent, _ = clean_labels_hash(train)
    meta = read_overlay_meta(train, name) if name in list_overlays(train) else None
    if (
        meta is None
        or meta.get("config") != want
        or meta.get("seed") != seed
        or meta.get("parent_hash") != parent
    ):
        corrupt(Path(train), name, model, params, seed, score_source)
        meta = read_overlay_meta(train, name)
    return {
        "name": name,
        "config": meta["config"],
        "seed": int(seed),
        "ratios": meta.get("ratios"),
        "hash": overlay_hash(train, name),
    }
