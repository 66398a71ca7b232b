"""The parallel-jaw gripper's geometry: one definition for MuJoCo, python-fcl and the analytic model.

Frames (docs/design.md §3, GraspNet convention):

* grasp frame: x = approach, y = closing direction, z = finger height; origin at the grasp point `t`.
  The fingertips lie at x = +depth, so the fingers reach `depth` past the grasp point.
* tip frame (the MuJoCo gripper body frame, `T_world_tip`): the grasp frame shifted by +depth along x,
  so the fingertips lie at x = 0 whatever the depth: `T_grasp_tip = translate(depth, 0, 0)`.

In the grasp frame, with opening `w` (distance between the inner faces of the fingers):

* right finger (+y): x in [depth - finger_length, depth], y in [w/2, w/2 + finger_thickness],
  z in [-finger_height/2, finger_height/2]; the left finger (-y) mirrors it;
* palm: x in [depth - finger_length - palm_depth, depth - finger_length], y in +-palm_width/2,
  z in +-palm_height/2 (the hand body the fingers slide on).

graspnetAPI's collision model hard-codes fingers spanning x in (-0.02, depth) and a palm plate behind
x = -0.02 (docs/design.md §3). simgrasp's fingers have a fixed length like a real hand's; 0.06 m is at
least GraspNet's longest reach (depth 0.04 + 0.02 base), so any grasp graspnetAPI finds palm-free is
palm-free here too. The other sizes follow a Franka Emika hand: fingers about 0.02 m wide (our height
z) and 0.01 m thick at the pad, a hand body about 0.20 m across the closing direction, about 0.06 m
thick and about 0.06 m tall along the approach. Maximum opening 0.10 m as in GraspNet (a Franka opens
0.08 m). The arm beyond the hand is not modelled (a floating hand, as in GraspNet, VGN and ACRONYM).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from simgrasp.core.errors import InputError

if TYPE_CHECKING:  # python-fcl is imported lazily: the analytic boxes need only numpy
    import fcl

Box = tuple[np.ndarray, np.ndarray]  # (centre (3,), half extents (3,)) in the grasp frame, axis-aligned

# Order of the boxes everywhere (finger_boxes, fcl_gripper, the MuJoCo geoms).
BOX_NAMES = ("finger_left", "finger_right", "palm")


@dataclass(frozen=True)
class GripperGeometry:
    """Sizes (m) and masses (kg) of the parallel-jaw gripper; see the module docstring for the frames."""

    max_width: float = 0.10  # largest opening between the finger pads (GraspNet)
    finger_length: float = 0.06  # along x (approach), root to tip
    finger_thickness: float = 0.01  # along y (closing), the pad's thickness
    finger_height: float = 0.02  # along z (GraspNet's grasp height)
    palm_depth: float = 0.06  # hand body along x, behind the finger roots
    palm_width: float = 0.20  # hand body along y
    palm_height: float = 0.06  # hand body along z
    hand_mass: float = 0.73  # Franka hand
    finger_mass: float = 0.05  # each finger

    def __post_init__(self) -> None:
        for name in ("max_width", "finger_length", "finger_thickness", "finger_height", "palm_depth",
                     "palm_width", "palm_height", "hand_mass", "finger_mass"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InputError(f"GripperGeometry.{name} = {v}: must be a positive number (m or kg)")
        if self.palm_width < self.max_width + 2 * self.finger_thickness:
            raise InputError(
                f"GripperGeometry.palm_width = {self.palm_width} is narrower than the open fingers "
                f"({self.max_width + 2 * self.finger_thickness} m); widen the palm or reduce max_width"
            )

    def clip_width(self, width: np.ndarray | float) -> np.ndarray:
        """Openings clipped to [0, max_width]."""
        return np.clip(np.asarray(width, dtype=np.float64), 0.0, self.max_width)

    # --- boxes in the tip frame (fingertips at x = 0): what MuJoCo's bodies carry -------------------

    def finger_half_extents(self) -> np.ndarray:
        return 0.5 * np.array([self.finger_length, self.finger_thickness, self.finger_height])

    def palm_half_extents(self) -> np.ndarray:
        return 0.5 * np.array([self.palm_depth, self.palm_width, self.palm_height])

    def palm_center_tip(self) -> np.ndarray:
        """Palm centre in the tip frame."""
        return np.array([-self.finger_length - 0.5 * self.palm_depth, 0.0, 0.0])

    def finger_center_tip(self, width: float, side: int) -> np.ndarray:
        """Centre of the finger on `side` (-1 left, +1 right) in the tip frame at opening `width`."""
        return np.array([-0.5 * self.finger_length, side * (0.5 * width + 0.5 * self.finger_thickness), 0.0])

    # --- boxes in the grasp frame -----------------------------------------------------------------

    def finger_boxes(self, width: float, depth: float) -> list[Box]:
        """[(centre, half_extents)] of left finger, right finger and palm in the grasp frame.

        Axis-aligned in the grasp frame. `width` is clipped to [0, max_width].
        """
        w = float(self.clip_width(width))
        shift = np.array([float(depth), 0.0, 0.0])  # tip frame -> grasp frame
        fh = self.finger_half_extents()
        return [
            (self.finger_center_tip(w, -1) + shift, fh.copy()),
            (self.finger_center_tip(w, +1) + shift, fh.copy()),
            (self.palm_center_tip() + shift, self.palm_half_extents()),
        ]

    def closing_region(self, width: float, depth: float) -> Box:
        """The box between the finger pads (what must hold object surface for a non-empty grasp)."""
        w = float(self.clip_width(width))
        return (
            np.array([float(depth) - 0.5 * self.finger_length, 0.0, 0.0]),
            np.array([0.5 * self.finger_length, 0.5 * w, 0.5 * self.finger_height]),
        )

    def finger_boxes_world(self, T_world_grasp: np.ndarray, width: float,
                           depth: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """[(centre_world, R_world_box, half_extents)] of the three boxes for one grasp pose."""
        T = np.asarray(T_world_grasp, dtype=np.float64)
        R, t = T[:3, :3], T[:3, 3]
        return [(R @ c + t, R.copy(), h) for c, h in self.finger_boxes(width, depth)]


def T_grasp_tip(depth: float) -> np.ndarray:
    """Transform from the tip frame (fingertips at x = 0) to the grasp frame."""
    T = np.eye(4)
    T[0, 3] = float(depth)
    return T


def fcl_shapes(geometry: GripperGeometry, width: float, depth: float) -> list[tuple[fcl.Box, np.ndarray]]:
    """[(fcl.Box, centre in the grasp frame)] of left finger, right finger and palm (axis-aligned)."""
    import fcl

    return [(fcl.Box(*(2.0 * h)), c) for c, h in geometry.finger_boxes(width, depth)]


def fcl_gripper(
    geometry: GripperGeometry, width: float, depth: float, T_world_grasp: np.ndarray | None = None
) -> list[fcl.CollisionObject]:
    """python-fcl boxes (left finger, right finger, palm) at `T_world_grasp` (default: grasp frame)."""
    import fcl

    T = np.eye(4) if T_world_grasp is None else np.asarray(T_world_grasp, dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    return [fcl.CollisionObject(box, fcl.Transform(R.copy(), R @ c + t))
            for box, c in fcl_shapes(geometry, width, depth)]
