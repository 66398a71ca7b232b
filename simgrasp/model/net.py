"""The GraspNet-1Billion baseline network (Fang et al., CVPR 2020) with binned heads.

Owns `GraspNet`: backbone → ApproachNet → choice of approach (argmax of the decoded view scores,
or a given view index, e.g. the label's view during training) → CloudCrop → OperationNet and
ToleranceNet. `forward` returns a dict of tensors; `simgrasp.model.decode.decode_grasps` turns it into
GraspGroup rows.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from simgrasp.core.errors import InputError
from simgrasp.model.bins import decode_bins
from simgrasp.model.config import NetConfig
from simgrasp.model.geometry import generate_views, viewpoint_to_matrix
from simgrasp.model.heads import ApproachNet, CloudCrop, OperationNet, ToleranceNet
from simgrasp.model.pointnet2 import PointNet2Backbone

OUTPUT_KEYS = (
    "seed_xyz",  # (B, S, 3) seed points (grasp centres)
    "seed_inds",  # (B, S) long, indices of the seeds in the input cloud
    "objectness_logits",  # (B, S, 2), class 1 = on an object
    "view_logits",  # (B, S, V, K_view)
    "view_score",  # (B, S, V) decoded (expected) view scores
    "view_index",  # (B, S) long, the chosen view
    "approach",  # (B, S, 3) unit approach vector = −views[view_index]
    "approach_rot",  # (B, S, 3, 3) grasp frame of the approach at in-plane angle 0
    "score_logits",  # (B, S, D, A, K_score)
    "angle_logits",  # (B, S, D, A)
    "width_logits",  # (B, S, D, A, K_width)
    "tolerance_logits",  # (B, S, D, A, K_tol)
)


class GraspNet(nn.Module):
    """GraspNet-1Billion's baseline in pure PyTorch; `cfg` sets every size (see `config`)."""

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.backbone = PointNet2Backbone(cfg)
        self.approach = ApproachNet(cfg)
        self.crop = CloudCrop(cfg)
        self.operation = OperationNet(cfg)
        self.tolerance = ToleranceNet(cfg)
        # Template views are a buffer so they follow .to(device) and live in checkpoints.
        self.register_buffer("views", generate_views(cfg.num_view), persistent=False)

    def forward(self, points: torch.Tensor, view_index: torch.Tensor | None = None,
                view_fn: Callable[[dict[str, torch.Tensor]], torch.Tensor] | None = None,
                plan: dict[str, torch.Tensor] | None = None) -> dict[str, torch.Tensor]:
        """points (B, N, 3) in metres; view_index (B, S) long overrides the predicted approach (training
        can crop along the labeled view, as graspnet-baseline matches labels to a view). view_fn: called
        after ApproachNet with the outputs so far (seed_xyz, seed_inds, view_score, ...; the seeds are
        only known then) and returns the (B, S) view index to crop along (the training loop's label
        views, `simgrasp.data.label_view_index`); ignored when view_index is given. plan: the
        clouds' sampling and neighbour indices computed before (`simgrasp.model.plan`, batched with
        `collate_plans`); the outputs are the same as without it."""
        if points.dim() != 3 or points.shape[-1] != 3:
            raise InputError(f"points must have shape (B, N, 3), got {tuple(points.shape)}")
        if points.shape[1] < self.cfg.sa_npoints[0]:
            raise InputError(f"the cloud has {points.shape[1]} points, config {self.cfg.name!r} needs at "
                             f"least {self.cfg.sa_npoints[0]} (it expects {self.cfg.num_points})")
        if plan is not None:
            self._check_plan(points, plan)
        out = dict(self.backbone(points, plan))
        objectness, view_logits = self.approach(out["seed_features"])
        view_score = decode_bins(view_logits, self.cfg.view_bins)
        if view_index is None and view_fn is not None:
            view_index = view_fn({**out, "objectness_logits": objectness, "view_score": view_score})
        if view_index is None:
            view_index = view_score.detach().argmax(-1)
        elif view_index.shape != view_score.shape[:2]:
            raise InputError(f"view_index has shape {tuple(view_index.shape)}, expected "
                             f"{tuple(view_score.shape[:2])} (batch, seeds)")
        approach = -self.views.to(points.dtype)[view_index.long()]  # type: ignore[index]  # a registered buffer: torch's stub types it Tensor | Module
        rot = viewpoint_to_matrix(approach)
        crop = self.crop(points, out["seed_xyz"], rot,
                         None if plan is None else (plan["crop_cand"], plan["crop_count"]))
        score, angle, width = self.operation(crop)
        out.update(
            objectness_logits=objectness,
            view_logits=view_logits,
            view_score=view_score,
            view_index=view_index,
            approach=approach,
            approach_rot=rot,
            score_logits=score,
            angle_logits=angle,
            width_logits=width,
            tolerance_logits=self.tolerance(crop),
        )
        return out

    def set_crop_nsample(self, nsample: int) -> None:
        """Crop `nsample` points per cylinder from now on (the crop MLP's weights fit any count)."""
        if int(nsample) < 1:
            raise InputError(f"crop nsample {nsample} must be >= 1")
        self.cfg = self.cfg.with_(crop_nsample=int(nsample))
        self.crop.cfg = self.cfg

    def _check_plan(self, points: torch.Tensor, plan: dict[str, torch.Tensor]) -> None:
        b, n = points.shape[:2]
        want = {"fps0": (b, self.cfg.sa_npoints[0]), "crop_count": (b, self.cfg.num_seeds)}
        for k, shape in want.items():
            if k not in plan or tuple(plan[k].shape) != shape:
                got = tuple(plan[k].shape) if k in plan else None
                raise InputError(f"plan[{k!r}] has shape {got}, expected {shape} for config "
                                 f"{self.cfg.name!r}; "
                                 "build the plan with simgrasp.model.plan.neighbour_plan on these points")
        if int(plan["fps0"].max()) >= n:
            raise InputError(f"the plan indexes point {int(plan['fps0'].max())} of a {n}-point cloud; it was "
                             "built for another cloud")


def build_model(cfg: NetConfig | str, seed: int | None = None, device: torch.device | str | None = None) -> GraspNet:
    """A GraspNet for `cfg` (or its name), its weights initialised from `seed` through a local
    torch.Generator state (the global RNG is restored afterwards)."""
    from simgrasp.model.config import get_config

    cfg = get_config(cfg) if isinstance(cfg, str) else cfg
    if seed is None:
        model = GraspNet(cfg)
    else:
        # nn.Module initialisers draw from the global generator; fork it so callers' state is untouched.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            model = GraspNet(cfg)
    return model.to(device) if device is not None else model
