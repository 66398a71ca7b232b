"""The view stage: `run_view(config, inputs, out) -> ViewReport` logs one dataset scene to Rerun
(`simgrasp.view.view_scene`): its meshes, each camera's cloud with segmentation, labelled grasps coloured by
score or outcome, a planner's top-k and a trial's trajectory on the 'trial' timeline. `out` an .rrd file
(headless); None opens the viewer where a display is. Needs the `view` extra (rerun-sdk)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from tyro.conf import Positional

from simgrasp.core.errors import InputError
from simgrasp.stages.base import StageReport
from simgrasp.view.scene import ViewConfig

__all__ = ["ViewConfig", "ViewInputs", "ViewReport", "run_view"]


@dataclass(frozen=True)
class ViewInputs:
    """What the view stage reads."""

    dataset: Positional[Path]
    """dataset directory"""
    library: Path | None = None
    """object library (default: the dataset's)"""


@dataclass(frozen=True)
class ViewReport(StageReport):
    """What the recording holds: the scene's bodies, the labelled and planned grasps drawn, the planned
    grasps' trial outcomes and reasons (--execute), and the trial shown (frames, simulated seconds)."""

    scene: int
    save: str | None
    bodies: int
    labels: int | None = None
    planned: int | None = None
    outcomes: tuple[str, ...] | None = None
    reasons: tuple[str, ...] | None = None
    trial_frames: int | None = None
    trial_seconds: float | None = None


def run_view(config: ViewConfig, inputs: ViewInputs, out: Path | None) -> ViewReport:
    """Log the scene to `out` (.rrd), or to a spawned viewer when `out` is None and a display is there."""
    try:
        import rerun  # noqa: F401
    except ImportError:
        raise InputError("simgrasp view needs rerun-sdk: pip install 'simgrasp[view]'") from None
    from simgrasp.view import view_scene

    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if out is None and not display:
        raise InputError("no display here: pass --save FILE.rrd and open it with `rerun FILE.rrd` elsewhere")
    r = view_scene(inputs.dataset, config, save=out, spawn=out is None, library=inputs.library)
    trial = r.get("trial") or {}
    return ViewReport(scene=int(r["scene"]), save=r["save"], bodies=int(r["bodies"]), labels=r.get("labels"),
                      planned=r.get("planned"),
                      outcomes=None if "outcomes" not in r else tuple(r["outcomes"]),
                      reasons=None if "reasons" not in r else tuple(r["reasons"]),
                      trial_frames=trial.get("frames"), trial_seconds=trial.get("seconds"))
