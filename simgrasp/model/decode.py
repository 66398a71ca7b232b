"""Network outputs → grasps in graspnetAPI's GraspGroup layout (17 floats a row, docs/design.md §3).

Owns `decode_grasps`, following graspnet-baseline's pred_decode (test.py): keep seeds classified as
objects; per depth, the in-plane angle is the argmax angle class and the score, width and tolerance
are read at that angle; the depth with the highest score wins; the grasp's score is then score ×
tolerance / max tolerance (graspnet divides by GRASP_MAX_TOLERANCE = 0.05 m, here the tolerance bins'
top), so a grasp that stays good under larger perturbations ranks higher; `view_weight` multiplies it
by the chosen view's predicted view score as well. Rotation: x = approach,
in-plane angle = class·π/A about x (viewpoint_to_matrix), translation = seed point, height 0.02 m,
object_id −1. `use_tolerance=False` ranks by the score head alone.

`min_grasps`: when fewer seeds than that pass the objectness filter (an undertrained network whose
objectness probabilities sit just under 0.5 everywhere), the `min_grasps` seeds with the highest
objectness probability × grasp score are returned instead, with that product as their score, rather
than no grasp at all. The evaluation then judges them like any other grasps; 0 (the default) is
graspnet-baseline's behaviour.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import torch

from simgrasp.core.errors import InputError
from simgrasp.model.bins import decode_bins
from simgrasp.model.config import NetConfig
from simgrasp.model.geometry import viewpoint_to_matrix

GRASP_HEIGHT = 0.02  # m, graspnet-baseline's fixed finger height


@torch.no_grad()
def decode_grasps(outputs: dict[str, torch.Tensor], cfg: NetConfig, topk: int | None = None,
                  batch_index: int = 0, mode: Literal["expected", "argmax"] = "expected",
                  width_scale: float = 1.0, objectness_only: bool = True, min_grasps: int = 0,
                  use_tolerance: bool = True, view_weight: bool = False) -> np.ndarray:
    """(N, 17) float64 GraspGroup rows for cloud `batch_index`, sorted by score (highest first).

    topk: keep the best `topk` (None = all). mode: how score and width bins are decoded.
    width_scale: multiplies the decoded width (graspnet-baseline uses 1.2 on its labels' widths);
    widths are clipped to the width bins' range afterwards. objectness_only: drop seeds whose
    objectness argmax is "background" (graspnet-baseline does). min_grasps: see the module docstring.
    view_weight: also multiply the score by the seed's predicted view score at its chosen view
    (ApproachNet's estimate of how graspable the seed is from that approach; graspnet-baseline does not).
    """
    if "score_logits" not in outputs:
        raise InputError("outputs lack 'score_logits'; pass the dict returned by GraspNet.forward")
    b = batch_index
    angle_logits = outputs["angle_logits"][b]  # (S, D, A)
    s, _, a = angle_logits.shape
    angle_cls = angle_logits.argmax(-1)  # (S, D)
    score = decode_bins(outputs["score_logits"][b], cfg.score_bins, mode)  # (S, D, A)
    width = decode_bins(outputs["width_logits"][b], cfg.width_bins, mode)
    score = score.gather(-1, angle_cls[..., None])[..., 0]  # (S, D)
    width = width.gather(-1, angle_cls[..., None])[..., 0]
    best_depth = score.argmax(-1)  # (S,): chosen on the score alone, as graspnet-baseline does
    pick = best_depth[:, None]
    score = score.gather(1, pick)[:, 0]
    if use_tolerance:
        tol = decode_bins(outputs["tolerance_logits"][b], cfg.tolerance_bins, mode)  # (S, D, A), m
        tol = tol.gather(-1, angle_cls[..., None])[..., 0].gather(1, pick)[:, 0]
        score = score * tol / cfg.tolerance_bins.high
    if view_weight:  # x the predicted view score of the chosen approach (how graspable the seed is from it)
        vs = outputs["view_score"][b].gather(1, outputs["view_index"][b].long()[:, None])[:, 0]
        score = score * vs.to(score.dtype).clamp(min=0.0)
    width = (width.gather(1, pick)[:, 0] * width_scale).clamp(cfg.width_bins.low, cfg.width_bins.high)
    angle = angle_cls.gather(1, pick)[:, 0].to(score.dtype) * (math.pi / a)
    depth = torch.as_tensor(cfg.depths, dtype=score.dtype, device=score.device)[best_depth]
    # Rows are assembled in float64 so that constants (height 0.02, depths) are exact.
    score, width, angle, depth = score.double(), width.double(), angle.double(), depth.double()
    rot = viewpoint_to_matrix(outputs["approach"][b].double(), angle)  # (S, 3, 3)
    t = outputs["seed_xyz"][b].double()
    rows = torch.cat([
        score[:, None], width[:, None], torch.full_like(score[:, None], GRASP_HEIGHT), depth[:, None],
        rot.reshape(s, 9), t, torch.full_like(score[:, None], -1.0),
    ], dim=1)
    if objectness_only:
        obj_logits = outputs["objectness_logits"][b]
        keep = obj_logits.argmax(-1) == 1
        if int(keep.sum()) < min_grasps:
            p_obj = torch.softmax(obj_logits.double(), -1)[:, 1]
            rows[:, 0] = rows[:, 0] * p_obj
            keep = torch.zeros_like(keep)
            keep[torch.argsort(rows[:, 0], descending=True, stable=True)[:min_grasps]] = True
        rows = rows[keep]
    order = torch.argsort(rows[:, 0], descending=True, stable=True)
    if topk is not None:
        order = order[:topk]
    return rows[order].cpu().numpy()


def decode_grasps_batch(outputs: dict[str, torch.Tensor], cfg: NetConfig, topk: int | None = None,
                        **kwargs) -> list[np.ndarray]:
    """`decode_grasps` for every cloud of the batch."""
    return [decode_grasps(outputs, cfg, topk, batch_index=i, **kwargs)
            for i in range(outputs["seed_xyz"].shape[0])]
