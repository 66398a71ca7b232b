"""The planners' own gripper-against-cloud check: hand-placed points in and out of the boxes."""

from __future__ import annotations

import numpy as np

from simgrasp.core.grasp import GraspSet
from simgrasp.gripper.cloud_check import cloud_collides, points_in_gripper, voxel_mean
from simgrasp.gripper.geometry import GripperGeometry

G = GripperGeometry()  # fingers 6 cm long, 1 cm thick, 2 cm high; palm 6 cm deep, 20 x 6 cm


def _grasp(R: np.ndarray, t: np.ndarray, width: float = 0.05, depth: float = 0.02) -> GraspSet:
    return GraspSet(np.ones(1), np.full(1, width), np.full(1, 0.02), np.full(1, depth), R[None], t[None],
                    np.full(1, -1))


def test_points_by_hand_in_the_grasp_frame():
    # width 5 cm, depth 2 cm: fingertips at x = 0.02, finger roots at x = -0.04, palm x in [-0.10, -0.04].
    cases = {
        (0.01, 0.0, 0.0): 0,  # between the jaws: the object being grasped, not a collision
        (0.0, 0.03, 0.0): 1,  # inside the right finger (|y| in [0.025, 0.035])
        (0.0, -0.03, 0.0): 1,  # inside the left finger
        (0.0, 0.03, 0.02): 0,  # above the finger (|z| > 1 cm)
        (0.03, 0.03, 0.0): 0,  # past the fingertips
        (-0.05, 0.0, 0.0): 1,  # in the palm
        (-0.05, 0.09, 0.025): 1,  # the palm's corner region (20 x 6 cm)
        (-0.12, 0.0, 0.0): 0,  # behind the palm, outside a 0 m sweep
    }
    q = np.array(list(cases), dtype=np.float64)
    got = [int(points_in_gripper(p[None], 0.05, 0.02, G, back=0.0)) for p in q]
    assert got == list(cases.values())
    # A 5 cm approach sweep reaches 2 cm behind the palm: the last point is now swept over.
    assert int(points_in_gripper(q[-1][None], 0.05, 0.02, G, back=0.05)) == 1
    assert int(points_in_gripper(q, 0.05, 0.02, G, back=0.0)) == sum(cases.values())


def test_world_frame_grasps_and_tolerance():
    c, s = np.cos(0.7), np.sin(0.7)
    R = (np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
         @ np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]))
    t = np.array([0.1, -0.2, 0.3])
    finger = t + R @ np.array([0.0, 0.03, 0.0])
    between = t + R @ np.array([0.01, 0.0, 0.0])
    g = _grasp(R, t)
    assert not cloud_collides(between[None], g, G, back=0.0)[0]
    assert cloud_collides(np.stack([between, finger]), g, G, back=0.0)[0]
    assert not cloud_collides(np.stack([between, finger]), g, G, back=0.0, tolerance=1)[0]
    # A wider opening moves the finger past the point (|y| 3 cm < 7 cm / 2).
    assert not cloud_collides(finger[None], _grasp(R, t, width=0.07), G, back=0.0)[0]


def test_batched_equals_one_grasp_at_a_time():
    rng = np.random.default_rng(0)
    cloud = rng.uniform(-0.25, 0.25, size=(300, 3))
    n = 40
    q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    q *= np.sign(np.linalg.det(q))[:, None, None]  # proper rotations
    grasps = GraspSet(np.ones(n), rng.uniform(0.02, 0.1, n), np.full(n, 0.02), rng.choice([0.01, 0.02, 0.03, 0.04], n),
                      q, rng.uniform(-0.03, 0.03, (n, 3)), np.full(n, -1))
    batched = cloud_collides(cloud, grasps, G, back=0.05, chunk=1_000)  # several chunks
    one = [int(points_in_gripper((cloud - grasps.translation[i]) @ grasps.rotation[i], grasps.width[i],
                                 grasps.depth[i], G, 0.05)) > 0 for i in range(n)]
    assert batched.tolist() == one and 0 < sum(one) < n


def test_voxel_mean_keeps_one_point_per_voxel():
    pts = np.array([[0.001, 0.001, 0.001], [0.003, 0.003, 0.003], [0.011, 0.0, 0.0]])
    out = voxel_mean(pts, 0.004)
    assert sorted(map(tuple, np.round(out, 6))) == [(0.002, 0.002, 0.002), (0.011, 0.0, 0.0)]
