"""The planner protocol and what a planner sees: one view's sensor data, nothing else.

An `Observation` carries the observed point cloud (world and camera frames) and the camera pose, plus
the view's identity (`scene_id`, `view`) so that per-view files (precomputed grasps) and per-view seeds
can be found. It carries no ground truth: no scene description, object poses, object library, labels,
segmentation or dataset path. A planner that needs the truth (the oracle, a ceiling for the metrics)
holds it itself (`simgrasp.evaluate.oracle`).

A `Planner` is anything with a `name` and `plan(observation) -> GraspSet` returning world-frame grasps
in the GraspGroup layout (docs/design.md §3), higher score = better.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.core.transforms import invert_T, transform_points

SENSOR_FIELDS = ("points_world", "T_world_camera", "points_camera")  # what a planner may plan from
IDENTITY_FIELDS = ("scene_id", "view")  # which view it is (file names, seeds), not what is in it


@dataclass(frozen=True, eq=False)
class Observation:
    """One view's sensor data.

    `points_world` (N, 3) is the observed cloud in the world frame (one view, or several fused);
    `points_camera` the same points in the frame of the camera `T_world_camera` (computed when not
    given). `scene_id` and `view` name the view (for planners that read per-view files and for per-view
    seeds); they say nothing about the scene's contents.
    """

    points_world: np.ndarray
    T_world_camera: np.ndarray
    points_camera: np.ndarray | None = None
    scene_id: int | None = None
    view: int | None = None

    def __post_init__(self) -> None:
        pw = np.asarray(self.points_world, dtype=np.float64).reshape(-1, 3)
        object.__setattr__(self, "points_world", pw)
        T = np.asarray(self.T_world_camera, dtype=np.float64)
        if T.shape != (4, 4):
            raise InputError(f"Observation.T_world_camera has shape {T.shape}, expected (4, 4)")
        object.__setattr__(self, "T_world_camera", T)
        if self.points_camera is None:
            object.__setattr__(self, "points_camera", transform_points(invert_T(T), pw))
        else:
            pc = np.asarray(self.points_camera, dtype=np.float64).reshape(-1, 3)
            if len(pc) != len(pw):
                raise InputError(f"Observation.points_camera has {len(pc)} points, points_world {len(pw)}")
            object.__setattr__(self, "points_camera", pc)

    @property
    def camera_position(self) -> np.ndarray:
        """The camera centre in the world frame."""
        return self.T_world_camera[:3, 3].copy()


@runtime_checkable
class Planner(Protocol):
    """The planner protocol: a name for the results and one method."""

    @property
    def name(self) -> str:
        """The planner's row name in results (read-only: frozen planners satisfy it)."""
        ...

    def plan(self, observation: Observation) -> GraspSet:
        """World-frame grasps (GraspGroup layout), higher score = better."""
        ...
