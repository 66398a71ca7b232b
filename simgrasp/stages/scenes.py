"""The scenes stage: `run_scenes(config, inputs, out) -> ScenesReport` samples, settles and renders
scenes of a family into dataset directory `out` (`simgrasp.sensing.stage.run_scenes`; resumable)."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from tyro.conf import OmitArgPrefixes, arg

from simgrasp.stages.base import ParallelOptions, StageReport, elapsed


@dataclass(frozen=True)
class ScenesInputs:
    """What the scenes stage reads."""

    family: Annotated[Path, arg(aliases=("--config",))]
    """scene family TOML, e.g. scenes/pile.toml (also --config)"""
    library: Path | None = None
    """object library directory (default: built-in)"""


@dataclass(frozen=True)
class ScenesConfig:
    """How many scenes, their seed, and what overrides the family file."""

    count: int
    """number of scenes"""
    seed: int = 0
    """base seed; scene i uses derive_seed(seed, i)"""
    views: int | None = None
    """camera views per scene (default: the family's)"""
    split: str | None = None
    """object split of the scenes (default: the family's: seen, similar, novel ...)"""
    n_objects: tuple[int, int] | None = None
    """MIN MAX objects per scene (default: the family's)"""
    ply: bool | None = None
    """also write cloud_XX.ply per view (default: the family's [output] ply)"""
    no_progress: bool = False
    """no progress bar"""
    parallel: Annotated[ParallelOptions, OmitArgPrefixes] = field(default_factory=ParallelOptions)

    def stage_config(self, inputs: ScenesInputs) -> Any:
        """The `simgrasp.sensing.stage.ScenesStageConfig` of the family file with these overrides."""
        from simgrasp.sensing.stage import load_stage_config

        cfg = load_stage_config(inputs.family, count=self.count, seed=self.seed, views=self.views,
                                library=str(inputs.library.resolve()) if inputs.library else None)
        scene: dict[str, Any] = {k: v for k, v in (("split", self.split), ("n_objects", self.n_objects))
                                 if v is not None}
        if scene:
            cfg = dataclasses.replace(cfg, scene=dataclasses.replace(cfg.scene, **scene))
        return cfg if self.ply is None else dataclasses.replace(cfg, ply=self.ply)


@dataclass(frozen=True)
class ScenesReport(StageReport):
    """What the scenes dataset holds after the run."""

    status: str
    scenes_accepted: int
    scenes_failed: int
    attempts_rejected: int
    rejected_reasons: dict[str, Any]
    out: str
    time_s: float = 0.0

    @property
    def complete(self) -> bool:
        return self.status == "complete"


def run_scenes(config: ScenesConfig, inputs: ScenesInputs, out: Path) -> ScenesReport:
    """Write (or resume) the scenes dataset `out`."""
    t0 = time.perf_counter()
    from simgrasp.sensing.stage import run_scenes as write_scenes

    p = config.parallel
    meta = write_scenes(config.stage_config(inputs), out, workers=p.worker_count(), progress=not config.no_progress,
                        backend=p.backend, address=p.address)
    return ScenesReport(status=meta["status"], scenes_accepted=meta["scenes_accepted"],
                        scenes_failed=meta["scenes_failed"], attempts_rejected=meta["attempts_rejected"],
                        rejected_reasons=dict(meta["rejected_reasons"]), out=str(out), time_s=elapsed(t0))
