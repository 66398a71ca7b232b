"""The generate stage: scenes then labels on the same dataset directory (`run_scenes`, `run_labels`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from tyro.conf import OmitArgPrefixes

from simgrasp.stages.base import StageReport
from simgrasp.stages.labels import LabelsConfig, LabelsInputs, LabelsReport, run_labels, with_seed
from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, ScenesReport, run_scenes


@dataclass(frozen=True)
class GenerateConfig:
    """The scenes' settings and the labels' (one set of parallel options for both)."""

    count: int
    """number of scenes"""
    seed: int = 0
    """base seed of the scenes (and of the labels' sample)"""
    views: int | None = None
    """camera views per scene (default: the family's)"""
    labels: Annotated[LabelsConfig, OmitArgPrefixes] = field(default_factory=LabelsConfig)

    def scenes_config(self) -> ScenesConfig:
        return ScenesConfig(count=self.count, seed=self.seed, views=self.views, no_progress=self.labels.no_progress,
                            parallel=self.labels.parallel)

    def check(self) -> None:
        self.labels.check()


@dataclass(frozen=True)
class GenerateReport(StageReport):
    scenes: ScenesReport
    labels: LabelsReport


def run_generate(config: GenerateConfig, inputs: ScenesInputs, out: Path) -> GenerateReport:
    """Scenes into `out`, then labels of them (the library the scenes used)."""
    scenes = run_scenes(config.scenes_config(), inputs, out)
    labels = run_labels(with_seed(config.labels, config.seed), LabelsInputs(), out)
    return GenerateReport(scenes=scenes, labels=labels)
