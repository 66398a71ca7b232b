"""Visibility of grasp points from a scene's camera views (for missing-by-visibility), numpy only.

A grasp point is *seen* by a view if it projects inside the image in front of the camera and the
depth image there (its pixel or one of the 8 neighbours, to forgive the half-pixel rounding at
silhouettes) is within `tolerance` of the point's own depth: nothing nearer hides it. With the
segmentation images and the points' object ids, that pixel must also show the point's own object:
otherwise a point on an object's underside, at table height, would pass as "seen" wherever the table
around it is seen at the same depth. Conventions
of `simgrasp.sensing.camera`: OpenCV camera frame, pixel centres at integer coordinates, z-depth in m,
0 = no return.
"""

from __future__ import annotations

import numpy as np

from simgrasp.core.errors import InputError


def seen_by_views(points_world: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_camera: np.ndarray,
                  tolerance: float = 0.01, segmentation: np.ndarray | None = None,
                  object_id: np.ndarray | None = None) -> np.ndarray:
    """(V, P) bool: which views see each world point (see the module docstring; `segmentation` (V,H,W)
    and `object_id` (P,) together add the same-object test)."""
    pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    depth = np.asarray(depth)
    if depth.ndim != 3 or np.shape(T_world_camera) != (len(depth), 4, 4) or np.shape(K) != (3, 3):
        raise InputError(f"visibility: need depth (V,H,W), T_world_camera (V,4,4), K (3,3); got "
                         f"{depth.shape}, {np.shape(T_world_camera)}, {np.shape(K)}")
    n_views, h, w = depth.shape
    use_seg = segmentation is not None and object_id is not None
    if use_seg and (np.shape(segmentation) != depth.shape or np.shape(object_id) != (len(pts),)):  # type: ignore[arg-type]  # narrowed by use_seg
        raise InputError(f"visibility: segmentation {np.shape(segmentation)} must match depth {depth.shape} and "  # type: ignore[arg-type]  # narrowed by use_seg
                         f"object_id {np.shape(object_id)} the points ({len(pts)},)")  # type: ignore[arg-type]  # narrowed by use_seg
    out = np.zeros((n_views, len(pts)), dtype=bool)
    for v in range(n_views):
        T = np.asarray(T_world_camera[v], dtype=np.float64)
        pc = (pts - T[:3, 3]) @ T[:3, :3]  # R^T (p - t): world to camera
        z = pc[:, 2]
        front = z > 1e-6
        zs = np.where(front, z, 1.0)
        u = np.rint(K[0, 0] * pc[:, 0] / zs + K[0, 2]).astype(np.int64)
        r = np.rint(K[1, 1] * pc[:, 1] / zs + K[1, 2]).astype(np.int64)
        seen = np.zeros(len(pts), dtype=bool)
        for dr in (-1, 0, 1):
            for du in (-1, 0, 1):
                uu, rr = u + du, r + dr
                inside = front & (uu >= 0) & (uu < w) & (rr >= 0) & (rr < h)
                d = np.zeros(len(pts), dtype=np.float64)
                d[inside] = depth[v, rr[inside], uu[inside]]
                ok = inside & (d > 0) & (np.abs(d - z) <= tolerance)
                if use_seg:
                    sid = np.full(len(pts), -2, dtype=np.int64)
                    sid[inside] = segmentation[v, rr[inside], uu[inside]]  # type: ignore[index]  # narrowed by use_seg
                    ok &= sid == np.asarray(object_id)
                seen |= ok
        out[v] = seen
    return out


def point_visibility(points_world: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_camera: np.ndarray,
                     tolerance: float = 0.01, segmentation: np.ndarray | None = None,
                     object_id: np.ndarray | None = None) -> np.ndarray:
    """(P,) bool: the points some view sees."""
    return np.asarray(seen_by_views(points_world, depth, K, T_world_camera, tolerance, segmentation,
                                    object_id).any(axis=0))
