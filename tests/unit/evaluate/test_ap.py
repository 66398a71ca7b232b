"""Analytic AP on hand-computed fixtures: precision@k (fewer than 50 grasps, collisions), NMS, selection."""

from __future__ import annotations

import numpy as np
import pytest

from simgrasp.candidates.config import GRASPNET_FRICTION
from simgrasp.core.grasp import GraspSet
from simgrasp.evaluate.ap import ap_summary, grasp_nms, precision_at_k, select_top


def _grasps(t, score, R=None) -> GraspSet:
    t = np.asarray(t, dtype=float).reshape(-1, 3)
    n = len(t)
    R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy() if R is None else np.asarray(R)
    return GraspSet(np.asarray(score, float), np.full(n, 0.05), np.full(n, 0.02), np.full(n, 0.02), R, t,
                    np.full(n, -1))


def test_precision_fewer_than_k_divides_by_k():
    # 3 grasps: mu 0.2, collision (-1), mu 0.6; top_k = 5.
    p = precision_at_k(np.array([0.2, -1.0, 0.6]), GRASPNET_FRICTION, 5)
    # mu = 0.2 column: hits 1,1,1,1,1 -> 1/1, 1/2, 1/3, 1/4, 1/5
    np.testing.assert_allclose(p[:, 0], [1, 1 / 2, 1 / 3, 1 / 4, 1 / 5])
    # mu = 0.6 and above: hits 1,1,2,2,2
    for m in range(2, 6):
        np.testing.assert_allclose(p[:, m], [1, 1 / 2, 2 / 3, 2 / 4, 2 / 5])
    # mu = 0.4: like 0.2
    np.testing.assert_allclose(p[:, 1], p[:, 0])


def test_ap_hand_computed():
    p = precision_at_k(np.array([0.2, -1.0, 0.6]), GRASPNET_FRICTION, 5)
    # AP = mean over k and mu: two columns of (1 + 1/2 + 1/3 + 1/4 + 1/5) / 5, four of (1 + 1/2 + 2/3 + 1/2 + 2/5) / 5
    a = (1 + 1 / 2 + 1 / 3 + 1 / 4 + 1 / 5) / 5
    b = (1 + 1 / 2 + 2 / 3 + 1 / 2 + 2 / 5) / 5
    s = ap_summary(p[None], GRASPNET_FRICTION)
    assert s["AP"] == pytest.approx(100 * (2 * a + 4 * b) / 6)
    assert s["AP_0.4"] == pytest.approx(100 * a)
    assert s["AP_0.8"] == pytest.approx(100 * b)


def test_ap_top50_with_no_grasps_and_all_collisions():
    assert np.all(precision_at_k(np.zeros(0), GRASPNET_FRICTION, 50) == 0)
    assert np.all(precision_at_k(np.full(60, -1.0), GRASPNET_FRICTION, 50) == 0)
    p = precision_at_k(np.full(60, 0.4), GRASPNET_FRICTION, 50)  # more than 50 grasps: only the first 50 count
    assert p.shape == (50, 6) and np.all(p[:, 0] == 0) and np.all(p[:, 1:] == 1)
    # Mean over views: a perfect view and an empty one give AP 50 (of the non-zero mu columns).
    both = np.stack([p, np.zeros_like(p)])
    assert ap_summary(both, GRASPNET_FRICTION)["AP_0.8"] == pytest.approx(50.0)


def test_nms_translation_and_rotation():
    Rz = lambda a: np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    t = [[0, 0, 0], [0.01, 0, 0], [0.05, 0, 0], [0.0, 0.01, 0]]
    R = np.stack([np.eye(3), np.eye(3), np.eye(3), Rz(np.radians(45))])
    g = _grasps(t, [0.9, 0.8, 0.7, 0.6], R)
    keep = grasp_nms(g, 0.03, np.radians(30))
    # grasp 1: 1 cm and 0 deg from grasp 0 -> suppressed; grasp 2: 5 cm away -> kept; grasp 3: rotated 45 -> kept
    assert keep.tolist() == [0, 2, 3]
    assert grasp_nms(g, 0.0, 0.0).tolist() == [0, 1, 2, 3]


def test_select_top_per_object_and_threshold():
    score = np.arange(30, dtype=float)[::-1]  # 29 .. 0
    assigned = np.array([0] * 20 + [1] * 10)
    sel = select_top(score, assigned, top_per_object=10, top_k=15)
    # object 0: its best 10 (scores 29..20); object 1: all 10 (9..0); pool of 20, 15th best = 5 -> keep >= 5
    assert sorted(score[sel].tolist(), reverse=True) == [29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 9, 8, 7, 6, 5]
    assert np.all(np.diff(score[sel]) <= 0)
