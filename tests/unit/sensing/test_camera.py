"""Camera intrinsics, view poses and the noise model (no rendering)."""

import numpy as np
import pytest

from simgrasp.core.errors import ConfigError
from simgrasp.sensing.camera import (
    CameraConfig,
    CameraViewsConfig,
    NoiseConfig,
    apply_depth_noise,
    depth_to_world_points,
    view_poses,
)


def test_default_camera_is_d435_like():
    cam = CameraConfig()
    assert (cam.width, cam.height) == (640, 480) and cam.K[0, 0] == 615.0
    assert np.allclose(cam.K[:2, 2], [319.5, 239.5])
    with pytest.raises(ConfigError, match="near"):
        CameraConfig(near=2.0, far=1.0)


def test_views_look_at_workspace_centre_on_the_cap():
    vc = CameraViewsConfig(count=16, radius=(0.5, 0.6), elevation_deg=(30.0, 80.0))
    T = view_poses(vc, (-0.1, 0.2, -0.1, 0.1), np.random.default_rng(0))
    target = np.array([0.05, 0.0, 0.0])
    for Tv in T:
        R, eye = Tv[:3, :3], Tv[:3, 3]
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0)
        d = target - eye
        assert np.allclose(R[:, 2], d / np.linalg.norm(d), atol=1e-9)  # OpenCV: +z looks at the target
        assert 0.5 - 1e-9 <= np.linalg.norm(d) <= 0.6 + 1e-9
        el = np.degrees(np.arcsin(-d[2] / np.linalg.norm(d)))
        assert 30.0 - 1e-6 <= el <= 80.0 + 1e-6
        assert R[2, 1] < 0  # image "down" (y) points down in the world: cameras are upright
    T2 = view_poses(vc, (-0.1, 0.2, -0.1, 0.1), np.random.default_rng(0))
    assert np.array_equal(T, T2)


def test_backprojection_of_a_plane():
    cam = CameraConfig(width=64, height=48, fx=60.0, fy=60.0)
    depth = np.full((48, 64), 0.8, np.float32)
    depth[0, 0] = 0.0
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.0, 0.0]
    pc, pw, idx = depth_to_world_points(depth, cam.K, T)
    assert len(idx) == 64 * 48 - 1 and np.allclose(pc[:, 2], 0.8)
    u, v = 63, 47
    k = np.nonzero(idx == v * 64 + u)[0][0]
    assert np.allclose(pc[k], [(u - 31.5) * 0.8 / 60, (v - 23.5) * 0.8 / 60, 0.8], atol=1e-6)
    assert np.allclose(pw[k], pc[k] + [0.1, 0, 0], atol=1e-6)


def test_noise_off_is_identity_on_is_seeded():
    d = np.full((40, 50), 0.7, np.float32)
    d[10:20, 10:20] = 0.5  # a box in front: edges
    assert np.array_equal(apply_depth_noise(d, NoiseConfig(), np.random.default_rng(0)), d)
    cfg = NoiseConfig(enabled=True, dropout=0.05)
    a = apply_depth_noise(d, cfg, np.random.default_rng(1))
    b = apply_depth_noise(d, cfg, np.random.default_rng(1))
    assert np.array_equal(a, b) and not np.array_equal(a, d)
    valid = a > 0
    assert 0.85 < valid.mean() < 0.99
    away = np.zeros_like(valid)
    away[30:, :] = True  # far from the box edges: pure depth noise
    far = (a - d)[valid & away]
    sigma = cfg.sigma_base + cfg.sigma_quadratic * 0.49
    assert 0.5 * sigma < far.std() < 2.0 * sigma
