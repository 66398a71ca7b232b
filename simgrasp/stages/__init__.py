"""Layer 7 (between the command line and the train / evaluate / view / experiment layer): one module per
stage, each `run_<stage>(config, inputs, out) -> <Stage>Report`.

`config` is the stage's frozen config dataclass (its fields are the command's flags, their docstrings its
`--help`, and the keys of its TOML config file), `inputs` the paths it reads, `out` where it writes, and
the report a frozen dataclass with the figures the command prints (`to_json()` for `--json`). The stages
wrap the package's own functions (`simgrasp.sensing.stage.run_scenes`, `simgrasp.labels.stage.run_labels`,
`simgrasp.corrupt.corrupt_dataset`, `simgrasp.train.train`, `simgrasp.evaluate.runner.evaluate_planner`,
...) and hold no logic of their own beyond turning a config into theirs; `simgrasp.stages.demo` is the demo
as a composition of stages.

Nothing heavy (torch, mujoco, open3d) is imported at module level of any stage: the command line imports
the config dataclasses to parse, and `simgrasp --help` stays fast.

Field docs that span lines are parenthesised strings rather than docstrings: tyro joins those into one
`--help` text, where it keeps the line breaks of an indented multi-line docstring.

Stages: scenes, labels, generate (scenes + labels), corrupt, train, evaluate, export, demo, and the thin
ones: trial, render, stats, view, experiment, assets.
"""
