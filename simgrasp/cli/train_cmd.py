"""`simgrasp train`: parses into `simgrasp.stages.train` and prints its report as JSON."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.train import TrainInputs, TrainStageConfig


@dataclass(frozen=True)
class TrainCommand:
    """train the GraspNet network on a labeled dataset (resumable)

    Train GraspNet-1Billion's baseline network (pure PyTorch) on DATASET's labels, or on the observed labels
    of a corruption overlay, with the baseline loss or a robust one. Writes RUN/checkpoint.pt after every
    epoch, RUN/metrics.csv, RUN/summary.json.
    """

    inputs: Annotated[TrainInputs, OmitArgPrefixes]
    out: Path
    """run directory (created; with --resume continued)"""
    config: Annotated[TrainStageConfig, OmitArgPrefixes] = field(default_factory=TrainStageConfig)
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


def _run(c: TrainCommand) -> int:
    from simgrasp.stages.train import run_train

    rep = run_train(c.config, c.inputs, c.out)
    doc = rep.to_json()
    doc.pop("time_s")
    print(json.dumps(doc, indent=2))
    return 0


COMMANDS = (Command("train", TrainCommand, _run, (Output(lambda c: c.out, "dir", "--out"),)),)
