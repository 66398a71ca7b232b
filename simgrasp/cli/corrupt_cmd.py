"""`simgrasp corrupt`: parses into `simgrasp.stages.corrupt` and prints its report as JSON.

    simgrasp corrupt DATASET --name NAME MODEL [--MODEL-PARAMETER V ...] [--seed S]
                     [--score hybrid|physical|analytic] [--force]

MODEL is a subcommand per registered corruption model (`missing --kappa 0.5`, `noisy --kappa 0.3
--factor 0.5`, ...); `simgrasp corrupt --help` lists them, `simgrasp corrupt DATA --name N MODEL --help`
their parameters.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.corrupt import CorruptConfig, CorruptInputs


@dataclass(frozen=True)
class CorruptCommand:
    """write a corruption overlay (missing / noisy labels) of a labelled dataset

    Write DATASET/corruptions/NAME: observed labels under a corruption model (the paper's missing (kappa1)
    and noisy (kappa2, epsilon) protocols, and more: one subcommand per model). The clean labels are never
    modified.
    """

    inputs: Annotated[CorruptInputs, OmitArgPrefixes]
    name: str
    """overlay name, e.g. missing-0.5 (a directory under DATASET/corruptions)"""
    config: Annotated[CorruptConfig, OmitArgPrefixes]
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)

    def check(self) -> None:
        """The model and its parameters valid: before any label is read."""
        self.config.check()


def _overlay(c: Any) -> Path | None:
    if c.inputs.dataset is None or not c.name:
        return None
    return Path(c.inputs.dataset) / "corruptions" / c.name


def _run(c: CorruptCommand) -> int:
    from simgrasp.stages.corrupt import run_corrupt

    rep = run_corrupt(c.config, c.inputs, Path(c.inputs.dataset) / "corruptions" / c.name)
    doc = rep.to_json()
    ratios = doc.pop("ratios")
    time_s = doc.pop("time_s")
    print(json.dumps({**doc, **ratios, "time_s": time_s}, indent=2))
    return 0


COMMANDS = (Command("corrupt", CorruptCommand, _run, (Output(_overlay, "whole", "--name"),)),)
