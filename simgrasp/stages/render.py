"""The render stage: `run_render(config, inputs, out) -> RenderReport`, an RGB picture of a dataset scene,
optionally with grasps drawn as gripper outlines (`simgrasp.sensing.pictures.render_dataset_scene`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tyro.conf import Positional

from simgrasp.runtime.ranges import LIMITS, check_range
from simgrasp.stages.base import StageReport


@dataclass(frozen=True)
class RenderInputs:
    """What the render stage reads."""

    dataset: Positional[Path]
    """dataset directory written by `simgrasp scenes`"""
    grasps: Path | None = None
    """GraspGroup .npy (N, 17) to draw"""
    library: Path | None = None
    """object library (default: the dataset's)"""


@dataclass(frozen=True)
class RenderConfig:
    """Which scene, from where, how large."""

    scene: int
    """scene id"""
    view: int | None = None
    """dataset camera view index (default: free viewpoint)"""
    azimuth: float = -60.0
    """free viewpoint azimuth, degrees"""
    elevation: float = 50.0
    """free viewpoint elevation, degrees"""
    distance: float = 0.75
    """free viewpoint distance to the workspace centre, m"""
    size: tuple[int, int] = (960, 720)
    """image WIDTH HEIGHT for the free viewpoint"""
    top: int = 50
    """draw at most this many grasps (highest scores)"""

    def width_height(self) -> tuple[int, int]:
        w, h = self.size
        check_range("--size width", w, 1, LIMITS["pixels"], integer=True)
        check_range("--size height", h, 1, LIMITS["pixels"], integer=True)
        return w, h

    def check(self) -> None:
        self.width_height()
        check_range("--distance", self.distance, 0.0, 100.0, lo_open=True)
        check_range("--elevation", self.elevation, -90.0, 90.0)
        check_range("--azimuth", self.azimuth, -360.0, 360.0)
        check_range("--top", self.top, 0, 1_000_000, integer=True)


@dataclass(frozen=True)
class RenderReport(StageReport):
    path: str


def run_render(config: RenderConfig, inputs: RenderInputs, out: Path) -> RenderReport:
    """Render the scene into PNG file `out`."""
    from simgrasp.sensing.pictures import RenderRequest, render_dataset_scene

    w, h = config.width_height()
    req = RenderRequest(scene=config.scene, view=config.view, azimuth_deg=config.azimuth,
                        elevation_deg=config.elevation, distance=config.distance, width=w, height=h,
                        grasps=inputs.grasps, top=config.top, library=inputs.library)
    return RenderReport(path=str(render_dataset_scene(inputs.dataset, req, out)))
