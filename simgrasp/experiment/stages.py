"""The experiment's calls into the other stages, as plain calls with frozen configs.

This module is the one place that knows the other stages' APIs; when one changes, only its adapter
here changes (docs/experiments.md lists which adapter serves which stage):

* `prepare_data`: the scenes stage (`simgrasp.sensing.stage.run_scenes`) and the labels stage
  (`simgrasp.labels.stage.run_labels`) for the generated dataset, or the checks of existing ones;
* `ensure_overlay`: `simgrasp.corrupt.corrupt_dataset`, one overlay per (corruption, seed), reused
  while its config, seed and parent labels are the same;
* `train_run`: `simgrasp.train.train` (resumed from its last epoch when a cell was interrupted);
* `evaluate_run`: `simgrasp.evaluate.runner.evaluate_planner` with the network planner;
* `cell_metrics`: the numbers of the tables, read from an evaluation document.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simgrasp.core.errors import ConfigError, DatasetError
from simgrasp.core.rng import derive_seed
from simgrasp.experiment.config import ExperimentConfig, network_planner, planner_options, replace_fields

log = logging.getLogger(__name__)

# Metric columns of the tables: (key in `cell_metrics`, header, percent scale applied).
AP_METRICS = (("AP", "AP"), ("AP_0.8", "AP0.8"), ("AP_0.4", "AP0.4"))
PHYSICS_METRICS = (("topk_success", "top-k success"), ("phys_AP", "phys AP"))


@dataclass(frozen=True)
class TestSet:
    """One test split: a scenes dataset, its hash, and how many scenes and views the tables average."""

    split: str
    path: str
    hash: str
    scenes: int
    library: str | None = None  # [dataset] library: where a moved dataset's custom library now lies


@dataclass(frozen=True)
class Data:
    """The clean training dataset and the test sets of an experiment."""

    train: str
    train_hash: str
    train_scenes: int
    tests: tuple[TestSet, ...]

    def to_json(self) -> dict[str, Any]:
        """Hashes and sizes only (no paths: results do not depend on where the data lives)."""
        return {
            "train": {"hash": self.train_hash, "scenes": self.train_scenes},
            "test": {t.split: {"hash": t.hash, "scenes": t.scenes} for t in self.tests},
        }


def _scenes_toml(spec: str, base_dir: Path) -> Path:
    p = Path(spec)
    if p.suffix == ".toml":
        p = p if p.is_absolute() else base_dir / p
        if not p.is_file():
            raise ConfigError(f"[dataset] scenes = {spec!r}: {p} does not exist")
        return p
    from simgrasp.scenes.families import resolve_family

    try:
        return resolve_family(spec)
    except ConfigError as exc:
        raise ConfigError(f"[dataset] scenes = {spec!r}: {exc}") from None


def scenes_config(cfg: ExperimentConfig, split: str, count: int, seed: int) -> Any:
    """The ScenesStageConfig of one generated split (the scene file plus the experiment's overrides)."""
    from simgrasp.sensing.stage import load_stage_config

    d = cfg.data
    base = load_stage_config(
        _scenes_toml(d.scenes, Path(cfg.base_dir)), count=count, seed=seed, views=d.views, library=d.library
    )
    scene = replace_fields(base.scene, {**dict(d.scene), "split": split}, "[dataset.scene]")
    camera = replace_fields(base.camera, dict(d.camera), "[dataset.camera]")
    return dataclasses.replace(base, scene=scene, camera=camera, ply=False)


def label_config(cfg: ExperimentConfig) -> Any:
    """The LabelConfig of the generated training set ([dataset.labels], [dataset.candidates])."""
    from simgrasp.labels.config import LabelConfig

    over = dict(cfg.data.labels)
    grid = str(over.pop("grid", "default"))
    base = LabelConfig.for_grid(grid, seed=cfg.data.seed)
    cand = replace_fields(base.candidates, dict(cfg.data.candidates), "[dataset.candidates]")
    return replace_fields(dataclasses.replace(base, candidates=cand), over, "[dataset.labels]")


def _generate(cfg: ExperimentConfig, out: Path, workers: int,
              say: Callable[[str], None]) -> tuple[Path, dict]:
    """The scenes and labels stages into OUT/data, on the experiment's backend and worker count."""
    from simgrasp.labels.stage import run_labels
    from simgrasp.sensing.stage import run_scenes

    d = cfg.data
    where = {"workers": workers, "progress": False, "backend": cfg.backend, "address": cfg.address}
    train = out / "train"
    say(f"data: {d.train_scenes} training scenes (seen objects) -> {train}")
    run_scenes(scenes_config(cfg, "seen", d.train_scenes, d.seed), train, **where)  # type: ignore[arg-type]  # stage options as one dict of mixed types
    meta = run_labels(train, label_config(cfg), **where)  # type: ignore[arg-type]  # stage options as one dict of mixed types
    if meta.get("scenes_failed"):
        say(f"data: {meta['scenes_failed']} training scene(s) failed to label: {meta.get('failed')}")
    tests = {}
    for k, split in enumerate(d.splits):
        root = out / f"test_{split}"
        say(f"data: {d.test_scenes} test scenes ({split} objects) -> {root}")
        run_scenes(scenes_config(cfg, split, d.test_scenes, derive_seed(d.seed, 1 + k)), root, **where)  # type: ignore[arg-type]  # stage options as one dict of mixed types
        tests[split] = root
    return train, tests


def prepare_data(
    cfg: ExperimentConfig, out: Path, workers: int = 1, say: Callable[[str], None] = lambda m: None
) -> Data:
    """Generate (or resume) the experiment's datasets under `out`, or check the existing ones; hash them."""
    from simgrasp.evaluate.runner import dataset_hash as scenes_hash
    from simgrasp.evaluate.runner import select_scenes
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.io.labels import labeled_scene_ids
    from simgrasp.train.checkpoint import dataset_hash

    d = cfg.data
    if d.generated:
        train, tests = _generate(cfg, out, workers, say)
    else:
        base = Path(cfg.base_dir)
        train = Path(d.train) if Path(d.train).is_absolute() else base / d.train  # type: ignore[arg-type, operator]  # out is set for experiments that write files (validated)
        tests = {s: (Path(p) if Path(p).is_absolute() else base / p) for s, p in d.test}
    for p in (train, *tests.values()):
        if not (p / "meta.json").is_file():
            raise DatasetError(
                f"{p} is not a scenes dataset (no meta.json); generate it with `simgrasp scenes` / "
                "`simgrasp generate`, or let the experiment generate its data"
            )
    ids = labeled_scene_ids(train)
    if not ids:
        raise DatasetError(f"{train} has no labelled scenes; run `simgrasp label {train}` first")
    off = sorted({s.split for _, s in select_scenes(SceneDataset(train), "all", None)} - {"seen"})
    if off:
        raise DatasetError(
            f"{train}: training scenes must be built from seen objects, found splits {off}; "
            "train on a dataset of seen-object scenes"
        )
    t_hash = dataset_hash(train)
    sets = []
    for split in d.splits:
        root = tests[split]
        if root.resolve() == train.resolve():
            raise ConfigError(
                f"[dataset.test] {split} = {root} is the training dataset; test on other scenes"
            )
        n = len(select_scenes(SceneDataset(root), split, cfg.evaluate.max_scenes))
        sets.append(TestSet(split, str(root), scenes_hash(root), n, d.library))
    return Data(str(train), t_hash, len(ids), tuple(sets))


def overlay_name(slug: str, seed: int, digest: str) -> str:
    return f"exp-{slug}-s{seed}-{digest[:10]}"


def ensure_overlay(
    train: str | Path, model: str, params: dict[str, Any], seed: int, score_source: str, name: str
) -> dict[str, Any]:
    """Overlay `name` of the training set (written unless an identical one exists); returns its record:
    config, seed, achieved ratios and the hash of its files."""
    from simgrasp.corrupt import corrupt_dataset
    from simgrasp.corrupt.dataset import CorruptionConfig
    from simgrasp.io.meta import config_to_dict
    from simgrasp.io.overlays import clean_labels_hash, list_overlays, read_overlay_meta
    from simgrasp.train.checkpoint import overlay_hash

    want = config_to_dict(CorruptionConfig(model=model, params=dict(params), score_source=score_source))
    parent, _ = clean_labels_hash(train)
    meta = read_overlay_meta(train, name) if name in list_overlays(train) else None
    if (
        meta is None
        or meta.get("config") != want
        or meta.get("seed") != seed
        or meta.get("parent_hash") != parent
    ):
        meta = corrupt_dataset(
            train, name, model, dict(params), seed=seed, score_source=score_source, overwrite=True
        )
    return {
        "name": name,
        "config": meta["config"],
        "seed": int(seed),
        "ratios": meta.get("ratios"),
        "hash": overlay_hash(train, name),
    }


def train_run(dataset: str | Path, config: Any, run_dir: Path) -> dict[str, Any]:
    """`simgrasp.train.train` into `run_dir`, continuing an interrupted run; returns its summary.json."""
    import json

    from simgrasp.train import train

    summary = run_dir / "summary.json"
    if not summary.is_file():
        train(dataset, config, run_dir, resume=(run_dir / "checkpoint.pt").is_file(), progress=False)
    return json.loads(summary.read_text())


# Arguments of the network planner that are not planning options: the checkpoint, the row name, where
# it runs, and the seed (set per cell).
def planner_record(planner: dict[str, Any]) -> dict[str, Any]:
    """Every option a cell's network planner plans with (defaults filled in) and its seed."""
    out = {**planner_options(), **planner}
    for k in ("threads", "device"):  # where it runs, not what it plans
        out.pop(k, None)
    return dict(sorted(out.items()))


def versions() -> dict[str, Any]:
    """The format versions a cell's numbers depend on (a bump by a stage recomputes every cell)."""
    from simgrasp import __version__
    from simgrasp.io.labels import LABELS_SCHEMA_VERSION
    from simgrasp.io.meta import SCHEMA_VERSION
    from simgrasp.io.overlays import OVERLAY_SCHEMA_VERSION

    return {
        "simgrasp": __version__,
        "labels": LABELS_SCHEMA_VERSION,
        "overlays": OVERLAY_SCHEMA_VERSION,
        "artifacts": SCHEMA_VERSION,
    }


def evaluate_run(
    run_dir: Path, test: TestSet, config: Any, planner: dict[str, Any], name: str
) -> dict[str, Any]:
    """The network of `run_dir` evaluated on one test split (`evaluate_planner`); the results document."""
    from simgrasp.evaluate.runner import evaluate_planner

    net = network_planner()[0](run_dir, name=name, **planner)
    ecfg = dataclasses.replace(config, split=test.split)
    return evaluate_planner(test.path, net, ecfg, library=test.library, progress=lambda m: log.debug(m)).document


def cell_metrics(doc: dict[str, Any], split: str) -> dict[str, Any]:
    """The tables' numbers for one split of an evaluation document (percent; None where undefined)."""
    agg = doc["aggregate"].get(split)
    if agg is None:
        raise DatasetError(f"evaluation of split {split!r} holds no scenes of that split")
    out: dict[str, Any] = {"scenes": int(agg["scenes"]), "views": int(agg["views"])}
    for key, _ in AP_METRICS:
        out[key] = agg.get(key)
    ph = agg.get("physics") or {}
    rate = ph.get("topk_success_rate")
    out["topk_success"] = None if rate is None else 100.0 * float(rate)
    out["phys_AP"] = ph.get("phys_AP")
    out["grasps_executed"] = ph.get("grasps_executed")
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in out.items()}
