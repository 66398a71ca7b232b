"""`simgrasp label` and `generate`: parse into `simgrasp.stages.labels` / `simgrasp.stages.generate` and
print their reports as JSON (`export`: cli/export_cmd.py; `stats`: cli/stats_cmd.py)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from tyro.conf import OmitArgPrefixes, Positional

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.generate import GenerateConfig
from simgrasp.stages.labels import LabelsConfig, LabelsInputs
from simgrasp.stages.scenes import ScenesInputs


@dataclass(frozen=True)
class LabelCommand:
    """add analytic and physics-verified grasp labels to a scenes dataset (resumable)

    Label every accepted scene: the analytic stage over the candidate grid, then MuJoCo trials of a
    stratified sample of the valid candidates. Rerun to resume.
    """

    dataset: Positional[Path]
    """dataset directory written by `simgrasp scenes`"""
    inputs: Annotated[LabelsInputs, OmitArgPrefixes] = field(default_factory=LabelsInputs)
    config: Annotated[LabelsConfig, OmitArgPrefixes] = field(default_factory=LabelsConfig)
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


@dataclass(frozen=True)
class GenerateCommand:
    """scenes then labels in one go (resumable)

    `simgrasp scenes` followed by `simgrasp label` on the same directory.
    """

    inputs: Annotated[ScenesInputs, OmitArgPrefixes]
    out: Path
    """dataset directory (created, or resumed)"""
    config: Annotated[GenerateConfig, OmitArgPrefixes]
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


def _print_labels(doc: dict[str, Any]) -> None:
    keys = ("status", "scenes", "scenes_labeled", "scenes_failed", "candidates", "valid", "verified",
            "physical_success", "trials", "failed", "timings_mean_s")
    print(json.dumps({k: doc[k] for k in keys}, indent=2))


def _label(c: LabelCommand) -> int:
    from simgrasp.stages.labels import run_labels

    rep = run_labels(c.config, c.inputs, c.dataset)
    _print_labels(rep.to_json())
    return 0 if rep.complete else 1


def _generate(c: GenerateCommand) -> int:
    from simgrasp.stages.generate import run_generate

    rep = run_generate(c.config, c.inputs, c.out)
    s = rep.scenes.to_json()
    print(json.dumps({k: s[k] for k in ("status", "scenes_accepted", "scenes_failed")} | {"stage": "scenes"}))
    _print_labels(rep.labels.to_json())
    return 0 if rep.scenes.complete and rep.labels.complete else 1


COMMANDS = (
    Command("label", LabelCommand, _label, (Output(lambda c: c.dataset, "dataset", "DATASET"),)),
    Command("generate", GenerateCommand, _generate, (Output(lambda c: c.out, "dir", "--out"),)),
)
