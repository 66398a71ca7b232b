"""The train stage: `run_train(config, inputs, out) -> TrainReport` trains the GraspNet network on a
labeled dataset (optionally through a corruption overlay) into run directory `out` (`simgrasp.train.fit`;
resumable). The settings are one `simgrasp.train.config.TrainConfig` (its loss a typed choice, one
subcommand per loss); the stage adds only how it runs (resume, progress). torch is imported when the
stage runs, never at import or when its config is made and checked.

The fields carry tyro's markers (positional, argument prefixes): metadata only, read by the command line."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

from tyro.conf import OmitArgPrefixes, Positional

from simgrasp.stages.base import StageReport, elapsed
from simgrasp.train.config import TrainConfig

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
    """A training run: its settings (`TrainConfig`, checked when made) and how the stage runs it."""

    train: Annotated[TrainConfig, OmitArgPrefixes] = field(default_factory=TrainConfig)
    resume: bool = False
    """continue RUN from its last completed epoch"""
    no_progress: bool = False
    """no progress bar"""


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
    cfg = config.train
    from simgrasp.train.loop import fit

    result = fit(inputs.dataset, cfg, out, corruption=inputs.corruption, resume=config.resume,
                 progress=not config.no_progress)
    last = result.last or {}
    return TrainReport(run=result.run, epochs=result.epochs, steps=result.steps,
                       loss=dict(cfg.loss_record), score=cfg.score, supervision=cfg.supervision,
                       supervised_score_rows={k: v for k, v in last.items() if k.startswith("sup_")},
                       final_loss=last.get("loss"), objectness_acc=last.get("objectness_acc"), time_s=elapsed(t0))
