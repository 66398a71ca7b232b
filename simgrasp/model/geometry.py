"""Grasp-frame geometry of the network: approach-view templates, view → rotation, cylinder crops.

Owns `generate_views` (GraspNet's Fibonacci-sphere templates), `viewpoint_to_matrix` (GraspNet
convention, docs/design.md §3: columns x = approach, y = closing, z = height; in-plane angle about x),
`cylinder_candidates` (the points near each grasp centre, independent of the approach) and
`cylinder_query` (the points inside a cylinder along the approach axis, in the grasp frame).
graspnet-baseline approaches along −view (the template points away from the object), and so does
this module: approach = −views[view index].
"""

from __future__ import annotations

import math

import torch

from simgrasp.model.pointnet2 import DEFAULT_CHUNK, first_k_in_mask, gather_points, square_distance


def generate_views(num_view: int, dtype: torch.dtype = torch.float32,
                   device: torch.device | str | None = None) -> torch.Tensor:
    """(V, 3) unit vectors on a Fibonacci sphere: z_i = (2i + 1)/V − 1, azimuth 2π·i·φ, φ = (√5 − 1)/2."""
    phi = (math.sqrt(5.0) - 1.0) / 2.0
    i = torch.arange(num_view, dtype=torch.float64)
    z = (2.0 * i + 1.0) / num_view - 1.0
    r = torch.sqrt((1.0 - z * z).clamp_min(0.0))
    x = r * torch.cos(2.0 * math.pi * i * phi)
    y = r * torch.sin(2.0 * math.pi * i * phi)
    return torch.stack([x, y, z], -1).to(dtype=dtype, device=device)


def viewpoint_to_matrix(approach: torch.Tensor, angle: torch.Tensor | float = 0.0) -> torch.Tensor:
    """Rotations (..., 3, 3) with column x = normalised approach, y ⟂ x in the world xy-plane
    (y = (0, 1, 0) when x is vertical), z = x × y, then rotated by `angle` about x.

    This is graspnetAPI's batch_viewpoint_params_to_matrix: R = [x y z] · R_x(angle).
    """
    x = approach / approach.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    y = torch.stack([-x[..., 1], x[..., 0], torch.zeros_like(x[..., 0])], -1)
    ny = y.norm(dim=-1, keepdim=True)
    vertical = ny < 1e-8
    y = torch.where(vertical, torch.tensor([0.0, 1.0, 0.0], dtype=x.dtype, device=x.device).expand_as(y),
                    y / ny.clamp_min(1e-12))
    z = torch.cross(x, y, dim=-1)
    r2 = torch.stack([x, y, z], -1)
    angle = torch.as_tensor(angle, dtype=x.dtype, device=x.device).expand(x.shape[:-1])
    c, s = torch.cos(angle), torch.sin(angle)
    one, zero = torch.ones_like(c), torch.zeros_like(c)
    r1 = torch.stack([torch.stack([one, zero, zero], -1),
                      torch.stack([zero, c, -s], -1),
                      torch.stack([zero, s, c], -1)], -2)
    return r2 @ r1


def crop_reach2(radius: float, hmin: float, hmaxs: tuple[float, ...] | list[float]) -> float:
    """Squared radius of the ball around a grasp centre that holds every crop cylinder
    (hmin < x < hmax, y² + z² < radius²), with a small margin for round-off."""
    return (radius * radius + max(abs(hmin), max(abs(h) for h in hmaxs)) ** 2) * (1.0 + 1e-4)


@torch.no_grad()
def cylinder_candidates(points: torch.Tensor, centres: torch.Tensor, reach2: float,
                        chunk: int = DEFAULT_CHUNK) -> tuple[torch.Tensor, torch.Tensor]:
    """The points of points (B, N, 3) within squared distance `reach2` of each centre (B, S, 3), all
    of them in index order: (cand (B, S, K) padded with the first one, count (B, S)), K the largest
    count. The list depends on distances only, so it survives a rigid motion of the cloud (the
    training augmentation) and can be computed once per sample (`simgrasp.model.plan`)."""
    s, n = centres.shape[1], points.shape[1]
    step = max(1, chunk // max(n, 1))
    masks = [square_distance(centres[:, j:j + step], points) < reach2 for j in range(0, s, step)]
    kmax = max(1, max(int(m.sum(-1).max()) for m in masks))
    parts = [first_k_in_mask(m, kmax) for m in masks]
    return torch.cat([p[0] for p in parts], 1), torch.cat([p[1] for p in parts], 1)


@torch.no_grad()
def cylinder_query(points: torch.Tensor, centres: torch.Tensor, rot: torch.Tensor, radius: float,
                   hmin: float, hmaxs: tuple[float, ...] | list[float], nsample: int,
                   chunk: int = DEFAULT_CHUNK,
                   candidates: tuple[torch.Tensor, torch.Tensor] | None = None
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """Points of points (B, N, 3) inside, for each centre (B, S, 3) and frame rot (B, S, 3, 3), the
    cylinder hmin < x < hmax, y² + z² < radius² of the grasp frame, for every hmax in `hmaxs`.

    Returns (local (B, S, D, nsample, 3), count (B, S, D)): the first `nsample` points by index in
    grasp-frame coordinates Rᵀ(p − c), padded with the first one; empty cylinders give zeros.

    Two exact stages keep the work on all centre × point pairs to one distance matrix: every
    cylinder lies in the ball of `crop_reach2` around its centre, so the points of that ball (all of
    them, in index order: `cylinder_candidates`, or `candidates` computed before) are gathered first
    and only they are rotated and tested against the cylinders.
    """
    if candidates is None:
        candidates = cylinder_candidates(points, centres, crop_reach2(radius, hmin, hmaxs), chunk)
    cand_all, cand_n_all = candidates
    b, s, _ = centres.shape
    d = len(hmaxs)
    hmax_t = torch.as_tensor(list(hmaxs), dtype=points.dtype, device=points.device)
    step = max(1, chunk // max(cand_all.shape[-1], 1))
    out_local, out_count = [], []
    for j in range(0, s, step):
        c = centres[:, j:j + step]
        r = rot[:, j:j + step]
        sc = c.shape[1]
        cand_n = cand_n_all[:, j:j + step]
        kmax = max(1, int(cand_n.max()))
        cand = cand_all[:, j:j + step, :kmax]
        valid = torch.arange(kmax, device=points.device) < cand_n[..., None]
        rel = gather_points(points, cand) - c[:, :, None, :]  # (b, sc, kmax, 3)
        local = rel @ r  # Rᵀ(p − c) in row-vector form
        radial = local[..., 1] ** 2 + local[..., 2] ** 2 < radius * radius
        base = valid & radial & (local[..., 0] > hmin)
        masks = base[:, :, None, :] & (local[..., 0][:, :, None, :] < hmax_t[:, None])  # (b, sc, D, kmax)
        sel, cnt = first_k_in_mask(masks, nsample)  # positions among the candidates, still in order
        grouped = torch.gather(local[:, :, None].expand(b, sc, d, kmax, 3), 3,
                               sel[..., None].expand(b, sc, d, nsample, 3))
        out_local.append(grouped * (cnt > 0)[..., None, None].to(points.dtype))
        out_count.append(cnt)
    return torch.cat(out_local, 1), torch.cat(out_count, 1)
