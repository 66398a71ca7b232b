"""GraspNet-1Billion's heads: ApproachNet, CloudCrop, OperationNet and ToleranceNet (channel-last).

Owns the per-seed heads. Layouts (B batch, S seeds, V views, D depths, A angles, K bins):
ApproachNet → objectness (B, S, 2), view logits (B, S, V, K_view); CloudCrop → crop features
(B, S, D, C) from the raw points inside the cylinders along the chosen approach (xyz only, as in
graspnet-baseline, so stage 2 does not back-propagate into the backbone); OperationNet → score
(B, S, D, A, K_score), angle class (B, S, D, A), width (B, S, D, A, K_width); ToleranceNet →
(B, S, D, A, K_tol). Differences from graspnet-baseline, on purpose: regression outputs are bins,
so ApproachNet's last layer maps the hidden width to 2 + V·K directly (graspnet's
(2+V)×(2+V) third layer would be (2+V·K)² here), and crop coordinates are divided by the
cylinder radius (like the backbone's normalised groups).
"""

from __future__ import annotations

import torch
from torch import nn

from simgrasp.model.config import NetConfig
from simgrasp.model.geometry import cylinder_query
from simgrasp.model.pointnet2 import SharedMLP


class ApproachNet(nn.Module):
    """Objectness (2 classes) and V binned view scores per seed."""

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        self.num_view, self.k = cfg.num_view, cfg.view_bins.num
        self.mlp = SharedMLP([cfg.seed_feature_dim, cfg.approach_hidden, cfg.approach_hidden])
        self.out = nn.Linear(cfg.approach_hidden, 2 + self.num_view * self.k)

    def forward(self, seed_features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.out(self.mlp(seed_features))
        b, s, _ = h.shape
        return h[..., :2], h[..., 2:].reshape(b, s, self.num_view, self.k)


class CloudCrop(nn.Module):
    """Cylinder crops along each seed's approach at the D depths, rotated into the grasp frame, through
    a shared MLP and max-pooled: (B, S, D, C)."""

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.mlp = SharedMLP([3, *cfg.crop_mlp])

    def forward(self, points: torch.Tensor, seed_xyz: torch.Tensor, rot: torch.Tensor,
                candidates: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
        """candidates: the seeds' crop candidate lists computed before (`simgrasp.model.plan`)."""
        c = self.cfg
        local, _ = cylinder_query(points, seed_xyz, rot, c.cylinder_radius, c.cylinder_hmin, c.depths,
                                  c.crop_nsample, chunk=c.crop_chunk, candidates=candidates)
        return self.mlp(local / c.cylinder_radius).amax(dim=3)


class OperationNet(nn.Module):
    """Per depth and in-plane angle: binned grasp score, angle-class logit, binned width."""

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        self.a, self.ks, self.kw = cfg.num_angle, cfg.score_bins.num, cfg.width_bins.num
        self.mlp = SharedMLP([cfg.crop_mlp[-1], cfg.op_hidden, cfg.op_hidden])
        self.out = nn.Linear(cfg.op_hidden, self.a * (self.ks + 1 + self.kw))

    def forward(self, crop: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        h = self.out(self.mlp(crop))
        lead = h.shape[:-1]
        a, ks, kw = self.a, self.ks, self.kw
        score = h[..., : a * ks].reshape(*lead, a, ks)
        angle = h[..., a * ks: a * ks + a]
        width = h[..., a * ks + a:].reshape(*lead, a, kw)
        return score, angle, width


class ToleranceNet(nn.Module):
    """Per depth and in-plane angle: binned grasp tolerance (GraspNet's robustness to perturbation)."""

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        self.a, self.k = cfg.num_angle, cfg.tolerance_bins.num
        self.mlp = SharedMLP([cfg.crop_mlp[-1], cfg.op_hidden, cfg.op_hidden])
        self.out = nn.Linear(cfg.op_hidden, self.a * self.k)

    def forward(self, crop: torch.Tensor) -> torch.Tensor:
        h = self.out(self.mlp(crop))
        return h.reshape(*h.shape[:-1], self.a, self.k)
