"""The gripper against an observed point cloud: which grasps hold observed points in their boxes.

Owns `voxel_mean` (one point per occupied voxel) and `points_in_gripper` / `cloud_collides`, the
planners' own check of a grasp against the cloud they see: a grasp is blocked when a point of the
(voxelised) cloud lies in a finger, in the palm, or in the volume either sweeps over the last `back`
metres of the approach (the boxes of `GripperGeometry`, in the grasp frame: x = approach, y = closing).
The analytic planner chooses its approaches with it and the network planner drops its blocked grasps
with it, so both use the same knowledge of the scene. It is not the evaluation's collision test (exact
meshes, `simgrasp.evaluate.ap`) nor graspnet-baseline's model-free filter that every planner gets
(`simgrasp.evaluate.cloud_filter`). numpy only.
"""

from __future__ import annotations

import numpy as np

from simgrasp.core.grasp import GraspSet
from simgrasp.gripper.geometry import GripperGeometry

CLOUD_VOXEL = 0.004  # m: the planners' voxel for the observed cloud
APPROACH_BACK = 0.05  # m of approach sweep checked behind the grasp pose


def voxel_mean(points: np.ndarray, voxel: float) -> np.ndarray:
    """One point per occupied voxel (the mean of its points), like open3d's voxel_down_sample."""
    key = np.floor(points / voxel).astype(np.int64)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    out = np.zeros((len(cnt), 3))
    np.add.at(out, inv, points)
    return out / cnt[:, None]


def points_in_gripper(q: np.ndarray, width: np.ndarray | float, depth: np.ndarray | float, g: GripperGeometry,
                      back: float) -> np.ndarray:
    """How many grasp-frame points (..., M, 3) lie in the fingers, the palm or their approach sweep of
    `back` m; width and depth (...) broadcast over the leading axes. Returns (...) counts."""
    width = np.asarray(width, dtype=np.float64)[..., None]
    depth = np.asarray(depth, dtype=np.float64)[..., None]
    x, ay, az = q[..., 0], np.abs(q[..., 1]), np.abs(q[..., 2])
    root = depth - g.finger_length
    finger = (x <= depth) & (x >= root - back) & (ay >= 0.5 * width) & (ay <= 0.5 * width + g.finger_thickness) \
        & (az <= 0.5 * g.finger_height)
    palm = (x <= root) & (x >= root - g.palm_depth - back) & (ay <= 0.5 * g.palm_width) & (az <= 0.5 * g.palm_height)
    return np.sum(finger | palm, axis=-1)


def cloud_collides(cloud_world: np.ndarray, grasps: GraspSet, g: GripperGeometry, back: float,
                   tolerance: int = 0, chunk: int = 4_000_000) -> np.ndarray:
    """(N,) True where more than `tolerance` cloud points lie in grasp i's gripper boxes (see the
    module docstring); `chunk` bounds the grasp x point pairs held at once."""
    n, m = len(grasps), len(cloud_world)
    out = np.zeros(n, dtype=bool)
    if n == 0 or m == 0:
        return out
    step = max(1, chunk // m)
    for s in range(0, n, step):
        sl = slice(s, min(n, s + step))
        # q[i, j] = R_i^T (p_j - t_i): the cloud in each grasp's frame.
        q = np.einsum("mk,nkj->nmj", cloud_world, grasps.rotation[sl]) \
            - np.einsum("nk,nkj->nj", grasps.translation[sl], grasps.rotation[sl])[:, None]
        out[sl] = points_in_gripper(q, grasps.width[sl], grasps.depth[sl], g, back) > tolerance
    return out
