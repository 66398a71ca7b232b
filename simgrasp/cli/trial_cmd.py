"""`simgrasp trial`: parses into `simgrasp.stages.trial` and prints one line per grasp, then the files."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.trial import GraspTrialsConfig, TrialInputs, TrialOutputs


@dataclass(frozen=True)
class TrialCommand:
    """execute grasps physically in a dataset scene (MuJoCo grasp trials)

    Run the grasps of a GraspGroup file as MuJoCo trials in a dataset scene: one line per grasp (outcome,
    reason, lift, slip); --out writes the results, --png-strip / --video pictures of one trial exactly as it
    ran, with the same config and levers.
    """

    inputs: Annotated[TrialInputs, OmitArgPrefixes]
    config: Annotated[GraspTrialsConfig, OmitArgPrefixes]
    outputs: Annotated[TrialOutputs, OmitArgPrefixes] = field(default_factory=TrialOutputs)
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


def _run(c: TrialCommand) -> int:
    from simgrasp.stages.trial import run_trial

    rep = run_trial(c.config, c.inputs, c.outputs)
    print("\n".join(rep.lines + rep.files))
    return 0


COMMANDS = (Command("trial", TrialCommand, _run, (
    Output(lambda c: c.outputs.out, "file", "--out"), Output(lambda c: c.outputs.png_strip, "file", "--png-strip"),
    Output(lambda c: c.outputs.video, "file", "--video"))),)
