"""Fair evaluation: the cloud collision filter, the table, the finger contact rule in the AP, the tables."""

from __future__ import annotations

import numpy as np
import pytest
from eval_helpers import topdown

from simgrasp.core.grasp import GraspSet
from simgrasp.core.planner import Observation
from simgrasp.evaluate.ap import SceneGeometry, evaluate_view_ap
from simgrasp.evaluate.cloud_filter import (
    CollisionFilterConfig,
    cloud_collisions,
    filter_planned,
    voxel_downsample,
)
from simgrasp.evaluate.config import APConfig

CFG = CollisionFilterConfig()


def _one_grasp(width=0.06, depth=0.02):
    """Grasp frame = world frame: approach +x, closing y, height z, origin at 0."""
    return GraspSet(np.ones(1), np.array([width]), np.array([0.02]), np.array([depth]), np.eye(3)[None],
                    np.zeros((1, 3)), np.array([-1]))


@pytest.mark.parametrize("point, step, collides", [
    ((0.0, 0.035, 0.0), "x", True),      # the +y finger (x in (-0.04, 0.02), y in (0.03, 0.04))
    ((-0.01, -0.035, 0.005), "x", True),  # the -y finger
    ((0.0, 0.0, 0.0), "x", False),       # between the fingers: the closing region is not the hand
    ((0.0, 0.045, 0.0), "x", False),     # beside the finger
    ((0.0, 0.035, 0.012), "x", False),   # above the finger (|z| >= height / 2)
    ((0.025, 0.035, 0.0), "x", False),   # past the fingertips
    ((-0.045, 0.0, 0.0), "y", True),     # the bottom plate: x in (-0.05, -0.04]
    ((-0.09, 0.0, 0.0), "y", True),      # the 5 cm approach sweep behind it: x in (-0.10, -0.05]
    ((-0.11, 0.0, 0.0), "y", False),     # beyond the sweep
])
def test_filter_removes_a_grasp_whose_hand_holds_cloud_points(point, step, collides):
    """Two cloud points 1 cm apart (two voxels): 2 of the hand's 120 voxels (6 cm opening) is over
    graspnet-baseline's threshold 0.01; one point alone (1/120) is not."""
    two = np.array([point, np.add(point, (0.01, 0, 0) if step == "x" else (0, 0.01, 0))])
    obs = Observation(two, np.eye(4))
    assert cloud_collisions(obs, _one_grasp(), CFG)[0] == collides
    kept = filter_planned(_one_grasp(), obs, CFG)
    assert (len(kept.grasps), kept.n_removed) == ((0, 1) if collides else (1, 0))
    assert not cloud_collisions(Observation(two[:1], np.eye(4)), _one_grasp(), CFG)[0]
    # Off, or for an exempt planner (the oracle), nothing is removed.
    assert len(filter_planned(_one_grasp(), obs, CollisionFilterConfig(enabled=False)).grasps) == 1
    assert len(filter_planned(_one_grasp(), obs, CFG, exempt=True).grasps) == 1


def test_a_finger_through_a_surface_is_filtered_a_clear_grasp_kept():
    """A 1 cm-sampled wall of points at y = 0.035 crosses the +y finger of a grasp at the origin; the same
    grasp moved 5 cm along z (wholly above the wall) is clear."""
    xs, zs = np.meshgrid(np.arange(-0.2, 0.2, 0.01), np.arange(-0.03, 0.031, 0.01))
    wall = np.stack([xs.ravel(), np.full(xs.size, 0.035), zs.ravel()], axis=1)
    g = GraspSet.concatenate([_one_grasp(), _one_grasp()])
    g = GraspSet(np.array([0.9, 0.8]), g.width, g.height, g.depth, g.rotation, np.array([[0, 0, 0], [0, 0, 0.05]]),
                 g.object_id)
    out = filter_planned(g, Observation(wall, np.eye(4)), CFG)
    assert out.grasps.score.tolist() == [0.8] and out.n_removed == 1


def test_filter_keeps_order_and_works_in_the_camera_frame():
    """Two grasps, the first clear and the second through a point, seen by a rotated, shifted camera."""
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
    T[:3, 3] = (0.2, -0.1, 0.6)
    pw = np.array([[0.5, 0.035, 0.0], [0.51, 0.035, 0.0]])
    g = GraspSet.concatenate([_one_grasp(), _one_grasp()])
    g = GraspSet(np.array([0.9, 0.8]), g.width, g.height, g.depth, g.rotation, np.array([[0.0, 0, 0], [0.5, 0, 0]]),
                 g.object_id)
    out = filter_planned(g, Observation(pw, T), CFG)
    assert out.grasps.score.tolist() == [0.9] and out.n_planned == 2 and out.n_removed == 1


def test_voxel_downsample_matches_open3d():
    import open3d as o3d

    pts = np.random.default_rng(0).uniform(-0.2, 0.3, (3000, 3))
    ours = voxel_downsample(pts, 0.01)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)).voxel_down_sample(0.01)
    theirs = np.asarray(pcd.points)
    key = (lambda a: a[np.lexsort(np.round(a, 9).T[::-1])])
    assert ours.shape == theirs.shape
    np.testing.assert_allclose(key(ours), key(theirs), atol=1e-12)


@pytest.fixture(scope="module")
def geom(two_box_scene, eval_library):
    return SceneGeometry(two_box_scene, eval_library, APConfig())


def _side_grasp(z: float) -> GraspSet:
    """Approach +y onto box_a (x in [-0.08, -0.04], y in [-0.025, 0.025], z in [0, 0.05]), closing along
    x across its 4 cm, grasp line at height z: the palm (6 cm tall) spans z +- 0.03."""
    x, y = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    R = np.stack([x, y, np.cross(x, y)], axis=1)[None]
    return GraspSet(np.ones(1), np.array([0.06]), np.array([0.02]), np.array([0.02]), R,
                    np.array([[-0.06, -0.025, z]]), np.array([-1]))


@pytest.mark.parametrize("collision", ["fcl", "none"])
def test_a_grasp_inside_the_table_is_minus_one(two_box_scene, eval_library, collision):
    """The same side grasp across box_a: palm bottom 1 mm above the table -> force closure at mu 0.2;
    5 mm into the table -> -1, whatever the object-collision setting."""
    geom = SceneGeometry(two_box_scene, eval_library, APConfig(collision=collision))
    above = evaluate_view_ap(_side_grasp(0.031), geom)
    assert above.quality[0] == pytest.approx(0.2) and not above.collides[0]
    inside = evaluate_view_ap(_side_grasp(0.025), geom)
    assert inside.collides[0] and inside.quality[0] == -1.0


def test_one_sided_grasp_line_fails_under_graspnetapi_rule(two_box_scene, eval_library):
    """Top-down, closing along x, centre at x = -0.035 with a 10 cm opening: box_a (x in [-0.08, -0.04])
    lies wholly on the -x half. graspnetAPI's rule, by name: the +x finger finds nothing on its half,
    quality -1; the crossing rule (the default, what the coupled fingers do by pushing the box to the
    centre) calls it force-closed at 0.2."""
    g = topdown([[-0.035, 0.0, 0.05]], closing=(1, 0, 0), width=0.10)
    q = {}
    for rule in ("graspnetapi", "crossing"):
        va = evaluate_view_ap(g, SceneGeometry(two_box_scene, eval_library, APConfig(contact_rule=rule)))
        assert not va.collides[0] and not va.empty[0] and va.grasps.object_id[0] == 0
        q[rule] = va.quality[0]
    assert q == {"graspnetapi": -1.0, "crossing": pytest.approx(0.2)}
    assert APConfig().contact_rule == "crossing"


def _doc(name, kind, top_k, seeds, loss=None):
    agg = {"all": {"AP": 10.0, "AP_0.8": 9.0, "AP_0.4": 8.0,
                   "physics": {"success_at_1": 0.5, "topk_success_rate": 0.4, "phys_AP": 30.0, "phys_AP_0.8": 31.0,
                               "analytic_topk_AP": 20.0, "agreement": {"at_scene_friction": {"agreement": 0.7}}}},
           "seen": {"AP": 10.0, "AP_0.8": 9.0, "AP_0.4": 8.0}}
    per = [{"seed": s} for s in range(seeds)]
    gsr = [100.0, 50.0][:seeds]
    std = float(np.std(gsr, ddof=1)) if seeds > 1 else float("nan")
    planner = {"name": name, "kind": kind, **({"loss": loss} if loss else {})}
    return {"planner": planner, "aggregate": agg, "config": {"physics": {"top_k": top_k},
                                                             "collision_filter": {"enabled": True}},
            "clutter": {"GSR": float(np.mean(gsr)), "GSR_std": std, "DR": 80.0, "DR_std": std, "per_seed": per,
                        "seeds": seeds}}


def test_table_names_physics_k_and_undefined_spread():
    from simgrasp.evaluate.report import markdown_table, table_json

    one = _doc("analytic", "analytic-antipodal", 5, 1)
    two = _doc("network/robust", "network", 5, 2, loss={"loss": "robust", "target": "argmax", "gamma": 0.95,
                                                        "corruption": "missing_0.5", "score": "analytic", "epochs": 8})
    text = markdown_table([one, two])
    head = text.splitlines()[0]
    for col in ("success top-5", "phys AP k≤5", "phys AP0.8 k≤5", "AP k≤5", "loss", "training data"):
        assert f"| {col} |" in head
    assert "0.0 ± 0.0" not in text and "100.0 (1 seed)" in text and "75.0 ± 35.4" in text
    assert "robust (target=argmax, gamma=0.95)" in text and "missing_0.5, analytic scores, 8 epochs" in text
    assert "k = 1…50" in text and "k = 1…5" in text
    tj = table_json([one, two])
    assert tj["columns"] == head.strip("| ").split(" | ")
    assert tj["rows"][0]["GSR_std"] is None and tj["rows"][0]["clutter_seeds"] == 1
    assert tj["rows"][0]["loss"] == "–" and tj["rows"][1]["phys AP k≤5"] == 30.0
