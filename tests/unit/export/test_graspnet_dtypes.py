"""The export's dtypes and shapes as graspnet-baseline's loader, collate function and label processing use
them, and as graspnetAPI reads them; the export command through the CLI on a new folder.

The reader side is re-written from graspnet-baseline's `GraspNetDataset.get_data_label` (the
`augment=False` path train.py evaluates every epoch, and `augment=True`), `collate_fn` and the first
steps of `process_grasp_labels` (torch: `transform_point_cloud(grasp_points, pose, '3x4')`, the view
rotation products), which refuse mixed float32 / float64 operands. Reference dtypes: graspnet-baseline's
example frame `doc/example_data/meta.mat` (poses float32 (3, 4, n), cls_indexes int64 (1, n),
intrinsic_matrix float64 (3, 3), factor_depth float64 (1, 1)).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import scipy.io as scio
from PIL import Image

CAMERA = "realsense"
ROOT = Path(__file__).resolve().parents[3]


def _scene_dirs(root: Path) -> list[str]:
    meta = json.loads((root / "simgrasp_export.json").read_text())
    return sorted(meta["scenes"])


def _labels(root: Path, obj: int):
    z = np.load(root / "grasp_label" / f"{obj:03d}_labels.npz")
    tol = np.load(root / "tolerance" / f"{obj:03d}_tolerance.npy")
    return z["points"], z["offsets"], z["scores"], tol


def test_meta_and_label_files_have_graspnets_dtypes(gn_export):
    for scene in _scene_dirs(gn_export):
        base = gn_export / "scenes" / scene / CAMERA
        ids = [int(x) for x in (gn_export / "scenes" / scene / "object_id_list.txt").read_text().split()]
        for mat in sorted((base / "meta").iterdir()):
            m = scio.loadmat(mat)
            assert m["poses"].dtype == np.float32 and m["poses"].shape == (3, 4, len(ids))
            assert m["cls_indexes"].dtype == np.int64 and m["cls_indexes"].shape == (1, len(ids))
            assert m["intrinsic_matrix"].dtype == np.float64 and m["intrinsic_matrix"].shape == (3, 3)
            assert m["factor_depth"].dtype == np.float64 and m["factor_depth"].shape == (1, 1)
            R = m["poses"][:, :3, :].transpose(2, 0, 1).astype(np.float64)
            np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-6)
        assert np.load(base / "camera_poses.npy").shape[1:] == (4, 4)
        assert np.load(base / "camK.npy").shape == (3, 3)
        coll = np.load(gn_export / "collision_label" / scene / "collision_labels.npz")
        for i, obj in enumerate(ids):
            points, offsets, scores, tol = _labels(gn_export, obj)
            assert points.dtype == offsets.dtype == scores.dtype == tol.dtype == np.float32
            assert coll[f"arr_{i}"].dtype == bool and coll[f"arr_{i}"].shape == scores.shape


def _get_data_label(root: Path, scene: str, v: int, augment: bool, rng: np.random.Generator) -> dict:
    """get_data_label for one image, as the loader builds it (remove_invisible off, every object)."""
    base = root / "scenes" / scene / CAMERA
    stem = f"{v:04d}"
    depth = np.array(Image.open(base / "depth" / f"{stem}.png"))
    seg = np.array(Image.open(base / "label" / f"{stem}.png"))
    meta = scio.loadmat(base / "meta" / f"{stem}.mat")
    obj_idxs = meta["cls_indexes"].flatten().astype(np.int32)
    poses, K, factor = meta["poses"], meta["intrinsic_matrix"], meta["factor_depth"]
    h, w = depth.shape
    xmap, ymap = np.meshgrid(np.arange(w), np.arange(h))
    z = depth / factor
    cloud = np.stack([(xmap - K[0][2]) * z / K[0][0], (ymap - K[1][2]) * z / K[1][1], z], axis=-1)
    mask = depth > 0
    idxs = rng.choice(int(mask.sum()), 2000, replace=True)
    cloud_sampled, seg_sampled = cloud[mask][idxs], seg[mask][idxs]
    coll = np.load(root / "collision_label" / scene / "collision_labels.npz")
    pose_list, pts, offs, scs, tols = [], [], [], [], []
    for i, obj_idx in enumerate(obj_idxs):
        pose_list.append(poses[:, :, i])
        points, offsets, scores, tolerance = _labels(root, int(obj_idx) - 1)
        scores = scores.astype(np.float32).copy()
        scores[coll[f"arr_{i}"]] = 0
        pts.append(points.astype(np.float32))
        offs.append(offsets.astype(np.float32))
        scs.append(scores)
        tols.append(tolerance)
    if augment:  # augment_data's rotation about the camera x axis, cast back to float32 as there
        c, s = np.cos(0.3), np.sin(0.3)
        rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
        cloud_sampled = cloud_sampled @ rot.T
        pose_list = [np.dot(rot, p).astype(np.float32) for p in pose_list]
    return {"point_clouds": cloud_sampled.astype(np.float32), "objectness_label": (seg_sampled > 0).astype(np.int64),
            "object_poses_list": pose_list, "grasp_points_list": pts, "grasp_offsets_list": offs,
            "grasp_labels_list": scs, "grasp_tolerance_list": tols}


def _collate(batch: list):
    import collections.abc

    import torch

    if type(batch[0]).__module__ == "numpy":
        return torch.stack([torch.from_numpy(b) for b in batch], 0)
    if isinstance(batch[0], collections.abc.Mapping):
        return {k: _collate([d[k] for d in batch]) for k in batch[0]}
    return [[torch.from_numpy(x) for x in b] for b in batch]


def test_label_processing_runs_on_the_export_with_and_without_augment(gn_export):
    """The torch products of process_grasp_labels on collated batches (float32 throughout)."""
    import torch

    scene = _scene_dirs(gn_export)[0]
    for augment in (False, True):
        rng = np.random.default_rng(0)
        end = _collate([_get_data_label(gn_export, scene, v, augment, rng) for v in (0, 1)])
        assert end["point_clouds"].dtype == torch.float32 and end["point_clouds"].shape == (2, 2000, 3)
        for b in range(2):
            for pose, points, labels in zip(end["object_poses_list"][b], end["grasp_points_list"][b],
                                            end["grasp_labels_list"][b]):
                assert pose.dtype == points.dtype == labels.dtype == torch.float32 and pose.shape == (3, 4)
                trans = torch.matmul(points, pose[:3, :3].T) + pose[:3, 3]  # transform_point_cloud '3x4'
                views = torch.randn(labels.shape[1], 3)
                rot = torch.matmul(pose[:3, :3], torch.eye(3).expand(len(views), 3, 3))  # grasp_views_rot_trans
                assert trans.dtype == rot.dtype == torch.float32 and torch.isfinite(trans).all()


def test_export_command_writes_a_new_folder(gn_dataset, tmp_path):
    """`simgrasp export DATASET --format graspnet1b --out NEW`: the output guard's lock file in NEW is not
    mistaken for someone else's files."""
    out = tmp_path / "new"
    res = subprocess.run([sys.executable, "-m", "simgrasp", "export", str(gn_dataset), "--format", "graspnet1b",
                          "--out", str(out), "--no-rgb", "--scenes", "0"], capture_output=True, text=True,
                         cwd=ROOT, timeout=300, check=False)
    assert res.returncode == 0, res.stderr
    assert json.loads((out / "splits.json").read_text()) == {"train": [0]}
    assert not (out / ".simgrasp.lock").exists()
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "x.txt").write_text("x")
    res = subprocess.run([sys.executable, "-m", "simgrasp", "export", str(gn_dataset), "--format", "graspnet1b",
                          "--out", str(tmp_path / "foreign"), "--no-rgb"], capture_output=True, text=True, cwd=ROOT,
                         timeout=300, check=False)
    assert res.returncode == 2 and "not empty" in res.stderr
