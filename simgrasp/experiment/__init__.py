"""Layer 6: experiments, the paper's Tables I and II re-measured with seeds, intervals and physics.

`load_experiment(TOML)` reads an experiment (`config`); `run_experiment(config, out, workers)` runs its
grid of corruption × method × seed (`runner`), one resumable cell per directory (`cells`), through
the other stages as plain calls (`stages`), and writes the aggregate (`aggregate`, `plots`) with
Student-t intervals and paired differences (`stats`). Methods are named loss configurations in one
table (`methods.METHODS`).

Imports nothing heavy at module level: torch, mujoco and matplotlib load inside the functions that
need them, so the command line starts fast.
"""

from simgrasp.experiment.config import ExperimentConfig, experiment_from_dict, load_experiment
from simgrasp.experiment.methods import METHODS, Method, get_method, resolve_method
from simgrasp.experiment.runner import ExperimentReport, run_experiment
from simgrasp.experiment.stats import Interval, Paired, paired_difference, t_interval, t_quantile

__all__ = [
    "METHODS",
    "ExperimentConfig",
    "ExperimentReport",
    "Interval",
    "Method",
    "Paired",
    "experiment_from_dict",
    "get_method",
    "load_experiment",
    "paired_difference",
    "resolve_method",
    "run_experiment",
    "t_interval",
    "t_quantile",
]
