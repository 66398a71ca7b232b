"""The one collision rule on a GraspSet (`simgrasp.gripper.collision`, exact python-fcl): what the AP
evaluator, the oracle and the tests call to judge a planner's grasps one at a time.

Each grasp is judged with its own width and depth against the scene's objects, the table and the
family's static walls; `graze` is the rule's tolerance (only tests that measure how deep a sampled
test's miss is change it).
"""

from __future__ import annotations

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.grasp import GraspSet
from simgrasp.gripper.collision import GRAZE, SceneSolids
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.scenes.spec import SceneSpec

DEFAULT_GEOMETRY = GripperGeometry()


def fcl_gripper_collision(grasps: GraspSet, spec: SceneSpec, library: Library,
                          geometry: GripperGeometry = DEFAULT_GEOMETRY, approach_distance: float = 0.05,
                          graze: float = GRAZE, solids: SceneSolids | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(collides, collides_path) per grasp by the one collision rule (`solids`: the scene's, reused)."""
    if solids is None or solids.graze != graze:
        solids = SceneSolids.from_library(spec, library, geometry, graze)
    w = geometry.clip_width(grasps.width)
    return solids.collide(grasps.rotation, grasps.translation, w, grasps.depth, approach_distance)
