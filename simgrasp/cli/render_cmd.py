"""`simgrasp render`: parses into `simgrasp.stages.render` and prints the PNG written."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.render import RenderConfig, RenderInputs


@dataclass(frozen=True)
class RenderCommand:
    """render a dataset scene to PNG (optionally with grasps drawn)

    An RGB picture of a dataset scene from one of its cameras or a free viewpoint, optionally with grasps
    drawn as gripper outlines.
    """

    inputs: Annotated[RenderInputs, OmitArgPrefixes]
    out: Path
    """PNG file to write"""
    config: Annotated[RenderConfig, OmitArgPrefixes]
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


def _run(c: RenderCommand) -> int:
    from simgrasp.stages.render import run_render

    print(run_render(c.config, c.inputs, c.out).path)
    return 0


COMMANDS = (Command("render", RenderCommand, _run, (Output(lambda c: c.out, "file", "--out"),)),)
