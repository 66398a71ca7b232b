"""The collision filter every cloud-based planner gets: graspnet-baseline's model-free test-time check.

graspnet-baseline's test.py removes, before the reported AP, every predicted grasp that collides with
the observed cloud (its `ModelFreeCollisionDetector`, `collision_thresh` 0.01, `voxel_size` 0.01,
`approach_dist` 0.05). simgrasp applies the same check to every planner that plans from the cloud
(network, analytic, random, callables, grasp folders) so that they are compared on equal terms; the
oracle, which does not look at the cloud, is exempt. Off with `CollisionFilterConfig(enabled=False)`
(`simgrasp evaluate --no-collision-filter`).

The check, with graspnet-baseline's semantics (its hard-coded hand, not simgrasp's gripper):

1. the view's whole observed cloud (objects and table, camera frame) is voxel-downsampled at
   `voxel_size` to one point per occupied voxel, the mean of its points (open3d's
   `voxel_down_sample`: voxels anchored at the cloud's minimum corner less half a voxel);
2. in each grasp's frame (x approach, y closing, z height; origin t, depth d, width w, height h) a
   point lies in the hand when |z| < h/2 and it is in
   * a finger: d - L < x < d and w/2 < |y| < w/2 + F (L = 0.06 m finger length, F = 0.01 m thickness),
   * the bottom plate: d - L - F < x <= d - L and |y| < w/2 + F,
   * the approach sweep: d - L - F - a < x <= d - L - F and |y| < w/2 + F (a = `approach_dist`,
     at least F);
3. the grasp collides when (points in the hand) / (the hand's volume in voxels) > `collision_thresh`.
   The volume is h (2 L F + (w + 2F) F + (w + 2F) a) / voxel^3: 120 voxels for a 6 cm opening, 168 at
   10 cm (h = 2 cm), so at the defaults "collides" means "two or more downsampled cloud points (1 cm
   voxels) in the hand or its approach path"; one stray voxel is tolerated (below a 4.3 cm opening one
   point already counts).

graspnet-baseline's detector can also flag "empty" grasps (too few points between the fingers), but its
test.py does not use that, so neither does this filter: emptiness is judged by the AP itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from simgrasp.core.errors import ConfigError
from simgrasp.core.grasp import GraspSet
from simgrasp.core.planner import Observation


@dataclass(frozen=True)
class CollisionFilterConfig:
    """graspnet-baseline's test-time collision check (defaults: its test.py)."""

    enabled: bool = True
    voxel_size: float = 0.01  # m, cloud downsampling before the check
    collision_thresh: float = 0.01  # fraction of the hand's volume (in voxels) that may hold points
    approach_dist: float = 0.05  # m swept behind the bottom plate
    finger_length: float = 0.06  # m, graspnet-baseline's detector
    finger_width: float = 0.01  # m, finger thickness along the closing axis and bottom-plate thickness
    max_pairs: int = 4_000_000  # grasp x point pairs per batch (memory bound only)

    def __post_init__(self) -> None:
        for name in ("voxel_size", "approach_dist", "finger_length", "finger_width"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"CollisionFilterConfig.{name} = {v!r}: use a positive length in metres")
        if not (np.isfinite(self.collision_thresh) and self.collision_thresh >= 0):
            raise ConfigError(f"CollisionFilterConfig.collision_thresh = {self.collision_thresh!r}: use >= 0")


def voxel_downsample(points: np.ndarray, voxel: float) -> np.ndarray:
    """One point per occupied voxel, the mean of its points, voxels anchored as open3d anchors them."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not len(pts):
        return pts
    origin = pts.min(axis=0) - 0.5 * voxel
    key = np.floor((pts - origin) / voxel).astype(np.int64)
    flat = np.ravel_multi_index(key.T, tuple(key.max(axis=0) + 1))  # one integer per voxel: a 1-D unique
    _, inv, cnt = np.unique(flat, return_inverse=True, return_counts=True)
    out = np.stack([np.bincount(inv, weights=pts[:, k], minlength=len(cnt)) for k in range(3)], axis=1)
    return out / cnt[:, None]


def hand_iou(points: np.ndarray, grasps: GraspSet, config: CollisionFilterConfig) -> np.ndarray:
    """(N,) points in each grasp's hand and approach sweep over the hand's volume in voxels.

    `points` are already downsampled, in the grasps' frame of reference (world or camera)."""
    n = len(grasps)
    out = np.zeros(n)
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if n == 0 or not len(P):
        return out
    L, F = config.finger_length, config.finger_width
    a = max(config.approach_dist, F)
    step = max(1, config.max_pairs // len(P))
    for s in range(0, n, step):
        R = grasps.rotation[s:s + step]
        t = grasps.translation[s:s + step]
        h = grasps.height[s:s + step, None]
        d = grasps.depth[s:s + step, None]
        w = grasps.width[s:s + step, None]
        q = np.einsum("pj,njk->npk", P, R) - np.einsum("nj,njk->nk", t, R)[:, None, :]
        x, y, z = q[..., 0], q[..., 1], q[..., 2]
        band = (z > -h / 2) & (z < h / 2)
        span = (y > -(w / 2 + F)) & (y < w / 2 + F)  # the hand's outer faces along the closing axis
        along = (x > d - L) & (x < d)
        finger = along & span & ((y < -w / 2) | (y > w / 2))
        bottom = (x <= d - L) & (x > d - L - F) & span
        sweep = (x <= d - L - F) & (x > d - L - F - a) & span
        hits = (band & (finger | bottom | sweep)).sum(axis=1)
        wb = w[:, 0] + 2 * F
        volume = h[:, 0] * (2 * L * F + wb * F + wb * a) / config.voxel_size ** 3
        out[s:s + step] = hits / (volume + 1e-6)
    return out


def cloud_collisions(observation: Observation, grasps: GraspSet, config: CollisionFilterConfig) -> np.ndarray:
    """(N,) bool: the world-frame grasps collide with the observation's cloud (module docstring)."""
    if len(grasps) == 0:
        return np.zeros(0, dtype=bool)
    T = observation.T_world_camera
    down_camera = voxel_downsample(observation.points_camera, config.voxel_size)  # type: ignore[arg-type]  # filled in by Observation.__post_init__
    down_world = down_camera @ T[:3, :3].T + T[:3, 3]  # voxels of the camera frame, like graspnet-baseline
    return hand_iou(down_world, grasps, config) > config.collision_thresh


@dataclass(frozen=True, eq=False)
class FilteredGrasps:
    """A planner's grasps for one view after the collision filter."""

    grasps: GraspSet  # what is left, in the planner's order
    n_planned: int  # what the planner returned
    n_removed: int  # removed by the filter (0 when it is off or the planner is exempt)
    applied: bool

    def to_json(self) -> dict[str, Any]:
        return {"n_planned": self.n_planned, "n_collision_filtered": self.n_removed, "filter_applied": self.applied}


def filter_planned(grasps: GraspSet, observation: Observation, config: CollisionFilterConfig,
                   exempt: bool = False) -> FilteredGrasps:
    """The planner's `grasps` for `observation` without those that collide with its cloud."""
    n = len(grasps)
    if not config.enabled or exempt or n == 0:
        return FilteredGrasps(grasps, n, 0, bool(config.enabled and not exempt))
    hit = cloud_collisions(observation, grasps, config)
    return FilteredGrasps(grasps[np.flatnonzero(~hit)], n, int(hit.sum()), True)
