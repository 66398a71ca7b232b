"""The train stage: `run_train(config, inputs, out) -> TrainReport` trains the GraspNet network on a
labeled dataset (optionally through a corruption overlay) into run directory `out` (`simgrasp.train.fit`;
resumable). The loss is a typed choice (`simgrasp.losses.spec`), one subcommand per loss. torch is
imported when the stage runs or its config is checked, never at import.

The fields carry tyro's markers (positional, subcommand names): metadata only, read by the command line."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

from tyro.conf import Positional, subcommand

from simgrasp.core.errors import InputError
from simgrasp.losses.spec import (
    Baseline,
    Fixmatch,
    Gce,
    Ls,
    Robust,
    RobustHard,
    RobustPaper,
    RobustTeacher,
    Sce,
)
from simgrasp.stages.base import StageReport, elapsed

if TYPE_CHECKING:
    from simgrasp.losses.spec import ResolvedLoss
    from simgrasp.train.config import TrainConfig

ScoreSource = Literal["hybrid", "physical", "analytic"]

# The loss as a subcommand per choice (`simgrasp train DATA --out RUN robust-paper --gamma 0.9`), named by
# each choice's `kind`; tests/unit/stages check that every loss of simgrasp.losses.LOSSES is here.
LossArg = (
    Annotated[Baseline, subcommand(Baseline.kind)] | Annotated[Robust, subcommand(Robust.kind)]
    | Annotated[RobustPaper, subcommand(RobustPaper.kind)] | Annotated[RobustHard, subcommand(RobustHard.kind)]
    | Annotated[RobustTeacher, subcommand(RobustTeacher.kind)] | Annotated[Fixmatch, subcommand(Fixmatch.kind)]
    | Annotated[Sce, subcommand(Sce.kind)] | Annotated[Gce, subcommand(Gce.kind)] | Annotated[Ls, subcommand(Ls.kind)]
)
# The loss names, for commands that pick losses by name (the demo); tests/unit/stages check it against
# LOSS_CHOICES and simgrasp.losses.LOSSES.
LossName = Literal["baseline", "robust", "robust-paper", "robust-hard", "robust-teacher", "fixmatch", "sce", "gce",
                   "ls"]


@dataclass(frozen=True)
class TrainInputs:
    """What the train stage reads."""

    dataset: Positional[Path]
    """labeled dataset directory (`simgrasp generate` / `simgrasp label`)"""
    corruption: str | None = None
    """train on overlay DATASET/corruptions/NAME (default: clean labels)"""


@dataclass(frozen=True)
class TrainStageConfig:
    """Settings of a training run (the fields of `simgrasp.train.TrainConfig` a user sets)."""

    loss: LossArg = field(default_factory=Baseline)
    ("the loss, a subcommand with its own flags (default baseline: cross entropy with missing labels "
     "masked; robust: the paper's L_m / L_n in the measured default variant, robust-hard)")
    net: Literal["cpu", "cpu-small", "graspnet"] = "cpu"
    """network configuration (cpu; cpu-small: 2048 points, docs/benchmarks.md; graspnet)"""
    epochs: int | None = None
    """epochs (default 18, graspnet-baseline's; lr decay steps scale with it, see --lr-schedule)"""
    lr_schedule: Literal["graspnet", "late"] = "graspnet"
    ("with --epochs: graspnet (default) keeps graspnet-baseline's decays at the same fractions of the run; "
     "late: the full lr until the last epoch, then x0.1 (demo-sized runs; TrainConfig.scaled_to)")
    batch_size: int = 2
    """samples per optimizer step"""
    lr: float = 1e-3
    """Adam learning rate"""
    seed: int = 0
    """seed of the weights, the point subsets and the augmentation"""
    score: ScoreSource | None = None
    ("score labels: hybrid (default: physical where verified, analytic elsewhere), physical (verified cells "
     "only) or analytic")
    supervision: Literal["graspnet", "best-angle", "all-cells"] | None = None
    ("cells the score/width/tolerance heads learn from (default best-angle: graspnet-baseline's graspable "
     "best-angle cells of object seeds plus a 0 score where nothing is graspable; graspnet: those cells only)")
    assign_radius: float = 0.01
    """label assignment radius, m"""
    augment: bool = True
    """flip / rotation augmentation (--no-augment: none)"""
    bn_recalibrate_samples: int = 16
    """BatchNorm statistics recomputed on this many samples after each epoch (0: off)"""
    threads: int | None = None
    """torch threads (default: $SIMGRASP_THREADS, else 1; simgrasp.train.compute)"""
    device: Literal["auto", "cpu", "cuda"] = "cpu"
    """where the network trains: cpu (default), cuda (bf16 mixed precision) or auto (cuda if torch sees one)"""
    loader_workers: int | None = None
    """processes building the next batches beside the training step (default 1; 0: none)"""
    dense_crop_epochs: int = 0
    ("the last N epochs crop each seed with --dense-crop-nsample points (the cheap sparse crop before; "
     "docs/benchmarks.md, \"Crop density\")")
    dense_crop_nsample: int = 64
    """points per seed crop in the dense epochs (graspnet-baseline: 64)"""
    point_subsets: int = 0
    ("K >= 1: each sample cycles over K fixed point subsets, so its neighbour plan is cached (default 0: a "
     "fresh subset every epoch)")
    resume: bool = False
    """continue RUN from its last completed epoch"""
    no_progress: bool = False
    """no progress bar"""

    def train_config(self, corruption: str | None = None) -> TrainConfig:
        """The `TrainConfig` of this run (its checks: loss name and parameters, ranges); imports torch."""
        from simgrasp.train.compute import DEFAULT_LOADER_WORKERS, choose_device, choose_threads
        from simgrasp.train.config import TrainConfig

        optional: dict[str, Any] = {k: v for k, v in (("score", self.score), ("supervision", self.supervision))
                                    if v is not None}
        loss = self.resolved_loss()
        cfg = TrainConfig(net=self.net, loss=loss.requested, loss_params=loss.params, noisy_delta=loss.delta,
                          batch_size=self.batch_size, lr=self.lr, seed=self.seed, corruption=corruption,
                          augment=self.augment, assign_radius=self.assign_radius, threads=choose_threads(self.threads),
                          loader_workers=DEFAULT_LOADER_WORKERS if self.loader_workers is None else self.loader_workers,
                          point_subsets=self.point_subsets, bn_recalibrate_samples=self.bn_recalibrate_samples,
                          device=choose_device(self.device), **optional)
        cfg = cfg if self.epochs is None else cfg.scaled_to(self.epochs, decay=self.lr_schedule)
        # Set after scaling, so that the check against the run's epochs sees the final count.
        return cfg.replace(dense_crop_epochs=self.dense_crop_epochs, dense_crop_nsample=self.dense_crop_nsample)

    def resolved_loss(self) -> ResolvedLoss:
        """The loss with every parameter (`LossChoice.resolve`); a ConfigError names a bad value."""
        from simgrasp.core.errors import ConfigError

        try:
            return self.loss.resolve()
        except InputError as exc:
            raise ConfigError(f"TrainConfig: {exc}") from None

    def check(self) -> None:
        """The loss and its parameters checked at once, without torch (`simgrasp.losses.spec`); the rest
        when the stage builds its TrainConfig, still before any data is read."""
        self.resolved_loss()


# A loss record's values: names, numbers, None where the loss lacks a field, and the parameter table.
LossRecordValue = str | float | None | Mapping[str, float | str]


@dataclass(frozen=True)
class TrainReport(StageReport):
    """What a training run did (RUN/summary.json has the rest)."""

    run: str
    epochs: int
    steps: int
    loss: Mapping[str, LossRecordValue]
    """the run's loss record (RUN/config.json's loss_record: name, variant, every parameter)"""
    score: str
    supervision: str
    supervised_score_rows: Mapping[str, float]
    final_loss: float | None
    objectness_acc: float | None
    time_s: float = field(default=0.0, compare=False)


def run_train(config: TrainStageConfig, inputs: TrainInputs, out: Path) -> TrainReport:
    """Train into run directory `out` (`config.resume`: continue it from its last completed epoch)."""
    t0 = time.perf_counter()
    cfg = config.train_config(inputs.corruption)
    from simgrasp.train import fit

    result = fit(inputs.dataset, cfg, out, resume=config.resume, progress=not config.no_progress)
    last = result.last or {}
    return TrainReport(run=result.run, epochs=result.epochs, steps=result.steps,
                       loss=dict(cfg.loss_record), score=cfg.score, supervision=cfg.supervision,
                       supervised_score_rows={k: v for k, v in last.items() if k.startswith("sup_")},
                       final_loss=last.get("loss"), objectness_acc=last.get("objectness_acc"), time_s=elapsed(t0))
