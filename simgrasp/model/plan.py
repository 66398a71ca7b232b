"""Neighbour plans: every index the network computes from a cloud's geometry alone, computed ahead.

Owns `neighbour_plan` (points -> the plan), `collate_plans` (per-sample plans -> a batch) and
`compact_plan` (a small-integer copy for caches). A plan holds indices only, for a cloud of the network config
`cfg`:

* ``fps{i}`` (B, npoint_i): SA layer i's farthest point sampling of its input points (level 0 = the
  cloud, level i + 1 = the points level i sampled), and ``ball{i}`` (B, npoint_i, nsample_i) its
  ball query;
* ``nn3`` (B, n_3, 3), ``nn2`` (B, n_2, 3): the three nearest SA4 points of each SA3 point and SA3
  points of each SA2 point (the feature propagation; the distances are measured in the forward pass);
* ``crop_cand`` (B, S, K), ``crop_count`` (B, S): the cloud points within reach of each seed's crop
  cylinders (`simgrasp.model.geometry.cylinder_candidates`), whatever the approach.

`GraspNet.forward(points, plan=...)` uses a given plan instead of computing these itself; without
one it computes exactly this plan through the same functions, so the outputs and gradients are the
same either way (tested). Why: the plan is 40-50 % of a cpu-config forward pass, it can be built by a
data-loader worker beside the training step, and it depends on distances only (FPS starts at index 0),
so the rigid flip and rotation augmentation leaves it unchanged: a sample whose point subset is fixed
can reuse its plan every epoch (`simgrasp.data.plans`). Under a rotation the coordinates are rounded
anew, so a reused plan can differ from a fresh one at exact floating-point ties; `scripts/bench_train.py`
counts how often.
"""

from __future__ import annotations

import numpy as np
import torch

from simgrasp.model.config import NetConfig
from simgrasp.model.geometry import crop_reach2, cylinder_candidates
from simgrasp.model.pointnet2 import ball_query, farthest_point_sample, gather_points, three_nn_index

# Keys of a plan; crop_cand's last axis is padded per batch, every other shape is fixed by the config.
PLAN_KEYS = ("fps0", "fps1", "fps2", "fps3", "ball0", "ball1", "ball2", "ball3", "nn3", "nn2",
             "crop_cand", "crop_count")


@torch.no_grad()
def neighbour_plan(points: torch.Tensor, cfg: NetConfig) -> dict[str, torch.Tensor]:
    """The plan (see the module docstring) of points (B, N, 3) or (N, 3) (then without the batch axis)."""
    single = points.dim() == 2
    xyz = points[None] if single else points
    plan: dict[str, torch.Tensor] = {}
    levels = [xyz]
    for i in range(4):
        fps = farthest_point_sample(levels[i], cfg.sa_npoints[i])
        new_xyz = gather_points(levels[i], fps)
        plan[f"fps{i}"] = fps
        plan[f"ball{i}"] = ball_query(levels[i], new_xyz, cfg.sa_radii[i], cfg.sa_nsamples[i])[0]
        levels.append(new_xyz)
    plan["nn3"] = three_nn_index(levels[3], levels[4])
    plan["nn2"] = three_nn_index(levels[2], levels[3])
    reach2 = crop_reach2(cfg.cylinder_radius, cfg.cylinder_hmin, cfg.depths)
    plan["crop_cand"], plan["crop_count"] = cylinder_candidates(xyz, levels[2], reach2, cfg.crop_chunk)
    if single:
        return {k: v[0] for k, v in plan.items()}
    return plan


def compact_plan(plan: dict[str, torch.Tensor], num_points: int) -> dict[str, torch.Tensor]:
    """A copy of a single cloud's plan in the smallest integer type that holds `num_points` indices,
    with crop_cand cut to its largest count (for caches: about 4x less memory than int64)."""
    dtype = torch.int16 if num_points <= np.iinfo(np.int16).max else torch.int32
    out = {k: v.to(dtype) for k, v in plan.items()}
    out["crop_cand"] = out["crop_cand"][..., : max(1, int(plan["crop_count"].max()))].clone()
    return out


def collate_plans(plans: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Stack single-cloud plans into a batch (int64); crop_cand is padded with index 0 to the batch's
    longest list (padding is never read: crop_count bounds it)."""
    out = {k: torch.stack([p[k].long() for p in plans]) for k in PLAN_KEYS if k != "crop_cand"}
    k = max(p["crop_cand"].shape[-1] for p in plans)
    cand = torch.zeros(len(plans), *plans[0]["crop_cand"].shape[:-1], k, dtype=torch.long)
    for i, p in enumerate(plans):
        cand[i, ..., : p["crop_cand"].shape[-1]] = p["crop_cand"]
    out["crop_cand"] = cand
    return out
