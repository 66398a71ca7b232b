"""The demo (`simgrasp demo`) as a composition of stages: `run_scenes` (a training set of seen-object piles,
test sets of seen and novel ones) -> `run_labels` (analytic + physics labels of the training set) ->
`run_corrupt` (kappa1 = 0.5 of the labels missing, MCAR) -> `run_train` once per loss (the `cpu` network,
briefly, baseline and robust) -> `run_evaluate` (both networks and the analytic / random / oracle planners:
analytic AP and physics on the test scenes, clutter removal for each planner; the table, precision plot,
success-by-family plot and a render of executed grasps land in OUT/eval).

It ends with the results table (docs/results.md's layout), also as JSON (`DemoReport.table_json`). The
defaults take about 10 minutes on 2 CPU cores (docs/results.md: 9 min 47 s on a quiet machine from cold
caches). A rerun into the same OUT reuses what is finished: scenes and labels resume, finished training runs
are kept, an interrupted one continues from its checkpoint.
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from tyro.conf import Suppress, arg

from simgrasp.labels.config import LabelConfig
from simgrasp.losses.spec import loss_from_name
from simgrasp.stages.base import ParallelOptions, StageReport
from simgrasp.stages.corrupt import CorruptConfig, CorruptInputs, corruption_model, run_corrupt
from simgrasp.stages.evaluate import EvaluateConfig, EvaluateInputs, PlannerOptions, run_evaluate
from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels
from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes
from simgrasp.stages.train import LossName, TrainInputs, TrainStageConfig, run_train
from simgrasp.train.config import TrainConfig

Say = Callable[[str], None]


@dataclass(frozen=True)
class DemoInputs:
    """What the demo reads, and where it reports."""

    family: Path | None = None
    """scene family TOML of every scene (default: the repository's scenes/pile.toml)"""
    progress: Suppress[Say | None] = None
    """receives the progress lines; default: stderr"""


@dataclass(frozen=True)
class DemoConfig:
    """Sizes of the demo (defaults: about 10 minutes on 2 CPU cores, docs/results.md)."""

    train_scenes: int = 10
    """training scenes (seen-object piles)"""
    test_scenes: int = 2
    """test scenes per test split (seen, novel)"""
    n_objects: tuple[int, int] = (4, 5)
    """MIN MAX objects per scene"""
    views: int = 8
    """rendered views per scene (more training samples for the price of a render; labels are per scene)"""
    physics_budget: int = 40
    """physics-verified candidates per training scene"""
    score: Literal["hybrid", "physical", "analytic"] = "analytic"
    ("score labels trained on: with tens of trials a scene about 1 % of the label rows are verified, so "
     "physical scores leave the network almost no positive grasp to learn from (docs/results.md)")
    kappa: float = 0.5
    """fraction of missing labels (paper section 5.1)"""
    train_epochs: Annotated[int, arg(aliases=("--epochs",))] = 8
    """training epochs per loss (10 scenes x 8 views / batch 2 = 40 steps an epoch); also --epochs"""
    lr_schedule: Literal["late", "graspnet"] = "late"
    ("late: full lr until the last epoch, then x0.1; graspnet: graspnet-baseline's decays at the same "
     "fractions of the run (TrainConfig.scaled_to), which trained half of a short run at lr 1e-5..1e-6")
    dense_crop_epochs: int = 0
    ("the last N training epochs crop 64 points per seed (simgrasp train --dense-crop-epochs; not the "
     "demo's default: docs/results.md)")
    eval_views: tuple[int, ...] = (0, 1)
    """test views evaluated per scene (AP, physics)"""
    losses: tuple[LossName, ...] = ("baseline", "robust")
    """losses trained, one network each"""
    top_k: int = 5
    """physics: executed grasps per test view"""
    clutter_rounds: int = 1
    """clutter removal rounds per seed"""
    clutter_seeds: tuple[int, ...] = (0,)
    """clutter removal seeds"""
    seed: int = 0
    """seed of the scenes (test sets: seed + 1, seed + 2), labels, corruption, training and planners"""
    workers: int = 1
    """processes for scenes and labels"""

    def scenes_config(self, count: int, seed: int, split: str) -> ScenesConfig:
        return ScenesConfig(count=count, seed=seed, views=self.views, split=split, n_objects=self.n_objects,
                            ply=False, no_progress=True, parallel=ParallelOptions(workers=self.workers))

    def labels_config(self) -> LabelsConfig:
        return LabelsConfig(LabelConfig(physics_budget=self.physics_budget, label_seed=self.seed), no_progress=True,
                            parallel=ParallelOptions(workers=self.workers))

    def corrupt_config(self) -> CorruptConfig:
        return CorruptConfig(corruption_model("missing", kappa=self.kappa), seed=self.seed, score=self.score,
                             force=True)

    def evaluate_config(self) -> EvaluateConfig:
        return EvaluateConfig(mode="all", views=self.eval_views, top_k=self.top_k, rounds=self.clutter_rounds,
                              clutter_seeds=self.clutter_seeds, planner=PlannerOptions(seed=self.seed))

    def train_config(self, loss: str, resume: bool = False) -> TrainStageConfig:
        train = TrainConfig(loss=loss_from_name(loss), seed=self.seed, score=self.score, epochs=self.train_epochs,
                            lr_schedule=self.lr_schedule, bn_recalibrate_samples=8,
                            dense_crop_epochs=self.dense_crop_epochs)
        return TrainStageConfig(train, resume=resume, no_progress=True)


@dataclass(frozen=True)
class DemoReport(StageReport):
    """Where the outputs are, how long each stage took, and the results table."""

    out: str
    table: str = ""
    table_json: dict[str, Any] = field(default_factory=dict)
    files: Mapping[str, str] = field(default_factory=dict)
    timings: Mapping[str, float] = field(default_factory=dict)


class _EpochLines(logging.Handler):
    """Forwards the training loop's per-epoch log line to the demo's progress output."""

    def __init__(self, say: Say, prefix: str) -> None:
        super().__init__(logging.INFO)
        self.say, self.prefix = say, prefix

    def emit(self, record: logging.LogRecord) -> None:
        self.say(f"{self.prefix}{record.getMessage()}")


@contextmanager
def _epoch_lines(say: Say, prefix: str) -> Iterator[None]:
    logger = logging.getLogger("simgrasp.train.loop")
    handler, level, propagate = _EpochLines(say, prefix), logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False  # the line is said once, through the demo's progress output
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.propagate = propagate


def _data(cfg: DemoConfig, family: Path, out: Path, say: Say) -> tuple[Path, list[Path], str, dict[str, float]]:
    """Scenes (train, test_seen, test_novel), labels of the training set, its overlay."""
    t0 = time.perf_counter()
    sets = [("train", "seen", cfg.train_scenes, cfg.seed), ("test_seen", "seen", cfg.test_scenes, cfg.seed + 1),
            ("test_novel", "novel", cfg.test_scenes, cfg.seed + 2)]
    for name, split, count, seed in sets:
        say(f"scenes: {count} {split} piles of {cfg.n_objects[0]}-{cfg.n_objects[1]} objects -> {out / name}")
        rep = run_scenes(cfg.scenes_config(count, seed, split), ScenesInputs(family), out / name)
        say(f"scenes: {rep.scenes_accepted} accepted, {rep.scenes_failed} failed")
    timings = {"scenes_s": time.perf_counter() - t0}
    t0 = time.perf_counter()
    train_ds = out / "train"
    say(f"labels: analytic + physics (budget {cfg.physics_budget} trials/scene) on {cfg.train_scenes} scenes")
    run_labels(cfg.labels_config(), LabelsInputs(), train_ds)
    say("labels: done")
    timings["labels_s"] = time.perf_counter() - t0
    overlay = f"missing_{cfg.kappa:g}"
    c = run_corrupt(cfg.corrupt_config(), CorruptInputs(train_ds), train_ds / "corruptions" / overlay)
    say(f"corrupt: overlay {overlay} (achieved ratios {c.ratios})")
    return train_ds, [out / "test_seen", out / "test_novel"], overlay, timings


def _train(cfg: DemoConfig, train_ds: Path, overlay: str, out: Path, say: Say) -> list[tuple[str, Path]]:
    """One network per loss; a finished run (RUN/summary.json) is reused, an interrupted one continues."""
    runs = []
    for loss in cfg.losses:
        run_dir = out / "runs" / f"{loss}_{overlay}"
        say(f"train: cpu network, loss {loss}, {cfg.train_epochs} epochs (lr schedule {cfg.lr_schedule}) on {overlay}")
        if not (run_dir / "summary.json").is_file():
            with _epoch_lines(say, f"train {loss}: "):
                run_train(cfg.train_config(loss, resume=(run_dir / "checkpoint.pt").is_file()),
                          TrainInputs(train_ds, corruption=overlay), run_dir)
        say(f"train: {loss} done -> {run_dir}")
        runs.append((f"network/{loss}", run_dir))
    return runs


def run_demo(config: DemoConfig, inputs: DemoInputs, out: Path) -> DemoReport:
    """Run every stage of the demo into `out`; see the module docstring."""
    t_start = time.perf_counter()

    def say(msg: str) -> None:
        line = f"[demo {time.perf_counter() - t_start:6.0f} s] {msg}"
        (inputs.progress or (lambda m: print(m, file=sys.stderr, flush=True)))(line)

    from simgrasp.scenes.families import resolve_family

    family = resolve_family(inputs.family or "pile")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    train_ds, tests, overlay, timings = _data(config, family, out, say)
    t0 = time.perf_counter()
    runs = _train(config, train_ds, overlay, out, say)
    timings["train_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    names = [label for label, _ in runs] + ["analytic", "random", "oracle"]
    say(f"evaluate: {', '.join(names)} (analytic AP + physics top-{config.top_k} on {2 * config.test_scenes} test "
        f"scenes x {len(config.eval_views)} view(s), clutter {config.clutter_rounds} round(s) x "
        f"{len(config.clutter_seeds)} seed(s))")
    ev = run_evaluate(config.evaluate_config(),
                      EvaluateInputs(datasets=tuple(tests), planner=tuple(str(r) for _, r in runs) +
                                     ("analytic", "random", "oracle"), label=tuple(names)),
                      out / "eval")
    timings["evaluate_s"] = time.perf_counter() - t0
    files = dict(ev.files)
    try:
        from simgrasp.evaluate.demo import render_executed

        files["executed_grasps"] = str(render_executed(tests[0], [r.document for r in ev.results], list(ev.planners),
                                                       out / "eval" / "executed_grasps.png"))
    except Exception as exc:  # noqa: BLE001 -- a picture is not worth failing the demo for; say why
        say(f"render of executed grasps skipped: {exc}")
    timings["total_s"] = time.perf_counter() - t_start
    say(f"done in {timings['total_s']:.0f} s")
    return DemoReport(out=str(out), table=ev.markdown, table_json=ev.table.to_json(), files=files,
                      timings=timings)
