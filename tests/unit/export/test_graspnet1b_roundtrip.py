"""The GraspNet-1Billion export read back the way graspnet-baseline's loader reads it.

The reader side here is written from graspnet-baseline's `dataset/graspnet_dataset.py`,
`utils/data_utils.py`, `utils/loss_utils.py` and `dataset/generate_tolerance_label.py` (paths, keys,
shapes and formulas; numpy, scipy.io and Pillow only, nothing from `simgrasp.export`), and checks that:

* every path and key the loader opens exists with GraspNet's dtypes and shapes;
* the cloud rebuilt from the depth PNG and the meta intrinsics (their `create_point_cloud_from_depth_image`),
  taken to the table frame with `cam0_wrt_table @ camera_poses[v]`, is simgrasp's own cloud of that view
  within the depth quantisation: |error| <= (0.5 / factor_depth) * ||K^-1 [u, v, 1]|| + 1e-6 m per pixel;
* the positive grasps rebuilt from grasp_label + collision_label + meta poses, with graspnet's views
  (Fibonacci lattice) and its viewpoint-to-matrix rotation, are exactly simgrasp's valid, force-closed
  cells: same cells, same mu, width and depth, same pose in the camera frame (float32 round-off);
* the tolerance files are generate_tolerance_label.py's numbers (its per-point loop, re-run here);
* an overlay export keeps every hidden label hidden (the missing marker, never a failure or collision).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import scipy.io as scio
from PIL import Image

from simgrasp.core.transforms import invert_T, quat_to_mat
from simgrasp.io.dataset import SceneDataset
from simgrasp.io.labels import load_scene_labels
from simgrasp.scenes.spec import SceneSpec

CAMERA = "realsense"


# --- graspnet-baseline's reader side, re-written from its formulas ------------------------------------


def baseline_cloud(depth: np.ndarray, K: np.ndarray, factor_depth) -> np.ndarray:
    """create_point_cloud_from_depth_image(depth, CameraInfo(W, H, fx, fy, cx, cy, factor_depth)), organized."""
    h, w = depth.shape
    xmap, ymap = np.meshgrid(np.arange(w), np.arange(h))
    z = depth / factor_depth
    return np.stack([(xmap - K[0][2]) * z / K[0][0], (ymap - K[1][2]) * z / K[1][1], z], axis=-1)


def graspnet_views(n: int) -> np.ndarray:
    """generate_grasp_views(N): Fibonacci lattice with phi = (sqrt(5) - 1) / 2."""
    phi = (np.sqrt(5) - 1) / 2
    i = np.arange(n)
    z = (2 * i + 1) / n - 1
    return np.stack([np.sqrt(1 - z**2) * np.cos(2 * i * np.pi * phi), np.sqrt(1 - z**2) * np.sin(2 * i * np.pi * phi),
                     z], axis=1).astype(np.float32)


def viewpoint_to_matrix(towards: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """batch_viewpoint_params_to_matrix: x = towards, y = (-x_y, x_x, 0) (or +y), z = x cross y, then an
    in-plane rotation by `angle` about x."""
    x = towards / np.linalg.norm(towards, axis=-1, keepdims=True)
    y = np.stack([-towards[:, 1], towards[:, 0], np.zeros(len(towards))], axis=-1)
    y[np.linalg.norm(y, axis=-1) == 0, 1] = 1
    y = y / np.linalg.norm(y, axis=-1, keepdims=True)
    z = np.cross(x, y)
    c, s = np.cos(angle), np.sin(angle)
    R1 = np.zeros((len(angle), 3, 3))
    R1[:, 0, 0] = 1
    R1[:, 1, 1], R1[:, 1, 2], R1[:, 2, 1], R1[:, 2, 2] = c, -s, s, c
    return np.stack([x, y, z], axis=-1) @ R1


def tolerance_reference(points: np.ndarray, scores: np.ndarray, mu_thresh=0.55, pos_ratio_thresh=0.8) -> np.ndarray:
    """generate_tolerance_label.py's worker, point by point."""
    dists = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    out = np.zeros(scores.shape, dtype=np.float32)
    for p in range(len(points)):
        tmp = np.zeros(scores.shape[1:], dtype=np.float32)
        for r in [0.001 * x for x in range(51)]:
            in_ball = scores[dists[p] <= r]
            ratio = ((in_ball > 0) & (in_ball <= mu_thresh)).mean(axis=0)
            mask = ratio >= pos_ratio_thresh
            if mask.sum() == 0:
                break
            tmp[mask] = r
        out[p] = tmp
    return out


def load_view(root: Path, scene: str, v: int) -> dict:
    """What GraspNetDataset.get_data_label opens for one image."""
    base = root / "scenes" / scene / CAMERA
    name = str(v).zfill(4)
    return {"color": np.array(Image.open(base / "rgb" / f"{name}.png"), dtype=np.float32) / 255.0,
            "depth": np.array(Image.open(base / "depth" / f"{name}.png")),
            "seg": np.array(Image.open(base / "label" / f"{name}.png")),
            "meta": scio.loadmat(base / "meta" / f"{name}.mat")}


def load_object_labels(root: Path, obj_idx: int):
    label = np.load(root / "grasp_label" / f"{str(obj_idx).zfill(3)}_labels.npz")
    tolerance = np.load(root / "tolerance" / f"{str(obj_idx).zfill(3)}_tolerance.npy")
    return (label["points"].astype(np.float32), label["offsets"].astype(np.float32),
            label["scores"].astype(np.float32), tolerance)


def load_collision(root: Path, scene: str) -> dict[int, np.ndarray]:
    c = np.load(root / "collision_label" / scene / "collision_labels.npz")
    return {i: c[f"arr_{i}"] for i in range(len(c))}


def _scenes(root: Path) -> list[tuple[str, int]]:
    import json

    meta = json.loads((root / "simgrasp_export.json").read_text())
    return [(name, rec["scene_id"]) for name, rec in sorted(meta["scenes"].items())]


# --- tests ----------------------------------------------------------------------------------------------


def test_layout_paths_keys_and_shapes(gn_export, gn_dataset):
    dset = SceneDataset(gn_dataset)
    scenes = _scenes(gn_export)
    assert [s for s, _ in scenes] == ["scene_0000", "scene_0001"]  # train block starts at 0
    lists = [set((gn_export / "scenes" / s / "object_id_list.txt").read_text().split()) for s, _ in scenes]
    assert lists[0] & lists[1]  # an object in both scenes: its one label file held for both (checked on write)
    for scene, sid in scenes:
        views = dset.views(sid)
        n_views, H, W = views["depth"].shape
        L = load_scene_labels(gn_dataset, sid)
        _, V, A, D = L.grid_shape
        ids = [int(x) for x in (gn_export / "scenes" / scene / "object_id_list.txt").read_text().split()]
        cam_poses = np.load(gn_export / "scenes" / scene / CAMERA / "camera_poses.npy")
        align = np.load(gn_export / "scenes" / scene / CAMERA / "cam0_wrt_table.npy")
        assert cam_poses.shape == (n_views, 4, 4) and align.shape == (4, 4)
        np.testing.assert_allclose(cam_poses[0], np.eye(4), atol=1e-12)
        coll = load_collision(gn_export, scene)
        assert len(coll) == len(ids)
        for v in range(n_views):
            d = load_view(gn_export, scene, v)
            assert d["color"].shape == (H, W, 3) and d["depth"].dtype == np.uint16 and d["depth"].shape == (H, W)
            assert d["seg"].shape == (H, W)
            obj_idxs = d["meta"]["cls_indexes"].flatten().astype(np.int32)
            assert list(obj_idxs) == [i + 1 for i in ids]  # label image values = GraspNet object id + 1
            assert d["meta"]["poses"].shape == (3, 4, len(ids)) and d["meta"]["intrinsic_matrix"].shape == (3, 3)
            np.testing.assert_allclose(d["meta"]["intrinsic_matrix"], views["K"])
            # the label image is simgrasp's segmentation with GraspNet ids (0: table and background)
            seg = views["segmentation"][v]
            want = np.where(seg >= 0, np.array(ids + [0])[seg] + 1, 0)
            np.testing.assert_array_equal(d["seg"], want)
            assert d["color"][seg >= 0].std() > 0.01  # a real render, objects differ from one another
        for i, obj in enumerate(ids):
            points, offsets, scores, tolerance = load_object_labels(gn_export, obj)
            n = len(points)
            assert points.shape == (n, 3) and offsets.shape == (n, V, A, D, 3) and scores.shape == (n, V, A, D)
            assert tolerance.shape == (n, V, A, D) and coll[i].shape == (n, V, A, D) and coll[i].dtype == bool
            assert np.all((scores == -1) | (scores > 0))  # GraspNet's clean labels: mu or -1, no marker
            assert (gn_export / "models" / f"{obj:03d}" / "nontextured.ply").is_file()


def test_cloud_from_depth_matches_simgrasp_cloud(gn_export, gn_dataset):
    from simgrasp.sensing.camera import depth_to_world_points

    dset = SceneDataset(gn_dataset)
    crop = dset.meta["config"]["crop_margin"]
    worst = 0.0
    for scene, sid in _scenes(gn_export):
        spec = SceneSpec.from_json(dset.scene_json(sid))
        views = dset.views(sid)
        x0, x1, y0, y1 = spec.workspace_xy
        cam_poses = np.load(gn_export / "scenes" / scene / CAMERA / "camera_poses.npy")
        align = np.load(gn_export / "scenes" / scene / CAMERA / "cam0_wrt_table.npy")
        for v in range(len(cam_poses)):
            d = load_view(gn_export, scene, v)
            K, factor = d["meta"]["intrinsic_matrix"], d["meta"]["factor_depth"]
            cloud = baseline_cloud(d["depth"], K, factor)
            mask = d["depth"] > 0
            trans = align @ cam_poses[v]
            rebuilt = (cloud[mask] @ trans[:3, :3].T + trans[:3, 3])
            # simgrasp's own cloud of the view and which valid pixels it kept (its crop, from its own depth)
            pts, _ids = dset.cloud(sid, v)
            _, pw, idx = depth_to_world_points(views["depth"][v], views["K"], views["T_world_camera"][v])
            keep = (pw[:, 0] >= x0 - crop) & (pw[:, 0] <= x1 + crop) & (pw[:, 1] >= y0 - crop) \
                & (pw[:, 1] <= y1 + crop) & (pw[:, 2] >= -crop)
            np.testing.assert_array_equal(np.flatnonzero(mask.reshape(-1)), idx)  # same valid pixels
            err = np.linalg.norm(rebuilt[keep] - pts, axis=1)
            row, col = np.divmod(idx[keep], d["depth"].shape[1])
            ray = np.linalg.norm(np.linalg.inv(K) @ np.stack([col, row, np.ones_like(col)]), axis=0)
            tol = 0.5 / float(factor.ravel()[0]) * ray + 1e-6
            assert np.all(err <= tol), f"{scene} view {v}: cloud error {err.max():.2e} m"
            worst = max(worst, float(err.max()))
    assert worst > 0  # quantised, not a copy of the float depth


def test_grasps_rebuilt_from_the_export_are_simgrasps_labels(gn_export, gn_dataset):
    dset = SceneDataset(gn_dataset)
    for scene, sid in _scenes(gn_export):
        L = load_scene_labels(gn_dataset, sid)
        views = dset.views(sid)
        coll = load_collision(gn_export, scene)
        for v in (0, len(views["T_world_camera"]) - 1):
            meta = load_view(gn_export, scene, v)["meta"]
            obj_idxs = meta["cls_indexes"].flatten().astype(np.int32)
            rows = {k: [] for k in ("R", "t", "width", "depth", "mu")}
            for i, obj_idx in enumerate(obj_idxs):
                points, offsets, scores, _tol = load_object_labels(gn_export, int(obj_idx) - 1)
                pose = meta["poses"][:, :, i]
                V = scores.shape[1]
                mask = (scores > 0) & ~coll[i]
                p, vv, a, dd = np.nonzero(mask)
                R_obj = viewpoint_to_matrix(-graspnet_views(V)[vv].astype(np.float64), offsets[p, vv, a, dd, 0])
                rows["R"].append(pose[:3, :3] @ R_obj)
                rows["t"].append(points[p] @ pose[:3, :3].T + pose[:3, 3])
                rows["width"].append(offsets[p, vv, a, dd, 2])
                rows["depth"].append(offsets[p, vv, a, dd, 1])
                rows["mu"].append(scores[p, vv, a, dd])
            got = {k: np.concatenate(x) for k, x in rows.items()}
            # simgrasp's labels of the same grasps: valid (collision-free, not empty, in contact) and force-closed
            cells = np.flatnonzero(L.valid & np.isfinite(L.fc_score))
            assert len(cells) > 20 and len(got["mu"]) == len(cells)
            gs = L.to_graspset(cells, 1.1 - L.fc_score.reshape(-1)[cells])
            T_cw = invert_T(views["T_world_camera"][v])
            np.testing.assert_array_equal(got["mu"], L.fc_score.reshape(-1)[cells])
            np.testing.assert_array_equal(got["width"], L.width.reshape(-1)[cells])
            np.testing.assert_allclose(got["depth"], gs.depth, atol=1e-7)
            np.testing.assert_allclose(got["R"], T_cw[:3, :3] @ gs.rotation, atol=2e-6)
            np.testing.assert_allclose(got["t"], gs.translation @ T_cw[:3, :3].T + T_cw[:3, 3], atol=2e-6)


def test_annotations_xml_poses_equal_meta_poses(gn_export):
    from xml.etree import ElementTree as ET

    scene = "scene_0001"
    base = gn_export / "scenes" / scene / CAMERA
    ids = [int(x) for x in (gn_export / "scenes" / scene / "object_id_list.txt").read_text().split()]
    for v in range(len(os.listdir(base / "annotations"))):
        top = ET.parse(base / "annotations" / f"{v:04d}.xml").getroot()
        poses = scio.loadmat(base / "meta" / f"{v:04d}.mat")["poses"]
        assert [int(obj[0].text) for obj in top] == ids  # graspnetAPI's xmlReader reads children by position
        for i, obj in enumerate(top):
            t = np.array([float(x) for x in obj[3].text.split()])
            R = quat_to_mat(np.array([float(x) for x in obj[4].text.split()]))
            np.testing.assert_allclose(t, poses[:3, 3, i], atol=1e-12)
            np.testing.assert_allclose(R, poses[:3, :3, i], atol=1e-9)


def test_tolerance_is_the_generators_rule(gn_export):
    for name in sorted(os.listdir(gn_export / "grasp_label"))[:2]:
        obj = int(name[:3])
        points, _offsets, scores, tolerance = load_object_labels(gn_export, obj)
        np.testing.assert_array_equal(tolerance, tolerance_reference(points, scores))
    assert any(np.any(load_object_labels(gn_export, int(n[:3]))[3] > 0) for n in os.listdir(gn_export / "grasp_label"))


def test_reexport_is_byte_identical_and_ids_are_stable(gn_export, gn_dataset, tmp_path):
    from simgrasp.export import GraspNet1BConfig, export_graspnet1b

    out = tmp_path / "again"
    export_graspnet1b(gn_dataset, out, GraspNet1BConfig(no_rgb=True))
    for sub in ("grasp_label", "tolerance", "collision_label"):
        for p in sorted((gn_export / sub).rglob("*.np*")):
            assert (out / p.relative_to(gn_export)).read_bytes() == p.read_bytes(), p
    for p in sorted((gn_export / "scenes").rglob("*")):
        if p.is_file() and "rgb" not in p.parts and p.name != "simgrasp.json":
            assert (out / p.relative_to(gn_export)).read_bytes() == p.read_bytes(), p
    # a second dataset into the same directory goes to its own block and keeps the ids
    export_graspnet1b(gn_dataset, out, GraspNet1BConfig(no_rgb=True, split="test_seen", scenes=(1,)))
    import json

    splits = json.loads((out / "splits.json").read_text())
    assert splits == {"test_seen": [100], "train": [0, 1]}
    assert (out / "scenes" / "scene_0100" / "object_id_list.txt").read_text() == \
        (out / "scenes" / "scene_0001" / "object_id_list.txt").read_text()


def test_overlay_export_keeps_missing_labels_missing(gn_dataset, tmp_path):
    from simgrasp.export import GraspNet1BConfig, export_graspnet1b
    from simgrasp.io.overlays import read_overlay_meta, scored_label_table, unit_masks

    out = tmp_path / "overlay"
    export_graspnet1b(gn_dataset, out, GraspNet1BConfig(overlay="missing-0.5", no_rgb=True))
    source = read_overlay_meta(gn_dataset, "missing-0.5")["config"]["score_source"]
    hidden_seen = 0
    for scene, sid in _scenes(out):
        L = load_scene_labels(gn_dataset, sid)
        # The paper's missing hides whole (point, view) units: every (angle, depth) cell of them.
        hidden = np.broadcast_to(unit_masks(gn_dataset, sid, "missing-0.5").hidden[:, :, None, None],
                                 L.grid_shape).reshape(-1)
        table = scored_label_table(L, source)
        z = np.load(out / "scene_label" / scene / "labels.npz")
        coll = load_collision(out, scene)
        scores = np.concatenate([z[f"scores_{i}"] for i in range(L.n_objects)]).reshape(-1)
        observed = np.concatenate([z[f"observed_{i}"] for i in range(L.n_objects)]).reshape(-1)
        collision = np.concatenate([coll[i] for i in range(L.n_objects)]).reshape(-1)
        widths = np.concatenate([z[f"offsets_{i}"][..., 2] for i in range(L.n_objects)]).reshape(-1)
        hid = np.flatnonzero(hidden)
        hidden_seen += int(hidden[table.cell].sum())
        assert np.all(np.isnan(scores[hid])) and not observed[hid].any() and not collision[hid].any()
        assert np.all(np.isnan(widths[hid]))
        rows = table.cell
        keep = ~hidden[rows]
        kept = rows[keep]
        want = np.where(np.isfinite(table.score[keep]), table.score[keep], -1.0)
        np.testing.assert_array_equal(scores[kept], want.astype(np.float32))
        np.testing.assert_array_equal(widths[kept], table.width[keep])
        other = np.setdiff1d(np.flatnonzero(~hidden), rows)  # observed invalid cells: certain failures
        assert observed[other].all() and np.all((scores[other] == -1) | collision[other])
        # the object files hold points only: graspnet-baseline unmodified stops instead of training on clean labels
        ids = [int(x) for x in (out / "scenes" / scene / "object_id_list.txt").read_text().split()]
        label = np.load(out / "grasp_label" / f"{ids[0]:03d}_labels.npz")
        assert label["points"].shape[1] == 3 and "scores" not in label.files and "offsets" not in label.files
    assert hidden_seen > 100


def test_physical_scores_export_unverified_cells_as_missing(gn_dataset, tmp_path):
    from simgrasp.export import GraspNet1BConfig, export_graspnet1b

    out = tmp_path / "physical"
    export_graspnet1b(gn_dataset, out, GraspNet1BConfig(score="physical", no_rgb=True))
    for scene, sid in _scenes(out):
        L = load_scene_labels(gn_dataset, sid)
        z = np.load(out / "scene_label" / scene / "labels.npz")
        scores = np.concatenate([z[f"scores_{i}"] for i in range(L.n_objects)]).reshape(-1)
        observed = np.concatenate([z[f"observed_{i}"] for i in range(L.n_objects)]).reshape(-1)
        valid = L.valid.reshape(-1)
        assert len(L.phys_cell) > 0 and set(np.flatnonzero(valid & observed)) == set(L.phys_cell)
        np.testing.assert_array_equal(scores[L.phys_cell], np.where(np.isfinite(L.phys_score), L.phys_score, -1))
        assert np.all(np.isnan(scores[valid & ~observed])) and np.all(scores[~valid] == -1)


def test_graspnet_baseline_dump_comes_back_as_world_frame_grasps(gn_export, gn_dataset, tmp_path):
    """test.py writes camera-frame GraspGroup rows per image; they come back in simgrasp's world frame."""
    from simgrasp.cli import main
    from simgrasp.evaluate.planners import FolderPlanner, Observation

    dset = SceneDataset(gn_dataset)
    L = load_scene_labels(gn_dataset, 1)
    cells = np.flatnonzero(L.valid)[:40]
    world = L.to_graspset(cells, np.linspace(1, 0, len(cells)))
    T_wc = dset.views(1)["T_world_camera"][2]
    T_cw = invert_T(T_wc)
    arr = world.to_graspgroup_array()
    arr[:, 4:13] = (T_cw[:3, :3] @ world.rotation).reshape(-1, 9)
    arr[:, 13:16] = world.translation @ T_cw[:3, :3].T + T_cw[:3, 3]
    arr[:, 16] = -1  # predictions carry no object id
    dump = tmp_path / "dump" / "scene_0001" / CAMERA
    dump.mkdir(parents=True)
    np.save(dump / "0002.npy", arr)
    folder = tmp_path / "grasps"
    assert main(["export", str(gn_export), "--format", "graspnet1b-dump", "--dump", str(tmp_path / "dump"),
                 "--out", str(folder)]) == 0
    got = FolderPlanner(folder).plan(Observation(np.zeros((1, 3)), T_wc, scene_id=1, view=2))
    np.testing.assert_allclose(got.rotation, world.rotation, atol=1e-9)
    np.testing.assert_allclose(got.translation, world.translation, atol=1e-9)
    np.testing.assert_array_equal(got.score, world.score)


def test_incompatible_exports_into_one_directory_are_refused(gn_export, gn_dataset):
    from simgrasp.core.errors import DatasetError, InputError
    from simgrasp.export import GraspNet1BConfig, export_graspnet1b

    with pytest.raises(DatasetError, match="camera"):
        export_graspnet1b(gn_dataset, gn_export, GraspNet1BConfig(camera="kinect", no_rgb=True))
    with pytest.raises(DatasetError, match="label_mode"):
        export_graspnet1b(gn_dataset, gn_export, GraspNet1BConfig(overlay="missing-0.5", no_rgb=True))
    with pytest.raises(InputError, match="--labels scene"):
        GraspNet1BConfig(overlay="missing-0.5", labels="object")


def test_a_rerun_resumes_and_skips_finished_scenes(gn_dataset, tmp_path):
    from simgrasp.export import GraspNet1BConfig, export_graspnet1b

    out = tmp_path / "resume"
    export_graspnet1b(gn_dataset, out, GraspNet1BConfig(no_rgb=True, scenes=(0,)))  # as if killed after scene 0
    done = out / "scenes" / "scene_0000" / "simgrasp.json"
    stamp = done.stat().st_mtime_ns
    doc = export_graspnet1b(gn_dataset, out, GraspNet1BConfig(no_rgb=True))
    assert done.stat().st_mtime_ns == stamp and sorted(doc["scenes"]) == ["scene_0000", "scene_0001"]
    assert doc["splits"] == {"train": [0, 1]}
