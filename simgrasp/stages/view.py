"""The view stage: `run_view(config, inputs, out) -> ViewReport` logs one dataset scene to Rerun
(`simgrasp.view.view_scene`): its meshes, each camera's cloud with segmentation, labelled grasps coloured by
score or outcome, a planner's top-k and a trial's trajectory on the 'trial' timeline. `out` an .rrd file
(headless); None opens the viewer where a display is. Needs the `view` extra (rerun-sdk)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from tyro.conf import Positional

from simgrasp.core.errors import InputError
from simgrasp.stages.base import StageReport, int_list


@dataclass(frozen=True)
class ViewInputs:
    """What the view stage reads."""

    dataset: Positional[Path]
    """dataset directory"""
    library: Path | None = None
    """object library (default: the dataset's)"""


@dataclass(frozen=True)
class ViewConfig:
    """What is shown (`simgrasp.view.SceneViewConfig`)."""

    scene: int
    """scene id"""
    views: str | None = None
    """comma-separated camera views to show (default: all)"""
    labels: Literal["score", "outcome", "none"] = "score"
    """colour labelled grasps by mu (score) or by physics trial outcome; none: no labels"""
    score: Literal["analytic", "physical"] = "analytic"
    """mu source of --labels score"""
    max_grasps: int = 300
    """labelled grasps drawn"""
    planner: str | None = None
    """analytic | random | oracle | RUN_DIR: draw its top-k"""
    planner_view: int = 0
    """the camera view the planner sees"""
    top_k: int = 10
    """planner grasps drawn"""
    execute: bool = False
    """run the planner's top-k in MuJoCo, colour by outcome"""
    trial: int | None = None
    """index of a grasp shown (planner top-k, else labels): its trial on the 'trial' timeline"""

    def check(self) -> None:
        int_list(self.views, "--views")


@dataclass(frozen=True)
class ViewReport(StageReport):
    figures: dict[str, Any] = field(default_factory=dict)


def run_view(config: ViewConfig, inputs: ViewInputs, out: Path | None) -> ViewReport:
    """Log the scene to `out` (.rrd), or to a spawned viewer when `out` is None and a display is there."""
    try:
        import rerun  # noqa: F401
    except ImportError:
        raise InputError("simgrasp view needs rerun-sdk: pip install 'simgrasp[view]'") from None
    from simgrasp.view import SceneViewConfig, view_scene

    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if out is None and not display:
        raise InputError("no display here: pass --save FILE.rrd and open it with `rerun FILE.rrd` elsewhere")
    cfg = SceneViewConfig(scene=config.scene, views=int_list(config.views, "--views"), labels=config.labels,
                          score=config.score, max_grasps=config.max_grasps, planner=config.planner,
                          planner_view=config.planner_view, top_k=config.top_k, execute=config.execute,
                          trial=config.trial, library=str(inputs.library) if inputs.library else None)
    return ViewReport(figures=dict(view_scene(inputs.dataset, cfg, save=out, spawn=out is None)))
