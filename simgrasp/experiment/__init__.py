"""Experiments: the paper's Tables I and II re-measured with seeds, intervals and physics.

`load_experiment(TOML)` reads an experiment (`config`): a grid of corruption × method × seed, one
resumable cell per directory, keyed by the hash of its inputs (`cells`), on datasets checked and hashed
(`data`); the aggregate (`aggregate`, `plots`) has Student-t intervals and paired differences (`stats`).
Methods are named loss configurations in one table (`methods.METHODS`). Running the grid, which composes
the scenes, labels, corrupt, train and evaluate stages, is `simgrasp.stages.run_experiment`.

Imports nothing heavy at module level: torch, mujoco and matplotlib load inside the functions that
need them, so the command line starts fast.
"""

from simgrasp.experiment.config import ExperimentConfig, experiment_from_dict, load_experiment
from simgrasp.experiment.methods import METHODS, Method, get_method, resolve_method
from simgrasp.experiment.stats import Interval, Paired, paired_difference, t_interval, t_quantile

__all__ = [
    "METHODS",
    "ExperimentConfig",
    "Interval",
    "Method",
    "Paired",
    "experiment_from_dict",
    "get_method",
    "load_experiment",
    "paired_difference",
    "resolve_method",
    "t_interval",
    "t_quantile",
]
