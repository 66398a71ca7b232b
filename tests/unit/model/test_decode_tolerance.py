"""Decoding multiplies the grasp score by the predicted tolerance (graspnet-baseline's test-time rule)."""

import numpy as np
import pytest
import torch

from simgrasp.model import decode_grasps, get_config


def _outputs(cfg, score_bin, tol_bin, best_depth):
    """Two seeds; per seed one (depth, angle 0) cell holds score bin `score_bin[i]`, tolerance bin
    `tol_bin[i]`; every other cell scores bin 0 (0.0). Logits are one-hot enough that decoding by
    expectation returns the bin centres to 1e-6."""
    S, D, A = 2, len(cfg.depths), cfg.num_angle
    big = 40.0

    def onehot(shape, k, idx):
        x = torch.zeros(*shape, k)
        x[..., 0] = big
        for (s, d, a), b in idx.items():
            x[0, s, d, a] = 0.0
            x[0, s, d, a, b] = big
        return x

    cells = {(i, best_depth[i], 0): score_bin[i] for i in range(S)}
    tols = {(i, best_depth[i], 0): tol_bin[i] for i in range(S)}
    angle = torch.zeros(1, S, D, A)
    angle[..., 0] = big  # angle class 0 everywhere
    return {
        "angle_logits": angle,
        "score_logits": onehot((1, S, D, A), cfg.score_bins.num, cells),
        "width_logits": onehot((1, S, D, A), cfg.width_bins.num, {}),
        "tolerance_logits": onehot((1, S, D, A), cfg.tolerance_bins.num, tols),
        "approach": torch.tensor([[[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]]]),
        "seed_xyz": torch.tensor([[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]]),
        "objectness_logits": torch.tensor([[[0.0, 5.0], [0.0, 5.0]]]),
    }


def test_tolerance_reorders_grasps():
    """Seed 0: score 0.9, tolerance 0.01 m; seed 1: score 0.6, tolerance 0.05 m (the bins' top).
    With tolerance: 0.9 * 0.01/0.05 = 0.18 < 0.6 * 1.0 = 0.6, so seed 1 ranks first; without it seed 0."""
    cfg = get_config("cpu")
    sc = cfg.score_bins.centres()
    tc = cfg.tolerance_bins.centres()
    s0, s1 = sc.index(pytest.approx(0.9)), sc.index(pytest.approx(0.6))
    t0, t1 = tc.index(pytest.approx(0.01)), tc.index(pytest.approx(0.05))
    out = _outputs(cfg, (s0, s1), (t0, t1), best_depth=(2, 1))
    rows = decode_grasps(out, cfg)
    np.testing.assert_allclose(rows[:, 0], [0.6, 0.18], atol=1e-5)
    np.testing.assert_allclose(rows[:, 13], [0.1, 0.0])  # translation x: seed 1 first
    # The depth is chosen by the score alone (seed 0's best cell is depth index 2 = 0.03 m).
    np.testing.assert_allclose(rows[:, 3], [cfg.depths[1], cfg.depths[2]])
    plain = decode_grasps(out, cfg, use_tolerance=False)
    np.testing.assert_allclose(plain[:, 0], [0.9, 0.6], atol=1e-5)
    np.testing.assert_allclose(plain[:, 13], [0.0, 0.1])


def test_view_weight_multiplies_by_the_chosen_views_score():
    """view_weight: seed 0 (score 0.9) was chosen from a view scored 0.2, seed 1 (score 0.6) from one
    scored 1.0, so 0.9 * 0.2 = 0.18 < 0.6 and seed 1 ranks first; without it seed 0 does."""
    cfg = get_config("cpu")
    sc = cfg.score_bins.centres()
    s0, s1 = sc.index(pytest.approx(0.9)), sc.index(pytest.approx(0.6))
    out = _outputs(cfg, (s0, s1), (5, 5), best_depth=(0, 0))
    view_score = torch.zeros(1, 2, cfg.num_view)
    view_score[0, 0, 3], view_score[0, 1, 7] = 0.2, 1.0
    out.update(view_score=view_score, view_index=torch.tensor([[3, 7]]))
    rows = decode_grasps(out, cfg, use_tolerance=False, view_weight=True)
    np.testing.assert_allclose(rows[:, 0], [0.6, 0.18], atol=1e-5)
    np.testing.assert_allclose(rows[:, 13], [0.1, 0.0])
    assert decode_grasps(out, cfg, use_tolerance=False)[0, 13] == 0.0
