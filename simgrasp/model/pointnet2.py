"""PointNet++ in pure PyTorch (no CUDA extensions): sampling, grouping, interpolation and the
GraspNet-1Billion backbone.

Owns farthest point sampling (`fpsample` on the CPU), ball query, grouping by index,
three-nearest-neighbour interpolation, channel-last shared MLPs, set-abstraction (SA) and
feature-propagation (FP) layers, and `PointNet2Backbone` (4 SA layers, 2 FP layers, seeds = SA2
points). Every layer takes its indices precomputed (a neighbour plan, `simgrasp.model.plan`) or
computes them itself, through the same functions.

The operators follow the semantics of the pointnet2 CUDA kernels that graspnet-baseline uses:
FPS starts from point 0; a ball query keeps the first `nsample` points within the radius in index
order and pads with the first one found; three-NN weights are 1/(distance + 1e-8), normalised.
Tensors are channel-last, (B, N, C), so shared MLPs are plain matrix products on the CPU.
All index computations run without autograd; only features carry gradients.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from simgrasp.core.errors import InputError

DEFAULT_CHUNK = 2_000_000  # centre × point pairs per chunk of a distance matrix (bounds memory)


def square_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(B, S, N) squared distances between a (B, S, 3) and b (B, N, 3), via the matrix product."""
    d = (a * a).sum(-1)[:, :, None] + (b * b).sum(-1)[:, None, :] - 2.0 * a @ b.transpose(1, 2)
    return d.clamp_min_(0.0)


@torch.no_grad()
def farthest_point_sample(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """Indices (B, npoint) of a farthest point sampling of xyz (B, N, 3), starting at point 0.

    Deterministic (the CUDA kernel also starts at index 0). CPU tensors go through `fpsample`'s
    vanilla FPS, which is the exact greedy sequence (the brute-force loop's picks, in the input's
    precision), faster than the batched torch loop that other devices keep
    (`_farthest_point_sample_torch`; figures: docs/benchmarks.md, "Training throughput").
    """
    b, n, _ = xyz.shape
    if npoint > n:
        raise InputError(f"farthest_point_sample: npoint={npoint} exceeds the {n} points of the cloud; "
                         "give more points or a smaller config")
    if xyz.device.type != "cpu":
        return _farthest_point_sample_torch(xyz, npoint)
    import fpsample

    pts = xyz.detach().numpy()
    out = np.stack([fpsample.fps_sampling(np.ascontiguousarray(pts[i]), npoint, start_idx=0)
                    for i in range(b)]).astype(np.int64)
    return torch.from_numpy(out.reshape(b, npoint))


@torch.no_grad()
def _farthest_point_sample_torch(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """The same sampling as a torch loop over npoint, vectorised over the batch and the points (for
    devices other than the CPU). Each step is one row gather and one batched mat-vec: with homogeneous
    rows P = [p, |p|², 1] and C = [−2c, 1, |c|²], |p − c|² = P·C."""
    b, n, _ = xyz.shape
    sq = (xyz * xyz).sum(-1, keepdim=True)
    one = torch.ones_like(sq)
    rows = torch.cat([xyz, sq, one], -1)  # (B, N, 5)
    cols = torch.cat([-2.0 * xyz, one, sq], -1).reshape(b * n, 5)
    offset = torch.arange(b, device=xyz.device) * n
    dist = torch.full((b, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
    far = torch.zeros(b, dtype=torch.long, device=xyz.device)
    picks = []
    for _ in range(npoint):
        picks.append(far)
        centre = cols.index_select(0, far + offset)[:, :, None]  # (B, 5, 1)
        torch.minimum(dist, torch.bmm(rows, centre)[..., 0], out=dist)
        far = dist.argmax(-1)
    return torch.stack(picks, 1)


def gather_points(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """points (B, N, C) gathered at idx (B, ...) → (B, ..., C)."""
    b = points.shape[0]
    flat = idx.reshape(b, -1)
    out = points[torch.arange(b, device=points.device)[:, None], flat]
    return out.reshape(*idx.shape, points.shape[-1])


def first_k_in_mask(mask: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """For a boolean (..., N) mask, the indices of the first k True entries along the last dim, padded
    with the first True index; rows with no True entry get index 0. Returns (idx (..., k), count (...)).

    The running count of True entries is non-decreasing, so the j-th True entry is where the count
    first reaches j: one cumulative sum and a binary search per slot (no sort, no top-k).
    """
    n = mask.shape[-1]
    lead = mask.shape[:-1]
    rank = mask.reshape(-1, n).cumsum(-1, dtype=torch.int32)
    targets = torch.arange(1, k + 1, dtype=torch.int32, device=mask.device).expand(rank.shape[0], k)
    idx = torch.searchsorted(rank, targets.contiguous())  # == n where fewer than j entries exist
    count = rank[:, -1].clamp(max=k)
    first = torch.where(idx[:, :1] < n, idx[:, :1], torch.zeros_like(idx[:, :1]))
    idx = torch.where(idx < n, idx, first)
    return idx.reshape(*lead, k), count.reshape(lead).long()


@torch.no_grad()
def ball_query(xyz: torch.Tensor, centres: torch.Tensor, radius: float, nsample: int,
               chunk: int = DEFAULT_CHUNK) -> tuple[torch.Tensor, torch.Tensor]:
    """For each centre (B, S, 3), the first `nsample` points of xyz (B, N, 3) (by index) with squared
    distance < radius², padded with the first one found. Returns (idx (B, S, nsample), count (B, S)).

    Centres are processed in chunks of about `chunk` centre-point pairs to bound memory.
    """
    s = centres.shape[1]
    n = xyz.shape[1]
    step = max(1, chunk // max(n, 1))
    idx_parts, cnt_parts = [], []
    for j in range(0, s, step):
        within = square_distance(centres[:, j:j + step], xyz) < radius * radius
        idx, cnt = first_k_in_mask(within, nsample)
        idx_parts.append(idx)
        cnt_parts.append(cnt)
    return torch.cat(idx_parts, 1), torch.cat(cnt_parts, 1)


@torch.no_grad()
def three_nn_index(unknown: torch.Tensor, known: torch.Tensor) -> torch.Tensor:
    """Indices (B, n, 3) of the 3 nearest known points (B, m, 3) of each unknown point (B, n, 3)."""
    k = min(3, known.shape[1])
    return square_distance(unknown, known).topk(k, dim=-1, largest=False)[1]


@torch.no_grad()
def three_nn(unknown: torch.Tensor, known: torch.Tensor, idx: torch.Tensor | None = None
             ) -> tuple[torch.Tensor, torch.Tensor]:
    """The 3 nearest known points (B, m, 3) of each unknown point (B, n, 3): (distance, idx), (B, n, 3).

    The distances are measured point to point, not read off the distance matrix: |p|² + |q|² − 2p·q
    cancels for (near-)coincident points (an SA3 point that SA4 sampled is at distance 0 from itself,
    which came out as 0 or 2e-4 m depending on the rotation), and a given `idx` (`three_nn_index`
    computed before, `simgrasp.model.plan`) must yield the very same weights after the augmentation."""
    if idx is None:
        idx = three_nn_index(unknown, known)
    return (gather_points(known, idx) - unknown[:, :, None, :]).norm(dim=-1), idx


def three_interpolate(known_features: torch.Tensor, idx: torch.Tensor, dist: torch.Tensor) -> torch.Tensor:
    """Inverse-distance interpolation: Σ_j w_j f[idx_j] with w_j ∝ 1/(d_j + 1e-8), Σ w = 1.

    known_features (B, m, C), idx and dist (B, n, 3) → (B, n, C).
    """
    w = 1.0 / (dist + 1e-8)
    w = w / w.sum(-1, keepdim=True)
    return (gather_points(known_features, idx) * w[..., None].to(known_features.dtype)).sum(-2)


class SharedMLP(nn.Module):
    """Per-point MLP on channel-last tensors (..., C): Linear (no bias) → BatchNorm → ReLU per layer.

    In eval mode each BatchNorm is folded into its Linear (one fused matmul + bias per layer), which
    is the same function and several times cheaper than a separate normalisation pass on the CPU.
    """

    def __init__(self, widths: Sequence[int]) -> None:
        super().__init__()
        if len(widths) < 2:
            raise InputError(f"SharedMLP needs at least an input and an output width, got {list(widths)}")
        self.linears = nn.ModuleList(nn.Linear(a, b, bias=False) for a, b in itertools.pairwise(widths))
        self.norms = nn.ModuleList(nn.BatchNorm1d(b) for b in widths[1:])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead = x.shape[:-1]
        x = x.reshape(-1, x.shape[-1])
        for lin, bn in zip(self.linears, self.norms):
            if self.training or not bn.track_running_stats or bn.running_var is None:
                x = F.relu(bn(lin(x)))
            else:
                scale = bn.weight * torch.rsqrt(bn.running_var + bn.eps)  # type: ignore[operator]  # BatchNorm buffers typed Tensor | Module by torch's stub
                x = F.relu(F.linear(x, lin.weight * scale[:, None], bn.bias - bn.running_mean * scale))  # type: ignore[operator]  # BatchNorm buffers typed Tensor | Module by torch's stub
        return x.reshape(*lead, x.shape[-1])


class SetAbstraction(nn.Module):
    """FPS to `npoint` centres, ball query (radius, nsample), grouped xyz / radius (+ features), MLP,
    max pool over the group."""

    def __init__(self, npoint: int, radius: float, nsample: int, in_dim: int, mlp: Sequence[int]) -> None:
        super().__init__()
        self.npoint, self.radius, self.nsample = npoint, radius, nsample
        self.mlp = SharedMLP([in_dim + 3, *mlp])

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None, fps_idx: torch.Tensor | None = None,
                ball_idx: torch.Tensor | None = None):
        """fps_idx (B, npoint) and ball_idx (B, npoint, nsample): this layer's sampling and grouping
        computed before (`simgrasp.model.plan`); None computes them here."""
        if fps_idx is None:
            fps_idx = farthest_point_sample(xyz, self.npoint)
        new_xyz = gather_points(xyz, fps_idx)
        if ball_idx is None:
            ball_idx, _ = ball_query(xyz, new_xyz, self.radius, self.nsample)
        # Relative coordinates normalised by the radius (graspnet-baseline's normalize_xyz=True).
        grouped = (gather_points(xyz, ball_idx) - new_xyz[:, :, None, :]) / self.radius
        if features is not None:
            grouped = torch.cat([grouped, gather_points(features, ball_idx)], dim=-1)
        return new_xyz, self.mlp(grouped).amax(dim=2), fps_idx


class FeaturePropagation(nn.Module):
    """Three-NN interpolation of coarse features onto finer points, concatenated with the finer
    points' own features (skip link), then an MLP."""

    def __init__(self, widths: Sequence[int]) -> None:
        super().__init__()
        self.mlp = SharedMLP(widths)

    def forward(self, unknown_xyz, known_xyz, unknown_features, known_features,
                idx: torch.Tensor | None = None) -> torch.Tensor:
        """idx: `three_nn_index(unknown_xyz, known_xyz)` computed before (`simgrasp.model.plan`)."""
        dist, idx = three_nn(unknown_xyz, known_xyz, idx)
        interp = three_interpolate(known_features, idx, dist)
        return self.mlp(torch.cat([interp, unknown_features], dim=-1))


class PointNet2Backbone(nn.Module):
    """GraspNet-1Billion's backbone: SA1..SA4 then FP (SA4→SA3) and FP (SA3→SA2); the SA2 points are the
    seeds. Input: xyz (B, N, 3) only (no colour), as in graspnet-baseline."""

    def __init__(self, cfg) -> None:
        super().__init__()
        dims = [0] + [m[-1] for m in cfg.sa_mlps]
        self.sa = nn.ModuleList(
            SetAbstraction(cfg.sa_npoints[i], cfg.sa_radii[i], cfg.sa_nsamples[i], dims[i], cfg.sa_mlps[i])
            for i in range(4)
        )
        fp1_in = dims[4] + dims[3]
        self.fp1 = FeaturePropagation([fp1_in, *cfg.fp_mlps[0]])
        self.fp2 = FeaturePropagation([cfg.fp_mlps[0][-1] + dims[2], *cfg.fp_mlps[1]])

    def forward(self, xyz: torch.Tensor, plan: dict[str, torch.Tensor] | None = None
                ) -> dict[str, torch.Tensor]:
        """plan: the cloud's sampling and neighbour indices (`simgrasp.model.plan.neighbour_plan`,
        e.g. computed by a data-loader worker); None computes each where it is needed."""
        plan = plan or {}
        xs, fs, inds = [xyz], [None], []
        for i, sa in enumerate(self.sa):
            new_xyz, feats, fps_idx = sa(xs[-1], fs[-1], plan.get(f"fps{i}"), plan.get(f"ball{i}"))
            xs.append(new_xyz)
            fs.append(feats)
            inds.append(fps_idx)
        f3 = self.fp1(xs[3], xs[4], fs[3], fs[4], plan.get("nn3"))
        f2 = self.fp2(xs[2], xs[3], fs[2], f3, plan.get("nn2"))
        # SA2's FPS indices refer to SA1's points; map them back to input-point indices.
        seed_inds = torch.gather(inds[0], 1, inds[1])
        return {"seed_xyz": xs[2], "seed_features": f2, "seed_inds": seed_inds}
