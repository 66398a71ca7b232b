"""`simgrasp corrupt`: parses into `simgrasp.stages.corrupt` and prints its report as JSON.

    simgrasp corrupt DATASET --name NAME (--missing K1 | --noisy K2 --factor EPS | --model MODEL --param k=v ...)
                     [--seed S] [--score hybrid|physical|analytic] [--force]
    simgrasp corrupt --list-models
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
    and noisy (kappa2, epsilon) protocols, and more: see --list-models). The clean labels are never modified.
    """

    inputs: Annotated[CorruptInputs, OmitArgPrefixes] = field(default_factory=CorruptInputs)
    name: str | None = None
    """overlay name, e.g. missing-0.5 (a directory under DATASET/corruptions)"""
    config: Annotated[CorruptConfig, OmitArgPrefixes] = field(default_factory=CorruptConfig)
    force: bool = False
    """replace an existing overlay of the same name"""
    list_models: bool = False
    """list the models and their parameters, then exit"""
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)

    def check(self) -> None:
        """DATASET and NAME given, the model and its parameters valid: before any label is read."""
        from simgrasp.core.errors import InputError

        if self.list_models:
            return
        if self.inputs.dataset is None or self.name is None:
            raise InputError("corrupt: give DATASET and --name NAME (or --list-models)")
        self.config.check()


def _overlay(c: Any) -> Path | None:
    if c.inputs.dataset is None or not c.name:
        return None
    return Path(c.inputs.dataset) / "corruptions" / c.name


def _run(c: CorruptCommand) -> int:
    from simgrasp.stages.corrupt import model_usage, run_corrupt

    if c.list_models:
        print(model_usage())
        return 0
    assert c.name is not None  # CorruptCommand.check
    rep = run_corrupt(c.config, c.inputs, c.name, overwrite=c.force)
    doc = rep.to_json()
    ratios = doc.pop("ratios")
    time_s = doc.pop("time_s")
    print(json.dumps({**doc, **ratios, "time_s": time_s}, indent=2))
    return 0


COMMANDS = (Command("corrupt", CorruptCommand, _run, (Output(_overlay, "whole", "--name"),)),)
