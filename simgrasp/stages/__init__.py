"""Layer 7 (between the command line and the train / evaluate / view / experiment layer): one module per
stage, each `run_<stage>(config, inputs, out) -> <Stage>Report`.

`config` is the stage's frozen config dataclass (its fields are the command's flags, their docstrings its
`--help`, and the keys of its TOML config file), `inputs` the paths it reads, `out` where it writes, and
the report a frozen dataclass with the figures the command prints (`to_json()` for `--json`). The stages
own their orchestration (`scenes`, `labels`: resume, locks, the parallel map over scenes, the meta files)
or call the package's own mechanism (`simgrasp.corrupt.dataset.write_overlay`, `simgrasp.train.fit`,
`simgrasp.evaluate.runner.evaluate_planner`, ...); `simgrasp.stages.demo` and `simgrasp.stages.experiment`
are compositions of stages.

Nothing heavy (torch, mujoco, open3d) is imported at module level of any stage: the command line imports
the config dataclasses to parse, and `simgrasp --help` stays fast.

Field docs that span lines are parenthesised strings rather than docstrings: tyro joins those into one
`--help` text, where it keeps the line breaks of an indented multi-line docstring.

Stages: scenes, labels, generate (scenes + labels), corrupt, train, evaluate, export, demo, and the thin
ones: trial, render, stats, view, experiment, assets.
"""

from simgrasp.stages.demo import run_demo
from simgrasp.stages.experiment import run_experiment
from simgrasp.stages.train import run_train

__all__ = ["run_demo", "run_experiment", "run_train"]
