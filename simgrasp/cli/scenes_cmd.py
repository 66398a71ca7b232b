"""`simgrasp scenes`: parses into `simgrasp.stages.scenes` and prints its report as JSON."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.scenes import ScenesConfig, ScenesInputs


@dataclass(frozen=True)
class ScenesCommand:
    """sample, settle and render cluttered scenes into a dataset directory (resumable)

    Sample scenes of a family (scenes/pile.toml, packed.toml, bin.toml), settle them in MuJoCo, render
    depth/segmentation views and point clouds, and write one atomic shard per scene. Rerun the same command
    to resume an interrupted run.
    """

    inputs: Annotated[ScenesInputs, OmitArgPrefixes]
    out: Path
    """dataset directory (created, or resumed)"""
    config: Annotated[ScenesConfig, OmitArgPrefixes]
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


def _run(c: ScenesCommand) -> int:
    from simgrasp.stages.scenes import run_scenes

    rep = run_scenes(c.config, c.inputs, c.out)
    keys = ("status", "scenes_accepted", "scenes_failed", "attempts_rejected", "rejected_reasons", "out")
    print(json.dumps({k: rep.to_json()[k] for k in keys}, indent=2))
    return 0 if rep.complete else 1


COMMANDS = (Command("scenes", ScenesCommand, _run, (Output(lambda c: c.out, "dir", "--out"),)),)
