"""A tiny synthetic labeled dataset (boxes on a table) written in the real on-disk formats, no mujoco.

Owns `write_synthetic_dataset`, for tests and benchmarks of the learning side where the simulation
stages are too slow: it writes a scenes dataset (`simgrasp.io.dataset`: meta.json, shards with
views.npz / clouds.npz / scene.json) and its labels (`simgrasp.io.labels`: labels_meta.json and
labels.npz per scene). Scenes are a few boxes at random positions and yaws on a table; the clouds
are box faces turned towards each camera plus the table; labels come from a simple geometric rule,
not from the analytic or physics stages: a cell is valid when the approach meets its face within 45°
of the normal, from above the table, and the closing axis lies within 30° of a box axis across the
face whose extent fits the gripper (≤ 0.09 m); its mu is the first of the friction list at least
tan(misalignment). Physical scores: every other valid cell is "verified" with the same mu. Only the
formats are real: these labels say nothing about physics.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.core.rng import make_rng
from simgrasp.core.transforms import look_at, make_T
from simgrasp.core.vocabulary import scene_dir_name
from simgrasp.data.grid import fibonacci_templates, frames_at_angle0
from simgrasp.io.atomic import atomic_write_json
from simgrasp.io.dataset import DATASET_KIND, shard_writer, write_meta
from simgrasp.io.labels import (
    LABELS_KIND,
    LABELS_META,
    LABELS_SCHEMA_VERSION,
    SceneLabels,
    write_scene_labels,
)
from simgrasp.io.meta import artifact_meta

FRICTION = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2)
DEPTHS = (0.01, 0.02, 0.03, 0.04)


def _grid_rotations(views: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(V, A, 3, 3) object-frame grasp axes [approach, closing, height] (approach = -view)."""
    x = -views
    y0, z0 = frames_at_angle0(x)
    c, s = np.cos(angles)[None, :, None], np.sin(angles)[None, :, None]
    y = c * y0[:, None] + s * z0[:, None]
    z = -s * y0[:, None] + c * z0[:, None]
    return np.stack([np.broadcast_to(x[:, None], y.shape), y, z], -1)


def _box_surface(size: np.ndarray, n: int, rng: np.random.Generator, faces: np.ndarray | None = None):
    """n points on the faces of an axis-aligned box centred at 0, with their outward normals."""
    face = rng.choice(faces if faces is not None else np.arange(6), n)
    axis, sign = face // 2, np.where(face % 2 == 0, -1.0, 1.0)
    u = rng.uniform(-0.5, 0.5, (n, 3)) * size
    u[np.arange(n), axis] = sign * size[axis] / 2
    normal = np.zeros((n, 3))
    normal[np.arange(n), axis] = sign
    return u, normal


def _labels(size: np.ndarray, pts: np.ndarray, normals: np.ndarray, R_og: np.ndarray,
            R_wo: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fc mu (P,V,A,D) NaN none, width (P,V,A,D), flags (P,V,A,D) uint8) of one box's grid."""
    p, (v, a) = len(pts), R_og.shape[:2]
    approach, closing = R_og[..., 0], R_og[..., 1]  # (V, A, 3) object frame
    facing = np.einsum("pk,vak->pva", -normals, approach) > np.cos(np.radians(45))
    from_above = (approach @ R_wo.T)[..., 2] < 0.3  # world-frame approach not pointing up (table)
    best_mu = np.full((p, v, a), np.nan)
    width = np.zeros((p, v, a))
    for k in range(3):
        across = np.abs(normals[:, k]) < 0.5  # box axis k lies in the face plane
        fits = size[k] <= 0.09
        cosang = np.abs(closing[..., k])  # (V, A)
        ok = across[:, None, None] & fits & (cosang > np.cos(np.radians(30)))[None]
        mu = np.tan(np.arccos(np.clip(cosang, 0, 1)))[None].repeat(p, 0)
        take = ok & (np.isnan(best_mu) | (mu < best_mu))
        best_mu = np.where(take, mu, best_mu)
        width = np.where(take, size[k] + 0.01, width)
    valid = facing & from_above[None] & np.isfinite(best_mu)
    fr = np.asarray(FRICTION)
    idx = np.searchsorted(fr, np.where(valid, best_mu, np.inf) - 1e-9)
    mu_list = np.where(idx < len(fr), fr[np.minimum(idx, len(fr) - 1)], np.nan)
    flags = np.where(valid, 0, 1).astype(np.uint8)  # 1 = FLAG_COLLIDES stands for "not a grasp"
    d = len(DEPTHS)
    rep = lambda x: np.repeat(x[..., None], d, -1)
    return rep(np.where(valid, mu_list, np.nan)).astype(np.float32), rep(width).astype(np.float32), rep(flags)


def _boxes(srng: np.random.Generator, n_boxes: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(sizes (3,) m, T_world_box (4, 4)) of a row of boxes at random depths and yaws along x."""
    sizes, poses = [], []
    for k in range(n_boxes):
        size = srng.uniform([0.03, 0.03, 0.03], [0.08, 0.08, 0.1])
        ang = srng.uniform(0, 2 * np.pi)
        pos = np.array([(k - (n_boxes - 1) / 2) * 0.11, srng.uniform(-0.04, 0.04), size[2] / 2])
        c, s = np.cos(ang), np.sin(ang)
        sizes.append(size)
        poses.append(make_T(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]), pos))
    return sizes, poses


def _cameras(srng: np.random.Generator, n_views: int) -> np.ndarray:
    """(n_views, 4, 4) T_world_camera around the scene, looking at its centre."""
    cams = []
    for v in range(n_views):
        az = 2 * np.pi * v / n_views + srng.uniform(-0.3, 0.3)
        el = srng.uniform(np.radians(40), np.radians(65))
        eye = 0.5 * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        cams.append(look_at(eye, np.zeros(3)))
    return np.stack(cams)


def _clouds(srng: np.random.Generator, T_wc: np.ndarray, sizes: list[np.ndarray], poses: list[np.ndarray],
            points_per_view: int) -> dict[str, np.ndarray]:
    """clouds.npz's arrays: per view the box faces turned towards the camera and the table."""
    n_boxes = len(sizes)
    all_pts, all_ids, offsets = [], [], [0]
    for v in range(len(T_wc)):
        eye = T_wc[v, :3, 3]
        pts, ids = [], []
        n_obj = points_per_view // (2 * n_boxes)
        for k in range(n_boxes):
            R, t = poses[k][:3, :3], poses[k][:3, 3]
            seen = [f for f in range(6) if (R[:, f // 2] * (1 if f % 2 else -1)) @ (eye - t) > 0 and f != 4]
            u, _ = _box_surface(sizes[k], n_obj, srng, np.array(seen))
            pts.append(u @ R.T + t)
            ids.append(np.full(n_obj, k))
        n_tab = points_per_view - n_obj * n_boxes
        tab = np.c_[srng.uniform(-0.25, 0.25, (n_tab, 2)), np.zeros(n_tab)]
        pts.append(tab)
        ids.append(np.full(n_tab, -1))
        all_pts.append(np.concatenate(pts))
        all_ids.append(np.concatenate(ids))
        offsets.append(offsets[-1] + points_per_view)
    return {"points": np.concatenate(all_pts).astype(np.float32),
            "object_id": np.concatenate(all_ids).astype(np.int16), "view_offsets": np.asarray(offsets, np.int64)}


def _scene_labels(srng: np.random.Generator, sizes: list[np.ndarray], poses: list[np.ndarray], views: np.ndarray,
                  angles: np.ndarray, R_og: np.ndarray, grasp_points: int) -> SceneLabels:
    """The geometric-rule labels of one scene's boxes (every other valid cell "verified")."""
    n_boxes = len(sizes)
    gp_o, gp_w, gp_id, fc, wd, fl = [], [], [], [], [], []
    for k in range(n_boxes):
        u, nrm = _box_surface(sizes[k], grasp_points, srng, np.array([0, 1, 2, 3, 5]))
        R, t = poses[k][:3, :3], poses[k][:3, 3]
        f, w_, g = _labels(sizes[k], u, nrm, R_og, R)
        gp_o.append(u)
        gp_w.append(u @ R.T + t)
        gp_id.append(np.full(grasp_points, k))
        fc.append(f)
        wd.append(w_)
        fl.append(g)
    fc_all = np.concatenate(fc)
    flags = np.concatenate(fl)
    valid_cells = np.flatnonzero(flags.reshape(-1) == 0)
    phys_cell = valid_cells[::2]
    return SceneLabels(
        views=views, angles=angles, depths=np.asarray(DEPTHS), R_object_grasp=R_og,
        analytic_friction=np.asarray(FRICTION), physics_friction=np.asarray(FRICTION),
        grasp_height=np.array(0.02), object_pose=np.stack(poses),
        object_point_offsets=np.arange(n_boxes + 1) * grasp_points,
        point_object_id=np.concatenate(gp_id), points_object=np.concatenate(gp_o),
        points_world=np.concatenate(gp_w), fc_score=fc_all, width=np.concatenate(wd), flags=flags,
        phys_cell=phys_cell, phys_outcome=np.where(np.isfinite(fc_all.reshape(-1)[phys_cell]), 0, 1),
        phys_reason=np.where(np.isfinite(fc_all.reshape(-1)[phys_cell]), 0, 4),
        phys_score=fc_all.reshape(-1)[phys_cell], phys_tested=np.full((len(phys_cell), len(FRICTION)), -1),
        phys_trials=np.ones(len(phys_cell)), phys_lifted_height=np.zeros(len(phys_cell)),
        phys_slip_distance=np.zeros(len(phys_cell)), phys_slip_angle=np.zeros(len(phys_cell)),
        phys_lifted_object=np.full(len(phys_cell), -1), phys_seed=np.full(len(phys_cell), -1),
        phys_weight=np.ones(len(phys_cell)),
    )


def _scene_record(sid: int, poses: list[np.ndarray]) -> dict[str, Any]:
    """scene.json of a synthetic scene (the SceneSpec layout)."""
    return {"scene_id": sid, "seed": sid, "family": "synthetic-boxes", "split": "seen", "library_hash": "",
            "objects": [{"name": f"box_{k}", "pos": poses[k][:3, 3].tolist(), "quat": [1.0, 0, 0, 0],
                         "friction": 0.8, "mass_kg": 0.1} for k in range(len(poses))],
            "table": {"size_xy": [0.6, 0.6], "thickness": 0.05, "friction": 0.8},
            "workspace_xy": [-0.2, 0.2, -0.2, 0.2], "settled": True, "extra": {"synthetic": True}}


def write_synthetic_dataset(root: str | Path, n_scenes: int = 2, n_views: int = 2, n_boxes: int = 3,
                            points_per_view: int = 6000, grasp_points: int = 24, grid_views: int = 24,
                            grid_angles: int = 6, seed: int = 0) -> Path:
    """Write a labeled synthetic dataset of `n_scenes` scenes under `root` and return `root`."""
    root = Path(root)
    write_meta(root, artifact_meta(DATASET_KIND, {"synthetic": True, "n_scenes": n_scenes}, seed, None,
                                   counts={"accepted": n_scenes, "failed": 0}))
    views = fibonacci_templates(grid_views)
    angles = np.arange(grid_angles) * (np.pi / grid_angles)
    R_og = _grid_rotations(views, angles)
    for sid in range(n_scenes):
        srng = make_rng(seed, sid)  # one stream per scene, drawn in this order: boxes, cameras, clouds, labels
        sizes, poses = _boxes(srng, n_boxes)
        T_wc = _cameras(srng, n_views)
        clouds = _clouds(srng, T_wc, sizes, poses, points_per_view)
        lab = _scene_labels(srng, sizes, poses, views, angles, R_og, grasp_points)
        with shard_writer(root, sid, {"status": "accepted", "seed": sid}) as tmp:
            np.savez(tmp / "views.npz", depth=np.zeros((n_views, 2, 2), np.float32),
                     segmentation=np.zeros((n_views, 2, 2), np.int16), K=np.eye(3), T_world_camera=T_wc)
            np.savez(tmp / "clouds.npz", points=clouds["points"], object_id=clouds["object_id"],
                     view_offsets=clouds["view_offsets"])
            atomic_write_json(tmp / "scene.json", _scene_record(sid, poses))
        write_scene_labels(root / "scenes" / scene_dir_name(sid), lab, {"seed": sid, "config_hash": "synthetic"})
    meta = artifact_meta(LABELS_KIND, {"synthetic": True}, seed, None, schema_version=LABELS_SCHEMA_VERSION,
                         grid={"views": views.tolist(), "angles": angles.tolist(), "depths": list(DEPTHS)})
    atomic_write_json(root / LABELS_META, meta)
    return root
