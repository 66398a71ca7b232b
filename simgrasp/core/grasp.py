"""Grasp value types: a struct-of-arrays grasp set and its graspnetAPI GraspGroup layout.

Grasp frame (GraspNet convention, docs/design.md §3): x = approach direction, y = finger closing
direction, z = finger height direction; origin at the grasp centre between the fingertips at depth
`depth`. `rotation[i]` is the rotation part of `T_world_grasp` (columns are the grasp axes in the
world frame) and `translation[i]` its origin.

GraspGroup rows are 17 floats: `[score, width, height, depth, R (3x3 row-major), t (3), object_id]`.
Conversions in both directions are lossless (float64, object ids as exact integers).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from simgrasp.core.errors import InputError

GRASPGROUP_COLUMNS = 17
GRASPGROUP_LAYOUT = "score, width, height, depth, rotation(9, row-major), translation(3), object_id"
# |R^T R - I| and |det R - 1| allowed for a rotation: graspnetAPI stores float32 rows (errors ~1e-7).
ROTATION_TOLERANCE = 1e-3


@dataclass(frozen=True, eq=False)
class GraspSet:
    """N grasps as parallel arrays (float64; object_id int64, -1 for "unknown object")."""

    score: np.ndarray  # (N,)
    width: np.ndarray  # (N,) finger opening, m
    height: np.ndarray  # (N,) finger height, m
    depth: np.ndarray  # (N,) m, how far the fingers reach past the grasp point
    rotation: np.ndarray  # (N, 3, 3) world-from-grasp rotation
    translation: np.ndarray  # (N, 3) m, world frame
    object_id: np.ndarray  # (N,) int64

    def __post_init__(self) -> None:
        n = np.asarray(self.score).shape[0] if np.ndim(self.score) else None
        fields = {
            "score": (n,),
            "width": (n,),
            "height": (n,),
            "depth": (n,),
            "rotation": (n, 3, 3),
            "translation": (n, 3),
            "object_id": (n,),
        }
        for name, shape in fields.items():
            arr = np.asarray(getattr(self, name), dtype=np.int64 if name == "object_id" else np.float64)
            if arr.shape != shape:
                raise InputError(f"GraspSet.{name} has shape {arr.shape}, expected {shape}")
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.score.shape[0])

    def __getitem__(self, index: int | np.integer[Any] | slice | np.ndarray | list[int]) -> GraspSet:
        """Subset by an index array, mask or slice (always returns a GraspSet)."""
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        return GraspSet(
            self.score[index],
            self.width[index],
            self.height[index],
            self.depth[index],
            self.rotation[index],
            self.translation[index],
            self.object_id[index],
        )

    def check(self, source: str = "grasps", max_width: float | None = None,
              tolerance: float = ROTATION_TOLERANCE) -> GraspSet:
        """Validate grasps where they enter (files, planners, trials); returns self.

        Every rotation must be a proper rotation (R^T R = I and det R = +1 within `tolerance`), every
        width in [0, max_width] (only >= 0 when `max_width` is None), heights and depths >= 0.
        An InputError names `source`, the first bad rows and the fix.
        """
        n = len(self)
        if n == 0:
            return self
        R = self.rotation
        ortho = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max(axis=(1, 2))
        det = np.linalg.det(R)
        bad = np.flatnonzero((ortho > tolerance) | (np.abs(det - 1.0) > tolerance))
        if len(bad):
            k = int(bad[0])
            what = "all zero" if not np.any(R[k]) else (f"det {det[k]:.3g}" if ortho[k] <= tolerance
                                                        else f"|R^T R - I| = {ortho[k]:.3g}")
            raise InputError(f"{source}: {len(bad)} of {n} grasps have a rotation that is not a proper "
                             f"rotation matrix (rows {bad[:10].tolist()}; row {k}: {what}); columns 4-12 must "
                             "hold R (row-major) with orthonormal columns and det +1")
        for name, values in (("height", self.height), ("depth", self.depth)):
            neg = np.flatnonzero(values < 0)
            if len(neg):
                raise InputError(f"{source}: {len(neg)} grasps have a negative {name} (rows "
                                 f"{neg[:10].tolist()}); {name}s are in metres and >= 0")
        # The limit as float32 rounds it too: labels store widths in float32, and a width clipped to the
        # maximum opening must read back as valid.
        hi = np.inf if max_width is None else max(float(max_width), float(np.float32(max_width)))
        wide = np.flatnonzero((self.width < 0) | (self.width > hi))
        if len(wide):
            k = int(wide[0])
            rng = "0 or more" if max_width is None else f"in [0, {max_width:g}] m (the gripper's opening)"
            raise InputError(f"{source}: {len(wide)} of {n} grasps have a width out of range (rows "
                             f"{wide[:10].tolist()}; row {k}: {self.width[k]:.4g} m); widths (column 1) must "
                             f"be {rng}")
        return self

    @staticmethod
    def empty() -> GraspSet:
        return GraspSet.from_graspgroup_array(np.zeros((0, GRASPGROUP_COLUMNS)))

    @staticmethod
    def concatenate(sets: list[GraspSet]) -> GraspSet:
        if not sets:
            return GraspSet.empty()
        return GraspSet.from_graspgroup_array(np.concatenate([s.to_graspgroup_array() for s in sets]))

    @property
    def T_world_grasp(self) -> np.ndarray:
        """(N, 4, 4) homogeneous world-from-grasp transforms."""
        T = np.zeros((len(self), 4, 4))
        T[:, :3, :3] = self.rotation
        T[:, :3, 3] = self.translation
        T[:, 3, 3] = 1.0
        return T

    @property
    def approach(self) -> np.ndarray:
        """(N, 3) approach directions (grasp x axes) in the world frame."""
        return self.rotation[:, :, 0]

    def to_graspgroup_array(self) -> np.ndarray:
        """(N, 17) float64 rows in graspnetAPI's GraspGroup layout."""
        n = len(self)
        out = np.empty((n, GRASPGROUP_COLUMNS), dtype=np.float64)
        out[:, 0] = self.score
        out[:, 1] = self.width
        out[:, 2] = self.height
        out[:, 3] = self.depth
        out[:, 4:13] = self.rotation.reshape(n, 9)
        out[:, 13:16] = self.translation
        out[:, 16] = self.object_id
        return out

    @staticmethod
    def from_graspgroup_array(array: np.ndarray, source: str = "array") -> GraspSet:
        """Read (N, 17) GraspGroup rows; `source` names the input in error messages."""
        a = np.asarray(array, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != GRASPGROUP_COLUMNS:
            raise InputError(
                f"{source}: expected a GraspGroup array of shape (N, 17) [{GRASPGROUP_LAYOUT}], "
                f"got shape {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            bad = np.unique(np.nonzero(~np.isfinite(a))[0])
            raise InputError(f"{source}: rows {bad[:10].tolist()} contain NaN or inf; remove or fix them")
        oid = a[:, 16]
        if np.any(oid != np.round(oid)):
            raise InputError(f"{source}: column 16 (object_id) must hold integers")
        return GraspSet(
            a[:, 0].copy(),
            a[:, 1].copy(),
            a[:, 2].copy(),
            a[:, 3].copy(),
            a[:, 4:13].reshape(-1, 3, 3).copy(),
            a[:, 13:16].copy(),
            oid.astype(np.int64),
        )
