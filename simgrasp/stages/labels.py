"""The labels stage: `run_labels(config, inputs, out) -> LabelsReport` adds analytic and physics-verified
grasp labels to every accepted scene of dataset `out` (`simgrasp.labels.stage.run_labels`; resumable,
parallel): the analytic stage over the candidate grid, then MuJoCo trials of a stratified sample."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from tyro.conf import OmitArgPrefixes

from simgrasp.core.errors import InputError
from simgrasp.runtime.ranges import LIMITS, check_range
from simgrasp.stages.base import ParallelOptions, StageReport, elapsed


@dataclass(frozen=True)
class LabelsInputs:
    """What the labels stage reads besides the dataset it labels."""

    library: Path | None = None
    """object library (default: the dataset's)"""


@dataclass(frozen=True)
class LabelsConfig:
    """The label config (`simgrasp.labels.config.LabelConfig`) and how the run goes."""

    physics_budget: str = "300"
    """physics-verified candidates per scene (stratified sample; 'all' or 0 for none)"""
    grid: Literal["default", "graspnet"] = "default"
    """candidate grid: the small default or GraspNet-1Billion's full 300 x 12 x 4 grid"""
    trials: Literal["fast", "reference", "fastest"] = "fast"
    """trial protocol preset (TrialConfig.fast() keeps reference outcomes)"""
    label_seed: int | None = None
    """base seed of the physics sample (default: the scenes' --seed, or 0)"""
    threads: int | None = None
    """trial threads per worker (default: cores / workers)"""
    overwrite: bool = False
    """replace labels made with another label config"""
    no_progress: bool = False
    """no progress bar"""
    parallel: Annotated[ParallelOptions, OmitArgPrefixes] = field(default_factory=ParallelOptions)

    def budget(self) -> int | None:
        b = str(self.physics_budget).lower()
        try:
            return None if b == "all" else int(b)
        except ValueError:
            raise InputError(f"--physics-budget {self.physics_budget!r}: "
                             "use a count (0: no physics) or 'all'") from None

    def label_config(self, seed: int = 0) -> Any:
        """The `LabelConfig` (seed: the scenes' seed when --label-seed is not given)."""
        from simgrasp.labels.config import LabelConfig

        budget = self.budget()
        return LabelConfig.for_grid(self.grid, trials=self.trials, physics_budget=budget,
                                    seed=self.label_seed if self.label_seed is not None else seed,
                                    sampling="all" if budget is None else "stratified")

    def check(self) -> None:
        check_range("--threads", self.threads, 1, LIMITS["threads"], integer=True)
        check_range("--physics-budget", self.budget(), 0, 1_000_000, integer=True)


@dataclass(frozen=True)
class LabelsReport(StageReport):
    """labels_meta.json's headline figures."""

    status: str
    scenes: int | None
    scenes_labeled: int | None
    scenes_failed: int | None
    candidates: int | None
    valid: int | None
    verified: int | None
    physical_success: Any
    trials: Any
    failed: dict[str, Any]
    timings_mean_s: Any
    time_s: float = 0.0

    @property
    def complete(self) -> bool:
        return self.status == "complete"


def run_labels(config: LabelsConfig, inputs: LabelsInputs, out: Path, *, seed: int = 0,
               label_config: Any = None) -> LabelsReport:
    """Label (or resume labelling) dataset `out` (written in place). `label_config`: a ready
    `LabelConfig` instead of `config.label_config(seed)` (the demo's)."""
    t0 = time.perf_counter()
    from simgrasp.labels.stage import run_labels as write_labels

    p = config.parallel
    meta = write_labels(out, label_config if label_config is not None else config.label_config(seed),
                        workers=p.worker_count(), threads=config.threads,  # type: ignore[arg-type]  # run_labels resolves workers=None (its default rule)
                        library=inputs.library, overwrite=config.overwrite, progress=not config.no_progress,
                        backend=p.backend, address=p.address)
    keys = ("scenes", "scenes_labeled", "scenes_failed", "candidates", "valid", "verified", "physical_success",
            "trials")
    return LabelsReport(status=meta.get("status", ""), **{k: meta.get(k) for k in keys},
                        failed=meta.get("failed", {}), timings_mean_s=meta.get("run", {}).get("timings_mean_s"),
                        time_s=elapsed(t0))
