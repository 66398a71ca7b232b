"""Neighbour plans: the network with a plan computed ahead is the network without one."""

import numpy as np
import pytest
import torch
from test_model_net import TINY, boxes_scene

from simgrasp.core.errors import InputError
from simgrasp.model import CPU_SMALL, build_model, collate_plans, farthest_point_sample, neighbour_plan
from simgrasp.model.plan import compact_plan
from simgrasp.model.pointnet2 import _farthest_point_sample_torch

torch.set_num_threads(1)


def _step(cfg, points, plan):
    """Outputs and parameter gradients of one training-mode forward + backward along fixed views."""
    model = build_model(cfg, seed=0).train()
    views = torch.arange(cfg.num_seeds).remainder(cfg.num_view).expand(len(points), -1)
    out = model(points, view_index=views, plan=plan)
    loss = sum((v.float() ** 2).mean() for v in out.values() if v.requires_grad)
    loss.backward()
    return out, {n: p.grad.clone() for n, p in model.named_parameters()}


@pytest.mark.parametrize("cfg", [TINY, CPU_SMALL], ids=lambda c: c.name)
def test_plan_computed_ahead_gives_the_same_outputs_and_gradients(cfg):
    # Two different clouds: their crop candidate lists have different lengths, so collating pads one.
    points = torch.stack([boxes_scene(cfg.num_points, seed)[0] for seed in (0, 1)])
    plans = [compact_plan(neighbour_plan(p, cfg), cfg.num_points) for p in points]  # as a loader worker does
    assert plans[0]["crop_cand"].shape[-1] != plans[1]["crop_cand"].shape[-1]
    assert plans[0]["fps0"].dtype == torch.int16
    out_a, grad_a = _step(cfg, points, None)
    out_b, grad_b = _step(cfg, points, collate_plans(plans))
    for k in out_a:
        assert torch.equal(out_a[k], out_b[k]), k
    for k in grad_a:
        assert torch.equal(grad_a[k], grad_b[k]), k
    # the batched plan is the per-cloud plans, stacked
    batched = neighbour_plan(points, cfg)
    for k in ("fps0", "ball1", "nn2", "crop_count"):
        assert torch.equal(batched[k], collate_plans(plans)[k]), k


def test_a_plan_of_another_cloud_is_refused():
    pts = boxes_scene(TINY.num_points, 0)[0][None]
    plan = collate_plans([neighbour_plan(pts[0], CPU_SMALL)])  # other sizes
    with pytest.raises(InputError, match="plan"):
        build_model(TINY, seed=0)(pts, plan=plan)


def test_fpsample_is_the_exact_greedy_sequence_and_matches_the_torch_loop():
    g = torch.Generator().manual_seed(4)
    x = torch.rand(2, 3000, 3, generator=g, dtype=torch.float64)
    fast = farthest_point_sample(x, 300)
    assert torch.equal(fast, _farthest_point_sample_torch(x, 300))  # float64: no round-off ties
    # every pick is the point farthest from the picks before it
    for b in range(2):
        pts = x[b].numpy()
        idx = fast[b].numpy()
        d = np.full(len(pts), np.inf)
        for j in range(1, 300):
            d = np.minimum(d, ((pts - pts[idx[j - 1]]) ** 2).sum(1))
            assert d[idx[j]] == d.max()


def test_plans_survive_the_rigid_augmentation():
    # FPS, ball query, three-NN and the crop candidates depend on distances only (FPS starts at 0).
    cfg = TINY
    pts = boxes_scene(cfg.num_points, 3)[0].double()
    a = 0.4
    R = torch.tensor([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]],
                     dtype=torch.float64) @ torch.diag(torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64))
    moved = pts @ R.T + torch.tensor([0.01, -0.02, 0.3], dtype=torch.float64)
    p0, p1 = neighbour_plan(pts, cfg), neighbour_plan(moved, cfg)
    for k in p0:
        assert torch.equal(p0[k], p1[k]), k
