"""The candidate grid's geometry: Fibonacci approach views, grasp rotations, surface point sampling.

Rotation convention (graspnetAPI's labels, docs/design.md §3): for a view direction `v` (a point on the
unit sphere around the grasp point), the approach is `x = -v`, i.e. the gripper comes from the view
towards the point and into the object. The closing axis at angle 0 is horizontal in the object frame,
`y0 = normalise(-x_y, x_x, 0)` (`(0, 1, 0)` when x is vertical), `z0 = x cross y0`, and the in-plane
angle `a` turns (y0, z0) about x: `R = [x, y0, z0] @ Rx(a)`. Columns of R are the grasp axes
(x approach, y closing, z height) in the object frame.
"""

from __future__ import annotations

import numpy as np
import trimesh

from simgrasp.core.errors import InputError, MeshError

GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def fibonacci_views(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere (the Fibonacci lattice GraspNet uses)."""
    if n < 1:
        raise InputError(f"fibonacci_views: n = {n}; ask for at least one view")
    i = np.arange(n, dtype=np.float64)
    z = (2.0 * i + 1.0) / n - 1.0
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = 2.0 * np.pi * GOLDEN * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def approach_rotations(approach: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(V, A, 3, 3) rotations with x = approach[v] and the in-plane angle angles[a] about x."""
    x = np.asarray(approach, dtype=np.float64)
    x = x / np.linalg.norm(x, axis=1, keepdims=True)
    y0 = np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1)
    n = np.linalg.norm(y0, axis=1)
    vertical = n < 1e-12
    y0[vertical] = (0.0, 1.0, 0.0)
    y0 /= np.where(vertical, 1.0, n)[:, None]
    z0 = np.cross(x, y0)
    c = np.cos(np.asarray(angles, dtype=np.float64))[None, :, None]
    s = np.sin(np.asarray(angles, dtype=np.float64))[None, :, None]
    y = c * y0[:, None, :] + s * z0[:, None, :]
    z = -s * y0[:, None, :] + c * z0[:, None, :]
    xx = np.broadcast_to(x[:, None, :], y.shape)
    return np.stack([xx, y, z], axis=-1)


def view_rotations(n_views: int, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(views (V, 3), R (V, A, 3, 3)) of the grid: approach = -view (graspnetAPI)."""
    views = fibonacci_views(n_views)
    return views, approach_rotations(-views, angles)


def farthest_point_order(points: np.ndarray, count: int, rng: np.random.Generator,
                         min_spacing: float | None = None) -> np.ndarray:
    """Indices of a farthest-point subsample (up to `count`), starting at a random point.

    Each prefix of the order is itself an even subsample, so a coarser set is a prefix of a finer one.
    With `min_spacing`, stops before adding a point closer than that to the ones already chosen.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    count = min(int(count), n)
    order = np.empty(count, dtype=np.int64)
    order[0] = int(rng.integers(n))
    d2 = np.sum((pts - pts[order[0]]) ** 2, axis=1)
    k = 1
    lim2 = None if min_spacing is None else float(min_spacing) ** 2
    while k < count:
        j = int(np.argmax(d2))
        if lim2 is not None and d2[j] < lim2:
            break
        order[k] = j
        np.minimum(d2, np.sum((pts - pts[j]) ** 2, axis=1), out=d2)
        k += 1
    return order[:k]


def dense_surface_sample(mesh: trimesh.Trimesh, spacing: float, rng: np.random.Generator,
                         what: str, oversample: float = 6.0, cap: int = 400_000) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted random surface points and their face normals, about `oversample` per spacing^2."""
    area = float(mesh.area)
    if not area > 0:
        raise MeshError(f"{what}: collision mesh has zero surface area; check the library object")
    n = int(min(cap, max(256, oversample * area / spacing**2)))
    pts, face = trimesh.sample.sample_surface(mesh, n, seed=rng)
    return np.asarray(pts, dtype=np.float64), np.asarray(mesh.face_normals[face], dtype=np.float64)


def even_surface_samples(mesh: trimesh.Trimesh, spacing: float, rng: np.random.Generator, what: str,
                         max_count: int = 50_000) -> np.ndarray:
    """Surface points about `spacing` apart (farthest-point subsample of a dense random sample)."""
    dense, _ = dense_surface_sample(mesh, spacing, rng, what, oversample=4.0)
    return dense[farthest_point_order(dense, max_count, rng, min_spacing=spacing)]


def sharp_feature_samples(mesh: trimesh.Trimesh, spacing: float, angle_deg: float = 20.0) -> np.ndarray:
    """Vertices and points every `spacing` along edges sharper than `angle_deg`: corners and edges are
    where an object pokes into a box between surface samples, so collision tests add them."""
    out = [np.asarray(mesh.vertices, dtype=np.float64)]
    sharp = np.asarray(mesh.face_adjacency_angles) > np.radians(angle_deg)
    if sharp.any():
        e = np.asarray(mesh.face_adjacency_edges)[sharp]
        a, b = mesh.vertices[e[:, 0]], mesh.vertices[e[:, 1]]
        n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / spacing).astype(int))
        k = np.repeat(np.arange(len(e)), n)
        f = (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n) + 0.5) / np.repeat(n, n)
        out.append(a[k] + f[:, None] * (b[k] - a[k]))
    return np.concatenate(out)


def collision_samples(mesh: trimesh.Trimesh, spacing: float, coarse_spacing: float, rng: np.random.Generator,
                      what: str) -> tuple[np.ndarray, np.ndarray]:
    """(fine, coarse) collision samples: even surface points plus sharp features at each spacing."""
    fine_surface = even_surface_samples(mesh, spacing, rng, what)
    coarse_surface = fine_surface[farthest_point_order(fine_surface, len(fine_surface), rng,
                                                       min_spacing=coarse_spacing)]
    fine = np.concatenate([fine_surface, sharp_feature_samples(mesh, spacing)])
    coarse = np.concatenate([coarse_surface, sharp_feature_samples(mesh, coarse_spacing)])
    return fine, coarse
