"""Headless renders: points lie on the surface of the object their id names; PLY and PNG export."""

import numpy as np
import pytest
import trimesh

from simgrasp.assets.objects import load_mesh
from simgrasp.scenes.config import SceneConfig
from simgrasp.scenes.settle import make_scene
from simgrasp.sensing.camera import CameraConfig, CameraViewsConfig, depth_to_world_points, view_poses
from simgrasp.sensing.render import SceneRenderer, render_model

CAM = CameraConfig(width=240, height=180, fx=230.0, fy=230.0)


@pytest.fixture(scope="module")
def pile(small_library):
    cfg = SceneConfig(family="pile", n_objects=(7, 7), unique_objects=False)
    return make_scene(cfg, small_library, 0, 21).spec


def _posed_surfaces(spec, lib):
    """Per object: the mesh the camera sees (primitive objects: their collision mesh, which matches the
    primitive up to tessellation; mesh objects: the watertight collision mesh)."""
    out = []
    for o in spec.objects:
        m = load_mesh(lib.root, lib.get(o.name).collision_mesh).copy()
        m.apply_transform(o.T_world_object)
        out.append(m)
    return out


def test_points_lie_on_the_object_their_id_names(pile, small_library):
    model, data = render_model(pile, small_library, CAM)
    T = view_poses(CameraViewsConfig(count=2), pile.workspace_xy, np.random.default_rng(3))
    meshes = _posed_surfaces(pile, small_library)
    seen = set()
    with SceneRenderer(model, data, CAM) as r:
        for Tv in T:
            depth, seg = r.depth_and_segmentation(Tv)
            assert depth.dtype == np.float32 and seg.dtype == np.int16
            _, pw, idx = depth_to_world_points(depth, CAM.K, Tv)
            ids = seg.reshape(-1)[idx]
            table = pw[ids == -1]
            top = (np.abs(table[:, 0]) < 0.29) & (np.abs(table[:, 1]) < 0.29)  # not the table's side faces
            assert np.abs(table[top, 2]).max() < 1e-3  # table pixels lie on z = 0
            for i, mesh in enumerate(meshes):
                pts = pw[ids == i]
                if len(pts) == 0:
                    continue
                seen.add(i)
                pts = pts[:: max(1, len(pts) // 300)]
                _, dist, _ = trimesh.proximity.closest_point(mesh, pts)
                # 48-gon cylinders vs MuJoCo's exact cylinder: at most r (1 - cos(pi/48)) = 0.07 mm
                assert dist.max() < 1e-3, (i, pile.objects[i].name, dist.max())
    assert len(seen) >= 5


def test_ply_roundtrip(tmp_path):
    from simgrasp.sensing.ply import read_ply, write_ply

    rng = np.random.default_rng(0)
    pts = rng.random((500, 3)).astype(np.float32)
    ids = rng.integers(-1, 4, 500).astype(np.int16)
    p = write_ply(tmp_path / "c.ply", pts, ids)
    import open3d as o3d

    pc = o3d.io.read_point_cloud(str(p))
    assert len(pc.points) == 500 and pc.has_colors()
    back, back_ids = read_ply(p)
    assert np.array_equal(back, pts) and np.array_equal(back_ids, ids)


def test_render_png_with_grasps(pile, small_library, tmp_path):
    import imageio.v3 as iio

    from simgrasp.sensing.camera import free_view_pose
    from simgrasp.sensing.pictures import random_grasps_near_objects, render_rgb, write_png

    grasps = random_grasps_near_objects(pile, small_library, np.random.default_rng(0), per_object=2)
    cam = CAM
    T = free_view_pose(-60, 55, 0.7)
    plain = render_rgb(pile, small_library, cam, T)
    drawn = render_rgb(pile, small_library, cam, T, grasps)
    assert plain.shape == (180, 240, 3) and (plain != drawn).any()
    out = write_png(tmp_path / "x.png", drawn)
    assert iio.imread(out).shape == (180, 240, 3)
