"""`ExperimentConfig`: what an experiment measures, read from its TOML file (frozen, validated).

Owns the experiment file format (docs/experiments.md). Sections:

* top level: `name`, `table` ("missing": rows κ1, the paper's Table I; "noisy": rows κ2 × ε, Table II);
* `[grid]`: `kappa` (κ1 or κ2 list), `factor` (ε list, noisy only), `seeds`, `methods` (names of
  `simgrasp.experiment.methods.METHODS`), `baseline` (the method every paired difference is taken
  against), `controls` (extra rows "MODEL:KAPPA" of another overlay model, e.g. "missing-object:0.7").
  The clean row (κ = 0, no overlay) is always part of the grid; the overlays corrupt the score
  the network learns (`[train] score`);
* `[methods.NAME]`: parameter overrides of a method's loss (recorded and printed with the method);
* `[dataset]`: generated (`scenes`, `seed`, `train_scenes`, `test_scenes`, `views`, `library`, and the
  override tables `[dataset.scene]`, `[dataset.camera]`, `[dataset.labels]`, `[dataset.candidates]`),
  or existing: `path` = a folder in the experiment's data layout (`train/`, `test_<split>/`: another
  run's OUT/data), or `train` = a labelled dataset of seen-object scenes and `[dataset.test]` = one
  scenes dataset per split;
* `[train]`: `TrainConfig` fields (`net`, `epochs`, `lr_schedule`, `batch_size`, `score`, ...) and
  `[train.net]`, NetConfig field overrides on top of `net` (tests use a tiny network);
* `[evaluate]`: `EvaluateConfig` settings (`modes`, `views`, `max_scenes`) with `[evaluate.ap]`,
  `[evaluate.physics]`, and `[evaluate.planner]` (the network planner's options);
* `[run]`: `workers`, `backend` (the command line's --workers overrides).

Unknown keys are errors that name the key and the known ones; lists become tuples.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simgrasp.core.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TABLES = ("missing", "noisy")
SPLITS = ("seen", "similar", "novel")
BACKENDS = ("process", "ray")
# Training settings the experiment sets per cell (the loss choice from the method, the seed, the overlay the
# cell's run reads), so a [train] table may not hold them.
CELL_TRAIN_FIELDS = ("loss", "loss_params", "noisy_delta", "seed", "corruption", "threads", "extra")


def _tupled(v: Any) -> Any:
    if isinstance(v, list):
        return tuple(_tupled(x) for x in v)
    return v


def replace_fields(base: Any, changes: Mapping[str, Any], where: str) -> Any:
    """`base` (a frozen dataclass) with `changes`; nested dataclass fields take tables; unknown keys fail."""
    names = {f.name: f for f in dataclasses.fields(base)}
    kw: dict[str, Any] = {}
    for k, v in changes.items():
        if k not in names:
            raise ConfigError(f"{where}: unknown field {k!r}; known fields: {', '.join(sorted(names))}")
        cur = getattr(base, k)
        if isinstance(v, Mapping) and dataclasses.is_dataclass(cur):
            kw[k] = replace_fields(cur, v, f"{where}.{k}")
        elif isinstance(v, Mapping) and cur is not None and dataclasses.is_dataclass(type(cur)):
            kw[k] = type(cur)(**v)
        else:
            kw[k] = _tupled(v)
    try:
        return dataclasses.replace(base, **kw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


@dataclass(frozen=True)
class DataSpec:
    """Where the clean dataset comes from: generated (scene family, counts, seed) or existing paths."""

    scenes: str = "pile"  # a scene family of simgrasp's scenes/ folder, or a path to a scene-family TOML
    seed: int = 0
    train_scenes: int = 10
    test_scenes: int = 2  # per split
    splits: tuple[str, ...] = SPLITS  # test splits
    views: int | None = None  # rendered views per scene (None: the scene file's)
    library: str | None = None  # object library (None: the built-in one)
    scene: tuple[tuple[str, Any], ...] = ()  # SceneConfig overrides (n_objects, ...)
    camera: tuple[tuple[str, Any], ...] = ()  # CameraConfig overrides
    labels: tuple[tuple[str, Any], ...] = ()  # LabelConfig overrides (physics_budget, grid, trials, ...)
    candidates: tuple[tuple[str, Any], ...] = ()  # CandidateConfig overrides (n_points, n_views, ...)
    path: str | None = None  # existing: a data folder in the experiment's layout (another run's OUT/data)
    train: str | None = None  # existing: a labelled dataset of seen-object scenes
    test: tuple[tuple[str, str], ...] = ()  # existing: (split, scenes dataset) pairs

    @property
    def generated(self) -> bool:
        return self.train is None and self.path is None

    def __post_init__(self) -> None:
        bad = [s for s in self.splits if s not in SPLITS]
        if bad or not self.splits:
            raise ConfigError(f"[dataset] splits = {list(self.splits)}: use a subset of {list(SPLITS)}")
        if self.path is not None:
            if self.train is not None or self.test:
                raise ConfigError(
                    "[dataset]: give either path (a folder with train/ and test_<split>/) or train "
                    "and [dataset.test], not both"
                )
            object.__setattr__(self, "train", str(Path(self.path) / "train"))
            object.__setattr__(
                self, "test", tuple((s, str(Path(self.path) / f"test_{s}")) for s in self.splits)
            )
        if self.train is None and self.test:
            raise ConfigError(
                "[dataset]: test datasets are given but no train dataset; give both, or neither to "
                "generate them"
            )
        if self.train is not None:
            if not self.test:
                raise ConfigError(
                    "[dataset]: train is given; add [dataset.test] with a scenes dataset per split "
                    "(seen = ..., similar = ..., novel = ...)"
                )
            bad = [s for s, _ in self.test if s not in SPLITS]
            if bad:
                raise ConfigError(f"[dataset.test]: unknown split {bad[0]!r}; use {', '.join(SPLITS)}")
            object.__setattr__(self, "splits", tuple(s for s in SPLITS if s in dict(self.test)))
        for k in ("train_scenes", "test_scenes"):
            if int(getattr(self, k)) < 1:
                raise ConfigError(f"[dataset] {k} = {getattr(self, k)}: use at least 1")
        if self.seed < 0:
            raise ConfigError(f"[dataset] seed = {self.seed}: use a seed >= 0")


@dataclass(frozen=True)
class GridSpec:
    """corruption × method × seed; the clean row (κ = 0) always included."""

    table: str = "missing"
    kappa: tuple[float, ...] = (0.5, 0.6, 0.7)
    factor: tuple[float, ...] = ()  # ε, noisy only
    seeds: tuple[int, ...] = (0, 1, 2)
    methods: tuple[str, ...] = ("baseline", "robust")
    baseline: str = "baseline"
    method_params: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()  # [methods.NAME] overrides
    controls: tuple[tuple[str, float], ...] = ()  # extra rows: (overlay model, κ), "missing-object:0.7" in TOML

    def __post_init__(self) -> None:
        from simgrasp.experiment.methods import get_method

        if self.table not in TABLES:
            raise ConfigError(f"table = {self.table!r}: use one of {', '.join(TABLES)}")
        if not self.kappa or any(not 0.0 < float(k) <= 1.0 for k in self.kappa):
            raise ConfigError(
                f"[grid] kappa = {list(self.kappa)}: give fractions in (0, 1] (the clean row is always added)"
            )
        if self.table == "noisy" and (
            not self.factor or any(not 0.0 <= float(e) <= 1.0 for e in self.factor)
        ):
            raise ConfigError(f"[grid] factor = {list(self.factor)}: table 'noisy' needs factors ε in [0, 1]")
        if self.table == "missing" and self.factor:
            raise ConfigError("[grid] factor is for table = 'noisy'; remove it for 'missing'")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds) or min(self.seeds) < 0:
            raise ConfigError(f"[grid] seeds = {list(self.seeds)}: give distinct seeds >= 0")
        if len(set(self.methods)) != len(self.methods) or not self.methods:
            raise ConfigError(f"[grid] methods = {list(self.methods)}: give distinct method names")
        for m in self.methods:
            get_method(m)
        if self.baseline not in self.methods:
            raise ConfigError(
                f"[grid] baseline = {self.baseline!r} must be one of the methods {list(self.methods)}"
            )
        from simgrasp.corrupt.models import MODELS

        for model, k in self.controls:
            if model not in MODELS or not 0.0 < float(k) <= 1.0:
                raise ConfigError(f"[grid] controls: {model}:{k:g}; give 'MODEL:KAPPA' with MODEL one of "
                                  f"{', '.join(sorted(MODELS))} and KAPPA in (0, 1]")
        unknown = [n for n, _ in self.method_params if n not in self.methods]
        if unknown:
            raise ConfigError(f"[methods.{unknown[0]}]: not a method of [grid] methods {list(self.methods)}")


@dataclass(frozen=True)
class ExperimentConfig:
    """One experiment: the grid, the data, and the training and evaluation every cell shares."""

    name: str
    grid: GridSpec
    data: DataSpec
    train: Any  # TrainConfig: the base every cell's config is made from (loss, seed, overlay set per cell)
    evaluate: Any  # EvaluateConfig
    planner: tuple[tuple[str, Any], ...] = ()  # network planner options (simgrasp.train.planner.NetworkPlanner)
    lr_schedule: str = "late"
    workers: int = 1
    backend: str = "process"
    address: str | None = None  # backend "ray": the cluster (None: a local Ray instance)
    source: str = ""  # the TOML file it was read from
    base_dir: str = "."  # relative dataset paths resolve against this
    extra: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ConfigError(f"[run] workers = {self.workers}: use at least 1")
        if self.backend not in BACKENDS:
            raise ConfigError(f"[run] backend = {self.backend!r}: use one of {', '.join(BACKENDS)}")


def _take(doc: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    v = doc.pop(key, {})
    if not isinstance(v, dict):
        raise ConfigError(f"{where}: [{key}] must be a table")
    return v


def _pairs(d: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted((k, _tupled(v)) for k, v in d.items()))


def _data_spec(doc: dict[str, Any], src: str) -> DataSpec:
    d = dict(doc)
    kw: dict[str, Any] = {}
    for table in ("scene", "camera", "labels", "candidates"):
        kw[table] = _pairs(_take(d, table, f"{src} [dataset]"))
    kw["test"] = tuple((k, str(v)) for k, v in _take(d, "test", f"{src} [dataset]").items())
    known = {f.name for f in dataclasses.fields(DataSpec)} - set(kw)
    bad = sorted(set(d) - known)
    if bad:
        raise ConfigError(
            f"{src}: unknown field 'dataset.{bad[0]}'; known fields: {', '.join(sorted(known))}"
        )
    kw.update({k: _tupled(v) for k, v in d.items()})
    return DataSpec(**kw)


def _control(text: Any, src: str) -> tuple[str, float]:
    """A control row "MODEL:KAPPA" (e.g. "missing-object:0.7") as (model, κ)."""
    model, sep, k = str(text).rpartition(":")
    try:
        kappa = float(k)
    except ValueError:
        sep = ""
    if not sep or not model:
        raise ConfigError(f"{src}: [grid] controls entry {text!r}; write 'MODEL:KAPPA', e.g. 'missing-object:0.7'")
    return model, kappa


def _grid_spec(table: str, doc: dict[str, Any], methods: dict[str, Any], src: str) -> GridSpec:
    known = {"kappa", "factor", "seeds", "methods", "baseline", "controls"}
    bad = sorted(set(doc) - known)
    if bad:
        raise ConfigError(f"{src}: unknown field 'grid.{bad[0]}'; known fields: {', '.join(sorted(known))}")
    kw = {k: _tupled(v) for k, v in doc.items()}
    for k in ("kappa", "factor"):
        if k in kw:
            kw[k] = tuple(float(x) for x in kw[k])
    if "controls" in kw:
        kw["controls"] = tuple(_control(c, src) for c in kw["controls"])
    mp = []
    for name, params in sorted(methods.items()):
        if not isinstance(params, dict):
            raise ConfigError(f"{src}: [methods.{name}] must be a table of loss parameters")
        mp.append((name, _pairs(params)))
    return GridSpec(table=table, method_params=tuple(mp), **kw)


def _train_config(doc: dict[str, Any], src: str) -> tuple[Any, str]:
    from simgrasp.model.config import get_config
    from simgrasp.train.config import LR_SCHEDULES, TrainConfig

    d = dict(doc)
    net_over = _take(d, "net", f"{src} [train]") if isinstance(d.get("net"), dict) else {}
    base_net = str(net_over.pop("base", "cpu")) if net_over else str(d.pop("net", "cpu"))
    schedule = str(d.pop("lr_schedule", "late"))
    if schedule not in LR_SCHEDULES:
        raise ConfigError(f"{src}: train.lr_schedule = {schedule!r}; use one of {', '.join(LR_SCHEDULES)}")
    fixed = sorted(set(d) & set(CELL_TRAIN_FIELDS))
    if fixed:
        raise ConfigError(
            f"{src}: train.{fixed[0]} is set per cell by the experiment (methods, seeds, overlays); remove it"
        )
    epochs = int(d.pop("epochs", 8))
    net: Any = None
    if net_over:
        net_over.setdefault(
            "name", f"{base_net}-custom"
        )  # tables name the network; a changed one is not `cpu`
        net = replace_fields(get_config(base_net), net_over, f"{src} [train.net]")
    # Built at the run's own epochs, so fields bounded by them (dense_crop_epochs) are checked against them.
    # No loader workers unless the file asks: the cells run side by side, and their keys record the count.
    names: dict[str, Any] = {"net": base_net, "lr_schedule": schedule}  # checked by TrainConfig
    base = TrainConfig(net_override=net, threads=1, epochs=epochs, loader_workers=0, **names)
    cfg = replace_fields(base, d, f"{src} [train]")
    return cfg.scaled_to(epochs, decay=schedule), schedule


_PLANNER_RUNTIME = frozenset({"self", "checkpoint", "path", "name", "threads", "device", "seed"})


def network_planner() -> tuple[Any, Any]:
    """(class to build, class whose signature holds the options): `simgrasp.train.planner.NetworkPlanner`."""
    from simgrasp.train.planner import NetworkPlanner

    return NetworkPlanner, NetworkPlanner


def planner_options() -> dict[str, Any]:
    """The network planner's options and their defaults ([evaluate.planner] may set these)."""
    import inspect

    sig = inspect.signature(network_planner()[1].__init__).parameters.values()
    return {
        p.name: p.default
        for p in sig
        if p.default is not inspect.Parameter.empty and p.name not in _PLANNER_RUNTIME
    }


def _eval_config(doc: dict[str, Any], src: str) -> tuple[Any, tuple[tuple[str, Any], ...]]:
    from simgrasp.evaluate.settings import EvaluateConfig, PlannerOptions

    d = dict(doc)
    planner = _take(d, "planner", f"{src} [evaluate]")
    known = sorted(planner_options())
    bad = sorted(set(planner) - set(known))
    if bad:
        raise ConfigError(f"{src}: unknown field 'evaluate.planner.{bad[0]}'; known: {', '.join(known)}")
    PlannerOptions.from_network_options(planner, f"{src}: evaluate.planner")  # what a cell plans with
    if "clutter" in d.get("modes", ()):
        raise ConfigError(
            f"{src}: evaluate.modes: clutter removal is not part of the experiment tables; use "
            "analytic and physics"
        )
    if "split" in d:
        raise ConfigError(f"{src}: evaluate.split is set per test dataset by the experiment; remove it")
    # the file's [evaluate.physics] / [evaluate.ap] tables and modes key are EvaluateConfig's flat fields;
    # clutter removal is not run, so its split stays the default's
    d.update({**d.pop("physics", {}), **d.pop("ap", {})})
    if "modes" in d:
        d["mode"] = "physics" if "physics" in d.pop("modes") else "analytic"
    base = EvaluateConfig(mode="physics", views=(0,), plots=False, clutter_split="seen")
    return replace_fields(base, d, f"{src} [evaluate]"), _pairs(planner)


def experiment_from_dict(
    doc: Mapping[str, Any], source: str = "experiment", base_dir: str | Path = "."
) -> ExperimentConfig:
    """An ExperimentConfig from the parsed TOML document (see the module docstring)."""
    d = dict(doc)
    src = source
    name = str(d.pop("name", Path(source).stem))
    table = str(d.pop("table", "missing"))
    grid = _grid_spec(table, _take(d, "grid", src), _take(d, "methods", src), src)
    data = _data_spec(_take(d, "dataset", src), src)
    train, schedule = _train_config(_take(d, "train", src), src)
    evaluate, planner = _eval_config(_take(d, "evaluate", src), src)
    run = _take(d, "run", src)
    bad = sorted(set(run) - {"workers", "backend", "address"})
    if bad:
        raise ConfigError(f"{src}: unknown field 'run.{bad[0]}'; known fields: address, backend, workers")
    if d:
        raise ConfigError(
            f"{src}: unknown key {min(d)!r}; known: name, table, [grid], [methods.NAME], "
            "[dataset], [train], [evaluate], [run]"
        )
    return ExperimentConfig(
        name=name,
        grid=grid,
        data=data,
        train=train,
        evaluate=evaluate,
        planner=planner,
        lr_schedule=schedule,
        workers=int(run.get("workers", 1)),
        backend=str(run.get("backend", "process")),
        address=run.get("address"),
        source=str(source),
        base_dir=str(Path(base_dir)),
    )


def load_experiment(path: str | Path, **overrides: Any) -> ExperimentConfig:
    """Read an experiment TOML file; `overrides` (workers, backend) replace its [run] values when not None."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"experiment config {p} does not exist; see experiments/*.toml for examples")
    try:
        doc = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc})") from None
    cfg = experiment_from_dict(doc, source=str(p), base_dir=p.resolve().parent)
    kw = {k: v for k, v in overrides.items() if v is not None}
    return dataclasses.replace(cfg, **kw) if kw else cfg
