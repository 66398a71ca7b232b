"""Analytic labels where the answer is known: a lone 5 cm cube on the table, a box too long to grasp,
grasps in the air, the GraspGroup export, determinism and the on-disk cache."""

import numpy as np
import pytest
from cand_helpers import grasp_rotation, make_spec

from simgrasp.candidates import (
    AnalyticLabels,
    label_scene_analytic,
    object_candidates,
    points_in_closing_region,
)
from simgrasp.candidates.scene import label_grasps_analytic
from simgrasp.core.grasp import GraspSet
from simgrasp.gripper.collision import GRAZE
from simgrasp.gripper.geometry import GripperGeometry

G = GripperGeometry()
DOWN = (0.0, 0.0, -1.0)


def grasps(poses, depths, widths=None, object_id=0) -> GraspSet:
    n = len(poses)
    return GraspSet(
        score=np.zeros(n),
        width=np.full(n, G.max_width) if widths is None else np.asarray(widths, float),
        height=np.full(n, G.finger_height),
        depth=np.asarray(depths, float),
        rotation=np.stack([grasp_rotation(a, c) for a, c, _ in poses]),
        translation=np.array([t for _, _, t in poses], float),
        object_id=np.full(n, object_id),
    )


def test_centre_grasps_across_a_face_are_force_closed_at_lowest_mu(box_library, small_config):
    spec = make_spec([("cube_5cm", (0.0, 0.0, 0.025))], box_library)
    top = (0.0, 0.0, 0.05)
    g = grasps([(DOWN, (1, 0, 0), top), (DOWN, (0, 1, 0), top), (DOWN, (1, 0, 0), top)], [0.01, 0.02, 0.02])
    lab = label_grasps_analytic(g, spec, box_library, small_config)
    np.testing.assert_allclose(lab.fc_score, 0.2)
    np.testing.assert_allclose(lab.contact_width, 0.05, atol=1e-5)
    np.testing.assert_allclose(lab.width, 0.05 + small_config.width_margin, atol=1e-5)
    assert not lab.collides.any() and not lab.collides_path.any()
    assert not lab.empty.any() and not lab.too_wide.any()
    assert lab.valid.all()
    # A diagonal closing line meets the faces at 45 degrees: no closure below mu = 1.
    d = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    lab = label_grasps_analytic(grasps([(DOWN, d, top)], [0.02]), spec, box_library, small_config)
    assert lab.fc_score[0] == pytest.approx(1.0)


def test_grid_on_a_lone_cube(box_library, small_config):
    spec = make_spec([("cube_5cm", (0.0, 0.0, 0.025))], box_library)
    lab = label_scene_analytic(spec, box_library, small_config)
    P, V, A, D = 16, 24, 4, 4
    assert len(lab) == P * V * A * D
    assert lab.stats["valid"] > 0
    # Valid grasps whose line crosses two opposite faces near their centres, within 10 degrees of the
    # face normal, are force-closed at the lowest mu (tan 10 deg < 0.2).
    y = lab.rotation[:, :, 1]
    axis = np.abs(y).argmax(axis=1)
    tilt_ok = np.abs(y).max(axis=1) > np.cos(np.radians(10))
    c = lab.translation + lab.depth[:, None] * lab.rotation[:, :, 0] - (0.0, 0.0, 0.025)  # cube frame
    off = np.linalg.norm(c - np.take_along_axis(c, axis[:, None], 1) * np.eye(3)[axis], axis=1)
    sel = lab.valid & tilt_ok & (off < 0.01)
    assert sel.sum() >= 5
    np.testing.assert_allclose(lab.fc_score[sel], 0.2)
    assert np.all((lab.contact_width[sel] > 0.05 - 1e-5) & (lab.contact_width[sel] < 0.05 / np.cos(np.radians(10))))
    assert np.all(lab.width[lab.valid] >= lab.contact_width[lab.valid] + small_config.width_margin - 1e-6)
    # Every candidate whose finger boxes, shrunk by the rule's graze, reach below the table plane is
    # labeled colliding.
    low = np.full(len(lab), np.inf)
    for side in (-1, 1):
        c = np.stack([lab.depth - G.finger_length / 2, side * (lab.width / 2 + G.finger_thickness / 2),
                      np.zeros(len(lab))], axis=1)
        zc = lab.translation[:, 2] + np.einsum("nj,nj->n", lab.rotation[:, 2, :], c)
        half = 0.5 * np.array([G.finger_length, G.finger_thickness, G.finger_height]) - GRAZE
        low = np.minimum(low, zc - np.abs(lab.rotation[:, 2, :]) @ half)
    assert (low < -1e-9).sum() > 100
    assert lab.collides[low < -1e-9].all()
    # Row order is point, view, angle, depth.
    k = np.arange(len(lab))
    np.testing.assert_array_equal(lab.depth_index, k % D)
    np.testing.assert_array_equal(lab.angle_index, (k // D) % A)
    np.testing.assert_array_equal(lab.view_index, (k // (D * A)) % V)
    np.testing.assert_array_equal(lab.point_index, k // (D * A * V))


def test_fingers_below_the_table_collide(box_library, small_config):
    spec = make_spec([("cube_5cm", (0.0, 0.0, 0.025))], box_library)
    # Horizontal approach at the side face, closing vertically: the lower finger is under the table.
    g = grasps([((1, 0, 0), (0, 0, 1), (-0.025, 0.0, 0.025)), ((1, 0, 0), (0, 1, 0), (-0.025, 0.0, 0.025))],
               [0.02, 0.02])
    lab = label_grasps_analytic(g, spec, box_library, small_config)
    assert lab.collides[0] and lab.collides_path[0]
    # Closing horizontally instead, the hand body (0.06 m tall) still reaches under the table top.
    assert lab.collides[1]
    lifted = make_spec([("cube_5cm", (0.0, 0.0, 0.075))], box_library)
    g2 = grasps([((1, 0, 0), (0, 1, 0), (-0.025, 0.0, 0.075))], [0.02])
    lab2 = label_grasps_analytic(g2, lifted, box_library, small_config)
    assert not lab2.collides[0] and lab2.fc_score[0] == pytest.approx(0.2)


def test_too_wide_and_empty(box_library, small_config):
    spec = make_spec([("long_box", (0.0, 0.0, 0.025))], box_library)
    top = (0.0, 0.0, 0.05)
    g = grasps([(DOWN, (1, 0, 0), top), (DOWN, (0, 1, 0), top), (DOWN, (0, 1, 0), (0.0, 0.2, 0.1))],
               [0.02, 0.02, 0.02])
    lab = label_grasps_analytic(g, spec, box_library, small_config)
    assert lab.too_wide[0] and np.isnan(lab.fc_score[0])  # 0.14 m along the closing line > 0.10 m
    assert not lab.too_wide[1] and lab.fc_score[1] == pytest.approx(0.2)
    assert lab.empty[2] and not lab.empty[1]  # in the air: nothing between the fingers
    assert np.isnan(lab.contact_width[2]) and np.isnan(lab.fc_score[2]) and not lab.collides[2]
    assert not lab.valid[2] and not lab.valid[0]


def test_points_in_closing_region_counts():
    g = grasps([(DOWN, (1, 0, 0), (0.0, 0.0, 0.1))], [0.02], widths=[0.04])
    # Closing region: grasp x in [d - L, d] = [-0.04, 0.02] (world z 0.08 .. 0.14), |y| <= 0.02, |z| <= 0.01.
    pts = np.array([[0.0, 0.0, 0.09], [0.019, 0.009, 0.13], [0.021, 0.0, 0.1], [0.0, 0.011, 0.1],
                    [0.0, 0.0, 0.07], [0.0, 0.0, 0.145]])
    np.testing.assert_array_equal(points_in_closing_region(pts, g, G), [2])
    assert points_in_closing_region(np.zeros((0, 3)), g, G).tolist() == [0]


def test_graspgroup_export_reproduces_poses(box_library, small_config):
    spec = make_spec([("cube_5cm", (0.0, 0.0, 0.025)), ("cyl", (0.1, 0.0, 0.03))], box_library)
    lab = label_scene_analytic(spec, box_library, small_config)
    gs = lab.to_graspset(mask=lab.valid)
    arr = gs.to_graspgroup_array()
    assert arr.shape == (int(lab.valid.sum()), 17)
    back = GraspSet.from_graspgroup_array(arr)
    np.testing.assert_array_equal(arr[:, 4:13].reshape(-1, 3, 3), lab.rotation[lab.valid])
    np.testing.assert_array_equal(arr[:, 13:16], lab.translation[lab.valid])
    np.testing.assert_array_equal(back.T_world_grasp[:, :3, :3], lab.rotation[lab.valid])
    np.testing.assert_array_equal(arr[:, 16], lab.object_id[lab.valid])
    np.testing.assert_array_equal(arr[:, 3], lab.depth[lab.valid])
    np.testing.assert_allclose(arr[:, 1], lab.width[lab.valid])
    np.testing.assert_allclose(arr[:, 2], G.finger_height)
    fc = lab.fc_score[lab.valid]
    np.testing.assert_allclose(arr[:, 0], np.where(np.isfinite(fc), 1.1 - fc, 0.0), atol=1e-6)
    assert set(np.unique(arr[:, 16])) <= {0.0, 1.0}
    q = lab.to_graspset(score="fc")
    assert np.all((q.score == -1) | np.isin(np.round(q.score, 6), small_config.friction))


def _assert_same(a: AnalyticLabels, b: AnalyticLabels) -> None:
    for name in ("object_id", "point_index", "view_index", "angle_index", "depth_index", "rotation",
                 "translation", "depth", "width", "contact_width", "collides", "collides_path", "empty",
                 "too_wide", "fc_score"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)  # NaNs compare equal here


def test_same_seed_same_labels_and_cache_roundtrip(box_library, small_config, tmp_path):
    spec = make_spec([("cube_5cm", (0.0, 0.0, 0.025)), ("cyl", (0.06, 0.0, 0.03))], box_library)
    nocache = small_config.replace(cache=False)
    a = label_scene_analytic(spec, box_library, nocache)
    b = label_scene_analytic(spec, box_library, nocache)
    _assert_same(a, b)
    c = label_scene_analytic(spec, box_library, small_config)  # computes and writes the cache
    files = list((tmp_path / "cache").glob("*.npz"))
    assert len(files) == 2 and not list((tmp_path / "cache").glob("*.tmp-*"))
    d = label_scene_analytic(spec, box_library, small_config)  # reads it
    _assert_same(a, c)
    _assert_same(a, d)
    # An explicit generator keys its own cache entry and is reproducible.
    rec = box_library.get("cube_5cm")
    e1 = object_candidates(rec, box_library, small_config, np.random.default_rng(7))
    e2 = object_candidates(rec, box_library, nocache, np.random.default_rng(7))
    np.testing.assert_array_equal(e1.points, e2.points)
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 3
    # A corrupt cache file is recomputed, not trusted.
    files[0].write_bytes(b"not an npz")
    _assert_same(a, label_scene_analytic(spec, box_library, small_config))
