"""`simgrasp evaluate`: parses into `simgrasp.stages.evaluate`; prints the files written and the results
table (docs/results.md's layout; `--json`: as JSON). Heavy modules load inside the stage, never at import."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.evaluate import EvaluateConfig, EvaluateInputs


@dataclass(frozen=True)
class EvaluateCommand:
    """evaluate a grasp planner in simulation: analytic AP, physics success, clutter removal

    Evaluate a planner (a `simgrasp train` RUN_DIR or checkpoint, analytic, random, oracle, or grasps:FOLDER of
    GraspGroup .npy files named scene_XXXXX/VVVV.npy) on a dataset's scenes. Writes EVAL/results.json (per
    scene and aggregated, config, seeds, planner with its checkpoint hash, dataset hash), EVAL/table.md,
    EVAL/table.json and PNG plots, and ends by printing the table.
    """

    inputs: Annotated[EvaluateInputs, OmitArgPrefixes]
    out: Path
    """output directory EVAL"""
    config: Annotated[EvaluateConfig, OmitArgPrefixes] = field(default_factory=EvaluateConfig)
    json: bool = False
    """print the results table as JSON instead of markdown"""
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


def _run(c: EvaluateCommand) -> int:
    from simgrasp.stages.evaluate import run_evaluate

    rep = run_evaluate(c.config, c.inputs, c.out)
    if c.json:
        print(json.dumps({**rep.table.to_json(), "files": dict(rep.files)}, indent=1))
        return 0
    for k, v in rep.files.items():
        print(f"{k}: {v}")
    print()
    print(rep.markdown, end="")
    return 0


COMMANDS = (Command("evaluate", EvaluateCommand, _run, (Output(lambda c: c.out, "dir", "--out"),)),)
