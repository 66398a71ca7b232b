"""Rigid transforms with named frames.

Conventions (docs/design.md §3): `T_a_b` is a 4x4 homogeneous matrix mapping b-frame coordinates to
a-frame coordinates, so `T_world_grasp @ p_grasp = p_world` and `T_a_c = T_a_b @ T_b_c`.
Quaternions are `wxyz` (MuJoCo's order) everywhere. Functions accept batches (leading dims).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternion(s) `wxyz` with a non-negative w (canonical sign)."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("zero-norm quaternion")
    q = q / n
    return np.where(q[..., :1] < 0, -q, q)


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from `wxyz` quaternions (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """`wxyz` quaternions (..., 4) from rotation matrices (..., 3, 3), canonical sign (w >= 0)."""
    R = np.asarray(R, dtype=np.float64)
    batch = R.shape[:-2]
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat(scalar_first=True)
    return quat_normalize(q).reshape(batch + (4,))


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of `wxyz` quaternions (rotation b first, then a)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def axis_angle_to_quat(axis: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """`wxyz` quaternion(s) for a rotation of `angle` radians about `axis`."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Homogeneous transforms (..., 4, 4) from rotations (..., 3, 3) and translations (..., 3)."""
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def pose_to_T(pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """Homogeneous transform(s) from a position and a `wxyz` quaternion."""
    return make_T(quat_to_mat(quat_wxyz), pos)


def T_to_pose(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position, `wxyz` quaternion) of homogeneous transform(s)."""
    T = np.asarray(T, dtype=np.float64)
    return T[..., :3, 3].copy(), mat_to_quat(T[..., :3, :3])


def invert_T(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transform(s): `invert_T(T_a_b) == T_b_a`."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    return make_T(Rt, -np.einsum("...ij,...j->...i", Rt, t))


def transform_points(T_a_b: np.ndarray, p_b: np.ndarray) -> np.ndarray:
    """Points (N, 3) in frame b mapped to frame a by a single transform `T_a_b`."""
    T_a_b = np.asarray(T_a_b, dtype=np.float64)
    p_a: np.ndarray = np.asarray(p_b, dtype=np.float64) @ T_a_b[:3, :3].T + T_a_b[:3, 3]
    return p_a


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Rotation angle(s) in radians of rotation matrices (..., 3, 3)."""
    c = (np.trace(np.asarray(R), axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.asarray(np.arccos(np.clip(c, -1.0, 1.0)))


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> np.ndarray:
    """`T_world_camera` for an OpenCV-style camera (z forward, x right, y down) at `eye` looking at `target`."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    up = np.asarray(up, dtype=np.float64)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking straight along `up`: pick any perpendicular
        x = np.cross(z, np.array([1.0, 0.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_T(np.stack([x, y, z], axis=1), eye)
