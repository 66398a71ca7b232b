"""`simgrasp view`: parses into `simgrasp.stages.view` and prints its report as JSON."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.view import ViewConfig, ViewInputs


@dataclass(frozen=True)
class ViewCommand:
    """look at a scene in Rerun: meshes, clouds, labelled grasps, planner top-k, trials

    Log one scene of a dataset to Rerun (pip install 'simgrasp[view]'): its meshes, each camera's cloud with
    segmentation, labelled grasps coloured by score or outcome, a planner's top-k and a trial's trajectory on
    the 'trial' timeline. --save writes an .rrd (open it with `rerun FILE.rrd`); without it the viewer opens
    when a display is there.
    """

    inputs: Annotated[ViewInputs, OmitArgPrefixes]
    config: Annotated[ViewConfig, OmitArgPrefixes]
    save: Path | None = None
    """write the recording to this .rrd file (headless)"""
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


def _run(c: ViewCommand) -> int:
    from simgrasp.stages.view import run_view

    rep = run_view(c.config, c.inputs, c.save).to_json()
    print(json.dumps({k: v for k, v in rep.items() if v is not None}))
    return 0


COMMANDS = (Command("view", ViewCommand, _run, (Output(lambda c: c.save, "file", "--save"),)),)
