"""The experiment's data and numbers: the datasets it trains and tests on, what a cell's key records of
them, and the figures of the tables.

* `scene_family`, `label_config`: the library configs of the generated splits ([dataset] and its
  override tables), `generated_splits` their names, object splits, counts and seeds;
* `existing_splits`, `check_data`: the paths of given datasets, and the checks and hashes of either kind;
* `overlay_name`, `planner_record`, `versions`: what a cell's key holds besides the configs;
* `cell_metrics`: the numbers of the tables, read from an evaluation document.

Running the scenes, labels, corrupt, train and evaluate stages for the experiment is
`simgrasp.stages.experiment`'s.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simgrasp.core.errors import ConfigError, DatasetError
from simgrasp.core.rng import derive_seed
from simgrasp.experiment.config import ExperimentConfig, planner_options, replace_fields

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


def scene_family(cfg: ExperimentConfig, split: str) -> Any:
    """The SceneFamily of one generated split (the scene file plus the experiment's overrides)."""
    from simgrasp.sensing.scene_job import load_family

    d = cfg.data
    base = load_family(_scenes_toml(d.scenes, Path(cfg.base_dir)))
    if d.views is not None:
        base = dataclasses.replace(base, views=dataclasses.replace(base.views, count=int(d.views)))
    scene = replace_fields(base.scene, {**dict(d.scene), "split": split}, "[dataset.scene]")
    camera = replace_fields(base.camera, dict(d.camera), "[dataset.camera]")
    return dataclasses.replace(base, scene=scene, camera=camera, ply=False)


def label_config(cfg: ExperimentConfig) -> Any:
    """The LabelConfig of the generated training set ([dataset.labels], [dataset.candidates])."""
    from simgrasp.labels.config import LabelConfig

    over = dict(cfg.data.labels)
    grid = str(over.pop("grid", "default"))
    base = LabelConfig.for_grid(grid, label_seed=cfg.data.seed)
    cand = replace_fields(base.candidates, dict(cfg.data.candidates), "[dataset.candidates]")
    return replace_fields(dataclasses.replace(base, candidates=cand), over, "[dataset.labels]")


def generated_splits(cfg: ExperimentConfig) -> list[tuple[str, str, int, int]]:
    """(folder under OUT/data, object split, scene count, seed) of every dataset the experiment generates:
    the training set first, then one test set per split."""
    d = cfg.data
    out = [("train", "seen", d.train_scenes, d.seed)]
    out += [(f"test_{split}", split, d.test_scenes, derive_seed(d.seed, 1 + k)) for k, split in enumerate(d.splits)]
    return out


def existing_splits(cfg: ExperimentConfig) -> tuple[Path, dict[str, Path]]:
    """The training set and the test set of each split of an experiment on existing datasets."""
    d = cfg.data
    base = Path(cfg.base_dir)
    train = Path(d.train) if Path(d.train).is_absolute() else base / d.train  # type: ignore[arg-type, operator]  # out is set for experiments that write files (validated)
    return train, {s: (Path(p) if Path(p).is_absolute() else base / p) for s, p in d.test}


def check_data(cfg: ExperimentConfig, train: Path, tests: dict[str, Path]) -> Data:
    """The datasets checked (scenes datasets, a labelled training set of seen objects, test sets that are
    not the training set) and hashed."""
    from simgrasp.evaluate.runner import dataset_hash as scenes_hash
    from simgrasp.evaluate.runner import select_scenes
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.io.labels import labeled_scene_ids
    from simgrasp.train.checkpoint import dataset_hash

    d = cfg.data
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
