"""The experiment stage: `run_experiment(config, inputs, out) -> ExperimentReport` runs (or resumes) the
grid of an experiment file (experiments/*.toml; docs/experiments.md): corruption x method x seed, and its
tables, as a composition of the other stages.

`config` is the experiment file's `simgrasp.experiment.ExperimentConfig` (`ExperimentRunOptions.load`
reads one with the command line's overrides). The orchestration lives here: the grid and its worker pool
(`grid`), one cell's training and evaluation (`cell_run`) and the one adapter per stage it runs
(`compose`); the file format, methods, cell keys, aggregation and statistics are `simgrasp.experiment`'s.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from tyro.conf import Suppress

from simgrasp.stages.experiment.grid import ExperimentReport, run_grid

if TYPE_CHECKING:
    from simgrasp.experiment.config import ExperimentConfig


@dataclass(frozen=True)
class ExperimentInputs:
    """Where the experiment reports while it runs (its data is named by its config)."""

    progress: Suppress[Callable[[str], None] | None] = None
    """receives the progress lines ("cells done / total", ETA); default: stderr"""


@dataclass(frozen=True)
class ExperimentRunOptions:
    """Where the cells run (the file's [run] values unless given)."""

    workers: int | None = None
    """cells run at once (default: the file's [run] workers)"""
    backend: Literal["process", "ray"] | None = None
    """where cells and the data phase run: local processes (default) or Ray tasks (docs/scale-out.md)"""
    address: str | None = None
    """with --backend ray: the cluster (default: a local instance)"""
    device: Literal["auto", "cpu", "cuda"] | None = None
    """where the cells train (default: the file's [train] device, else cpu; cuda: bf16 mixed precision)"""

    def load(self, path: Path) -> ExperimentConfig:
        """The experiment file `path` with these options in place of its own."""
        import dataclasses

        from simgrasp.experiment import load_experiment

        cfg = load_experiment(path, workers=self.workers, backend=self.backend, address=self.address)
        if self.device is not None:
            cfg = dataclasses.replace(cfg, train=cfg.train.replace(device=self.device))
        return cfg


def run_experiment(config: ExperimentConfig, inputs: ExperimentInputs, out: Path) -> ExperimentReport:
    """Run (or resume) experiment `config` into `out` (see `simgrasp.stages.experiment.grid`)."""
    say = inputs.progress or (lambda m: print(f"[experiment] {m}", file=sys.stderr, flush=True))
    return run_grid(config, Path(out), say)


__all__ = ["ExperimentInputs", "ExperimentReport", "ExperimentRunOptions", "method_lines", "run_experiment"]


def method_lines() -> list[str]:
    """The methods and their resolved parameters (`simgrasp experiment --list-methods`)."""
    from simgrasp.experiment import METHODS, resolve_method
    from simgrasp.experiment.methods import describe_params

    return [f"{name:15s} [{m.table}] {describe_params(resolve_method(name))}\n{'':15s} {m.summary}"
            for name, m in METHODS.items()]
