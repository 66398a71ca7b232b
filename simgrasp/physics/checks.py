"""The checks a trial makes before simulating anything: gripper inside the table, pre-grasp collision.

Both are the one collision rule (`simgrasp.gripper.collision`) the labels and the AP evaluator use,
with the grasp's own width (the opening the labels judge; the trial then opens `open_margin` wider,
and MuJoCo settles whatever contact that extra opening makes):

* Table: a gripper box at the grasp pose, shrunk by the rule's graze (1 mm: about the contact
  penetration of a gripper resting on the table), reaches below the table top (the plane z = 0 of the
  scene frame, `simgrasp.scenes.spec`) -> `gripper_in_table`: the commanded grasp cannot be executed,
  whatever the simulation would make of it (a soft contact lets the hand push a few millimetres into
  the table and still lift the object). `table_depth` (a diagnostic) is how far the unshrunk boxes'
  lowest corner over the table's footprint lies below the top.
* Pre-grasp: the rule at the pre-grasp pose (the grasp pose `pregrasp_offset` back along the
  approach): the boxes meet an object, a wall or the table -> `collision_at_pregrasp`.
* Between the fingers (after a blocked approach): does any of the target's collision geoms overlap the
  box between the pads (the gripper's closing region, `GripperGeometry.closing_region`, at the actual
  finger opening) where the hand stopped? If not, closing cannot take hold of the target.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from simgrasp.core.grasp import GraspSet
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.physics.model import TrialModel
from simgrasp.physics.protocol import TrialPoses

BETWEEN_DEPTH = 0.001  # m
_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)


def gripper_corners(geometry: GripperGeometry, poses: TrialPoses, width: np.ndarray) -> np.ndarray:
    """(N, 3 boxes, 8, 3) world corners of the fingers and palm at the grasp pose, open to `width` (N,)."""
    out = np.empty((len(poses), 3, 8, 3))
    for k in range(len(poses)):
        boxes = geometry.finger_boxes(float(width[k]), 0.0)  # the tip frame is the grasp frame at depth 0
        local = np.stack([c + _SIGNS * h for c, h in boxes])  # (3, 8, 3)
        out[k] = poses.p_grasp[k] + local @ poses.R[k].T
    return out


def table_depth(geometry: GripperGeometry, poses: TrialPoses, table_half_xy: tuple[float, float],
                width: np.ndarray) -> np.ndarray:
    """(N,) m the gripper at the grasp pose, open to `width`, reaches below the table top (<= 0: above
    it). Only boxes whose footprint overlaps the table's count (a box beyond the table's edge is not in it).
    """
    corners = gripper_corners(geometry, poses, width)
    lo = corners[..., :2].min(axis=2)
    hi = corners[..., :2].max(axis=2)
    hx, hy = table_half_xy
    over = (lo[..., 0] <= hx) & (hi[..., 0] >= -hx) & (lo[..., 1] <= hy) & (hi[..., 1] >= -hy)  # (N, 3)
    z_min = np.where(over, corners[..., 2].min(axis=2), np.inf).min(axis=1)
    return -z_min


def pregrasp_qpos(tm: TrialModel, poses: TrialPoses) -> np.ndarray:
    """(N, nq): scene at rest, hand at the pre-grasp (arm x = -pregrasp_offset), fingers open."""
    q = np.tile(tm.initial_qpos(), (len(poses), 1))
    q[:, tm.arm_qpos] = 0.0
    q[:, tm.arm_qpos[0]] = -poses.pregrasp
    q[:, tm.finger_qpos[0]] = poses.open_half
    q[:, tm.finger_qpos[1]] = poses.open_half
    return q


def rule_checks(tm: TrialModel, grasps: GraspSet) -> tuple[np.ndarray, np.ndarray]:
    """(in_table, collides_at_pregrasp) per grasp by the one collision rule, with each grasp's width
    (clipped to the maximum opening) and depth; the pre-grasp test is skipped where in_table holds."""
    cfg = tm.config
    solids = tm.solids
    w = cfg.geometry.clip_width(grasps.width)
    in_table = solids.table_collides(grasps.rotation, grasps.translation, w, grasps.depth)
    rest = np.nonzero(~in_table)[0]
    pre, _ = solids.collide(grasps.rotation, grasps.translation, w, grasps.depth, 0.0,
                            back=cfg.pregrasp_offset, rows=rest, path=False)
    return in_table, pre


def target_between_fingers(tm: TrialModel, poses: TrialPoses, states: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(N,) bool: a target geom overlaps the closing region at each full-physics state (N, nstate).

    The region is the box between the pads at the state's finger opening; the target counts when one of
    its collision geoms reaches more than BETWEEN_DEPTH into it (`mj_geomDistance`; fingertips pressed
    on the target's top reach about 0.5 mm into it); a private model copy holds the per-trial box size.
    """
    m = copy.copy(tm.model)
    d = mujoco.MjData(m)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
    out = np.zeros(len(poses), dtype=bool)
    L = tm.layout
    for k in range(len(poses)):
        s = states[k]
        half_open = 0.5 * (s[L.qpos + tm.finger_qpos[0]] + s[L.qpos + tm.finger_qpos[1]])
        m.geom_size[tm.region_geom, 1] = max(half_open, 1e-6)
        mujoco.mj_setState(m, d, s, full)
        tm.set_base(d, poses.p_grasp[k], poses.quat[k])
        mujoco.mj_kinematics(m, d)
        out[k] = any(mujoco.mj_geomDistance(m, d, int(tm.region_geom), int(g), 0.001, None) < -BETWEEN_DEPTH
                     for g in tm.object_geoms[int(targets[k])])
    return out
