"""The experiment stage: `run_experiment(config, inputs, out) -> ExperimentStageReport` runs (or
resumes) the grid of an experiment file (experiments/*.toml): corruption x method x seed and its tables
(`simgrasp.experiment.run_experiment`; docs/experiments.md)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from tyro.conf import Positional

from simgrasp.stages.base import StageReport


@dataclass(frozen=True)
class ExperimentInputs:
    """What the experiment stage reads."""

    experiment: Positional[Path | None] = None
    """experiment TOML file, e.g. experiments/table1_cpu.toml"""


@dataclass(frozen=True)
class ExperimentStageConfig:
    """Where the cells run (the file's [run] values unless given)."""

    workers: int | None = None
    """cells run at once (default: the file's [run] workers)"""
    backend: Literal["process", "ray"] | None = None
    """where cells and the data phase run: local processes (default) or Ray tasks (docs/scale-out.md)"""
    address: str | None = None
    """with --backend ray: the cluster (default: a local instance)"""
    device: Literal["auto", "cpu", "cuda"] | None = None
    """where the cells train (default: the file's [train] device, else cpu; cuda: bf16 mixed precision)"""


@dataclass(frozen=True)
class ExperimentStageReport(StageReport):
    done: int
    total: int
    reused: int
    failed: dict[str, str] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)


def run_experiment(config: ExperimentStageConfig, inputs: ExperimentInputs, out: Path) -> ExperimentStageReport:
    """Run (or resume) the experiment file of `inputs` into `out`."""
    from simgrasp.core.errors import InputError
    from simgrasp.experiment import load_experiment
    from simgrasp.experiment import run_experiment as run_grid

    if inputs.experiment is None:
        raise InputError("experiment: give CONFIG.toml and --out DIR (or --list-methods)")
    cfg = load_experiment(inputs.experiment, workers=config.workers, backend=config.backend, address=config.address)
    if config.device is not None:
        import dataclasses

        cfg = dataclasses.replace(cfg, train=cfg.train.replace(device=config.device))
    rep = run_grid(cfg, out)
    return ExperimentStageReport(done=rep.done, total=rep.total, reused=rep.reused,
                                 failed={str(k): str(v) for k, v in rep.failed.items()},
                                 files={str(k): str(v) for k, v in rep.files.items()})


def method_lines() -> list[str]:
    """The methods and their resolved parameters (`simgrasp experiment --list-methods`)."""
    from simgrasp.experiment import METHODS, resolve_method
    from simgrasp.experiment.methods import describe_params

    return [f"{name:15s} [{m.table}] {describe_params(resolve_method(name))}\n{'':15s} {m.summary}"
            for name, m in METHODS.items()]
