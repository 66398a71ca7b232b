"""Crop geometry of the speed levers: which objects a trial can touch, before and after closing.

Before closing (`crop`): the objects the gripper can reach (its swept volumes over the whole protocol
and the carried target's, as AABBs) are simulated, and so is a ring of their neighbours (objects within
`neighbour_margin`: they may support or be pushed by a reached object); every other object is disabled
for the trial (`TrialModel.variant`: no collision, no gravity, held still). Reached and ring objects
are simulated exactly as in the reference; with `sleep_carry` only ring objects may start asleep.
After closing (`crop_after_close`): objects the contact graph at the end of closing (contacts, and pairs
closer than `after_close_margin`) does not connect to the gripper or the target within two links are
disabled for lift, shake and hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from simgrasp.core.transforms import axis_angle_to_quat, quat_to_mat
from simgrasp.physics.config import TrialConfig
from simgrasp.physics.model import TrialModel
from simgrasp.physics.protocol import TrialPoses


def object_aabbs(tm: TrialModel) -> np.ndarray:
    """(n_objects, 2, 3) world AABBs (min, max) of the objects' colliding geoms at the scene's rest poses."""
    m = tm.model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    out = np.zeros((tm.n_objects, 2, 3))
    for i, geoms in enumerate(tm.object_geoms):
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for g in geoms:
            R = d.geom_xmat[g].reshape(3, 3)
            c = d.geom_xpos[g] + R @ m.geom_aabb[g, :3]
            h = np.abs(R) @ m.geom_aabb[g, 3:]
            lo, hi = np.minimum(lo, c - h), np.maximum(hi, c + h)
        out[i] = (lo, hi)
    return out


def _box_corners(centre: np.ndarray, R: np.ndarray, half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    return centre + (signs * half) @ R.T


@dataclass(frozen=True)
class CropSets:
    """Object sets of one trial under the crop lever."""

    reached: frozenset[int]  # the target and what the gripper or the carried target can touch
    ring: frozenset[int]  # neighbours of reached objects (simulated; may start asleep with sleep_carry)
    disabled: frozenset[int]  # everything else: out of the trial


def crop_sets(tm: TrialModel, poses: TrialPoses, targets: np.ndarray, config: TrialConfig) -> list[CropSets]:
    """Per trial object sets of the crop lever.

    Reached: the target and every object whose AABB (+ crop_margin) meets one of the AABBs swept by the
    open gripper from pre-grasp to grasp, by the gripper lifted, by the gripper shaken (its corners at
    the shake's extreme poses), or by the target carried up and shaken. Ring: the other objects within
    neighbour_margin of a reached one. Disabled: the rest.
    """
    g = config.geometry
    aabb = object_aabbs(tm)
    lift = np.array([0.0, 0.0, config.lift_height])
    shake = config.shake_amplitude
    dz = shake * np.array([0.0, 0.0, 1.0])
    # Shake poses: the lifted hand rotated by +-shake_angle about its closing axis, moved +-amplitude.
    R_shake = [quat_to_mat(axis_angle_to_quat(np.array([0.0, 1.0, 0.0]), a))
               for a in (-config.shake_angle, 0.0, config.shake_angle)]
    everything = frozenset(range(tm.n_objects))
    out = []
    for k in range(len(poses)):
        R = poses.R[k]
        boxes_tip = g.finger_boxes(2 * poses.open_half[k], 0.0)  # tip frame = grasp frame at depth 0

        def corners(p: np.ndarray, Rw: np.ndarray, boxes_tip=boxes_tip) -> np.ndarray:
            return np.concatenate([_box_corners(p + Rw @ c, Rw, h) for c, h in boxes_tip])

        # One AABB per protocol phase (a single union would span the whole pile for a 0.2 m palm).
        up = poses.p_grasp[k] + lift
        swept = [
            np.concatenate([corners(poses.p_pre[k], R), corners(poses.p_grasp[k], R)]),  # approach
            np.concatenate([corners(poses.p_grasp[k], R), corners(up, R)]),  # lift
            np.concatenate([corners(up + s * dz, R @ Rs) for Rs in R_shake for s in (-1.0, 1.0)]),  # shake
        ]
        boxes = [(c.min(axis=0), c.max(axis=0)) for c in swept]
        t = int(targets[k])
        tlo, thi = aabb[t]
        t_reach = np.linalg.norm(np.maximum(np.abs(tlo - poses.p_grasp[k]), np.abs(thi - poses.p_grasp[k])))
        t_grow = shake + t_reach * np.sin(config.shake_angle)
        boxes.append((np.minimum(tlo, tlo + lift) - t_grow, np.maximum(thi, thi + lift) + t_grow))  # carried
        m = config.crop_margin
        reached = {t}
        for i in range(tm.n_objects):
            a, b = aabb[i, 0] - m, aabb[i, 1] + m
            if any(np.all(a <= hi) and np.all(b >= lo) for lo, hi in boxes):
                reached.add(i)
        nm = config.neighbour_margin
        ring = {i for i in range(tm.n_objects) if i not in reached and any(
            np.all(aabb[i, 0] - nm <= aabb[j, 1]) and np.all(aabb[i, 1] + nm >= aabb[j, 0]) for j in reached)}
        out.append(CropSets(frozenset(reached), frozenset(ring), everything - reached - ring))
    return out


def post_close_disabled(tm: TrialModel, touch: np.ndarray, target: int, disabled: frozenset[int]) -> frozenset[int]:
    """Objects disabled for lift / shake / hold: `disabled` plus what the contact graph at the end of
    closing (`touch`, (n+1, n+1) with the gripper as node n; contacts and near pairs) does not connect to
    the gripper or the target.

    Kept: the target, every object touching the gripper or the target, and every object touching those
    (a load resting on the target or on a jammed neighbour); the lifted hand and target move up and away
    from the others.
    """
    g = tm.n_objects
    first = {target} | set(np.nonzero(touch[g, :g] | touch[target, :g])[0].tolist())
    kept = set(first)
    for i in first:
        kept |= set(np.nonzero(touch[i, :g])[0].tolist())
    return frozenset(range(g)) - frozenset(kept) | disabled
