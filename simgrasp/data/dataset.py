"""`GraspDataset`: a torch Dataset of (scene, camera view) samples with per-point supervision.

Owns turning one view of a labeled scene into network inputs in the CAMERA frame (GraspNet trains in
the camera frame): the view's cloud cropped to the objects' workspace and sampled (or padded) to
`num_points` with a numpy Generator derived from (seed, epoch, sample index), the optional
augmentation (flip x -> -x about the camera's y-z plane, rotation about the camera's z axis), applied
to the points and to the labels' frames alike, objectness per point (object id >= 0), and the labels
of the grasp points near the cloud on the network's grid (`simgrasp.data.grid`), observed and clean.

Which grasp point a seed takes is decided per cloud point here (nearest grasp point of the same object
within `assign_radius`, else none; with ``far_seeds="nearest"`` the nearest however far); the seeds
themselves are picked inside the network, so the loss reads the assignment at the seed indices
(`simgrasp.data.assign`). `collate` pads the grasp-point arrays of a batch. The reader is numpy/json
only: no mujoco.
"""

from __future__ import annotations

import logging
import math
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch.utils.data import Dataset

from simgrasp.core.errors import DatasetError, InputError
from simgrasp.core.rng import make_rng
from simgrasp.core.transforms import invert_T
from simgrasp.data import grid as G
from simgrasp.data.config import DataConfig
from simgrasp.data.source import DatasetLabels, LabelProvider, LabelRows
from simgrasp.io.dataset import SceneDataset
from simgrasp.model.config import NetConfig

log = logging.getLogger(__name__)
VERSIONS = ("obs", "clean")
# Per grasp point of a sample: full cell grids (P', V_m, D_m, A_m), view targets (P', V_m) and best-angle
# targets (P', V_m, D_m) (`simgrasp.data.grid`), each observed and clean; "source" is clean only.
GRID_KEYS = tuple(f"{k}_{v}" for k in ("score", "width", "tol") for v in VERSIONS) + ("source",)
VIEW_KEYS = tuple(f"view_{v}" for v in VERSIONS)
BEST_KEYS = tuple(f"best_{k}_{v}" for k in G.BEST_KEYS for v in VERSIONS)
TARGET_KEYS = GRID_KEYS + VIEW_KEYS + BEST_KEYS


def workspace_mask(points_world: np.ndarray, margin: float, table_z: float) -> np.ndarray:
    """(N,) bool: the points inside the bounding box of the points above the table, plus `margin`.

    graspnet-baseline crops its clouds to a workspace around the objects. Here the box is estimated from
    the cloud itself (world frame = table frame, the table top at z = 0: points higher than `table_z` are
    on objects), never from ground-truth segmentation, so training (`GraspDataset`) and inference
    (`simgrasp.train.NetworkPlanner`) see the same kind of cloud. A cloud with nothing above the table is
    kept whole.
    """
    pts = np.asarray(points_world, dtype=np.float64)
    above = pts[:, 2] > table_z
    if not above.any():
        return np.ones(len(pts), dtype=bool)
    lo = pts[above].min(0) - margin
    hi = pts[above].max(0) + margin
    return np.all((pts >= lo) & (pts <= hi), axis=1)


def augmentation_matrix(flip: bool, angle: float) -> np.ndarray:
    """3x3 map from camera to augmented camera coordinates: R_z(angle) @ diag(-1 if flip, 1, 1)."""
    c, s = math.cos(angle), math.sin(angle)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return rz @ np.diag([-1.0 if flip else 1.0, 1.0, 1.0])


class GraspDataset(Dataset):
    """(scene, view) samples of a labeled scenes dataset for the network `net`.

    scenes: dataset root or an open `SceneDataset`. labels: a provider ``scene_id -> LabelRows``
    (default: `DatasetLabels(root, config.score, corruption)`). scene_ids / views: subsets (default:
    every accepted scene and every camera view). Call `set_epoch` before each epoch so that sampling
    and augmentation streams advance (they derive from (config.seed, epoch, index): no state to save).
    """

    def __init__(self, scenes: str | Path | SceneDataset, net: NetConfig, config: DataConfig | None = None,
                 labels: LabelProvider | None = None, corruption: str | None = None,
                 scene_ids: list[int] | None = None, views: list[int] | None = None,
                 cache_scenes: int = 32) -> None:
        self.scenes = scenes if isinstance(scenes, SceneDataset) else SceneDataset(scenes)
        self.net = net
        self.config = config or DataConfig(num_points=net.num_points)
        self.labels = labels or DatasetLabels(self.scenes.root, self.config.score, corruption)
        if scene_ids is None:
            ids = self.scenes.scene_ids
            if hasattr(self.labels, "scene_ids"):  # train on the accepted scenes that have labels
                labeled = set(self.labels.scene_ids())
                accepted, ids = ids, [i for i in ids if i in labeled]
                if ids and len(ids) < len(accepted):
                    log.warning("%s: only %d of %d accepted scenes are labelled; training on those (run "
                                "`simgrasp label %s` to label the rest)", self.scenes.root, len(ids),
                                len(accepted), self.scenes.root)
        else:
            ids = [int(i) for i in scene_ids]
        if not ids:
            raise DatasetError(f"{self.scenes.root}: no accepted scenes to train on")
        self.samples: list[tuple[int, int]] = []
        for sid in ids:
            n_views = len(self.camera_poses(sid))
            for v in (range(n_views) if views is None else views):
                if not 0 <= v < n_views:
                    raise InputError(f"view {v} out of range for scene {sid} ({n_views} views)")
                self.samples.append((sid, int(v)))
        self.epoch = 0
        self._cache: OrderedDict[int, dict[str, Any]] = OrderedDict()
        self._cache_size = max(1, cache_scenes)

    def __len__(self) -> int:
        return len(self.samples)

    def camera_poses(self, scene_id: int) -> np.ndarray:
        """(V, 4, 4) T_world_camera of a scene, read alone (the depth images stay on disk)."""
        # Checked against shard.json; a DatasetError names the scene if it is not accepted.
        return self.scenes.camera_poses(scene_id)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    # -- per scene (independent of the camera view and augmentation), cached -------------------------
    def scene_labels(self, scene_id: int) -> dict[str, Any]:
        """Label-grid codes and targets of one scene, both versions (cached; see `simgrasp.data.grid`)."""
        if scene_id in self._cache:
            self._cache.move_to_end(scene_id)
            return self._cache[scene_id]
        lab: LabelRows = self.labels(scene_id)
        entry: dict[str, Any] = {"labels": lab, "dmap": G.depth_map(lab.depths, self.net),
                                 "source": G.source_codes(lab)}
        codes = {v: G.label_grid_codes(lab, self.net, v) for v in VERSIONS}
        tol_clean = G.tolerance_codes(lab, codes["clean"]["score"], self.net)
        tol = {"clean": tol_clean, "obs": G.observed_tolerance(tol_clean, codes["obs"]["score"])}
        for v in VERSIONS:
            entry[f"score_{v}"], entry[f"width_{v}"], entry[f"tol_{v}"] = codes[v]["score"], codes[v]["width"], tol[v]
            entry[f"view_{v}"] = G.view_targets(codes[v]["score"], self.net)
            entry[f"best_{v}"] = G.best_angle_targets(codes[v]["score"], codes[v]["width"], tol[v], lab, self.net, v)
        entry["T_world_camera"] = self.camera_poses(scene_id)
        self._cache[scene_id] = entry
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return entry

    def rng(self, index: int) -> np.random.Generator:
        return make_rng(self.config.seed, 0 if self.config.fixed_sampling else self.epoch, index)

    def subset_key(self) -> int | None:
        """Which of the `DataConfig.point_subsets` fixed point subsets this epoch's samples use (None: a
        fresh subset from the sample's own stream). A subset k of sample i is the same in every epoch."""
        k = self.config.point_subsets
        return None if k == 0 else self.epoch % k

    def __getitem__(self, index: int) -> dict[str, Any]:
        sid, view = self.samples[index]
        cfg = self.config
        rng = self.rng(index)
        sl = self.scene_labels(sid)
        lab: LabelRows = sl["labels"]
        pts_w, oid = self.scenes.cloud(sid, view)
        pts_w = pts_w.astype(np.float64)
        oid = oid.astype(np.int64)
        if cfg.workspace_margin is not None:
            # The same crop the planner applies at inference (`workspace_mask`): it must not read the
            # ground-truth object ids, or the network trains on clouds it never sees at test time.
            inside = workspace_mask(pts_w, cfg.workspace_margin, cfg.table_z)
            pts_w, oid = pts_w[inside], oid[inside]
        if len(pts_w) == 0:
            raise DatasetError(f"scene {sid} view {view}: the cloud is empty; re-render the scene")
        n = cfg.num_points
        subset = self.subset_key()
        pick_rng = rng if subset is None else make_rng(cfg.seed, 1, subset, index)  # own stream per subset
        if len(pts_w) >= n:
            pick = pick_rng.choice(len(pts_w), n, replace=False)
        else:  # pad by repeating random points (graspnet-baseline)
            pick = np.concatenate([np.arange(len(pts_w)),
                                   pick_rng.choice(len(pts_w), n - len(pts_w), replace=True)])
        pts_w, oid = pts_w[pick], oid[pick]
        flip, angle = False, 0.0
        if cfg.augment:
            flip = bool(rng.random() < cfg.flip_probability)
            angle = float(rng.uniform(-cfg.max_rotation, cfg.max_rotation))
        aug = augmentation_matrix(flip, angle)
        T_cw = invert_T(sl["T_world_camera"][view])
        M = aug @ T_cw[:3, :3]  # world -> augmented camera (rotation part, may be a reflection)
        t = aug @ T_cw[:3, 3]
        pts = pts_w @ M.T + t
        gp_all = lab.points_world @ M.T + t
        # Assignment: nearest grasp point of the same object within the radius (docs/design.md §9).
        point_gp = np.full(n, -1, dtype=np.int64)
        for o in np.unique(oid[oid >= 0]):
            cand = np.flatnonzero(lab.point_object_id == o)
            if not len(cand):
                continue
            mine = np.flatnonzero(oid == o)
            bound = math.inf if cfg.far_seeds == "nearest" else cfg.assign_radius
            d, j = cKDTree(gp_all[cand]).query(pts[mine], k=1, distance_upper_bound=bound)
            hit = np.isfinite(d)
            point_gp[mine[hit]] = cand[j[hit]]
        used, local = np.unique(point_gp[point_gp >= 0], return_inverse=True)
        point_local = np.full(n, -1, dtype=np.int64)
        point_local[point_gp >= 0] = local
        out: dict[str, Any] = {
            "points": torch.from_numpy(pts.astype(np.float32)),
            "objectness": torch.from_numpy((oid >= 0).astype(np.int64)),
            "object_id": torch.from_numpy(oid),
            "point_gp": torch.from_numpy(point_local),
            "gp_xyz": torch.from_numpy(gp_all[used].astype(np.float32)),
            "gp_index": torch.from_numpy(used.astype(np.int64)),
            "scene_id": sid, "view": view, "flip": flip, "angle": angle, "subset": -1 if subset is None else subset,
            "T_world_camera": torch.from_numpy(sl["T_world_camera"][view].copy()),
            "augmentation": torch.from_numpy(aug),
        }
        R_cam_obj = np.einsum("ij,ojk->oik", M, lab.T_world_object[:, :3, :3]) if len(lab.T_world_object) \
            else np.zeros((0, 3, 3))
        vmap, amap = G.map_views_and_angles(R_cam_obj, lab.views, lab.angles, self.net)
        out.update(self._model_targets(sl, used, vmap, amap))
        return out

    def _model_targets(self, sl: dict[str, Any], used: np.ndarray, vmap: np.ndarray, amap: np.ndarray
                       ) -> dict[str, torch.Tensor]:
        """The scene's label-grid codes and targets of the grasp points `used`, on the network's grid."""
        pobj = sl["labels"].point_object_id
        a_m, d_m = self.net.num_angle, self.net.num_depth
        out: dict[str, torch.Tensor] = {}
        for v in VERSIONS:
            sc = sl[f"score_{v}"]
            for k in ("score", "width", "tol"):
                out[f"{k}_{v}"] = torch.from_numpy(G.to_model_grid(sl[f"{k}_{v}"], used, pobj, vmap, amap, sl["dmap"],
                                                                  a_m, d_m, priority=sc))
            out[f"view_{v}"] = torch.from_numpy(G.view_to_model_grid(sl[f"view_{v}"], used, pobj, vmap))
            best = G.best_to_model_grid(sl[f"best_{v}"], used, pobj, vmap, amap, sl["dmap"], d_m)
            out.update({f"best_{k}_{v}": torch.from_numpy(best[k]) for k in G.BEST_KEYS})
        out["source"] = torch.from_numpy(G.to_model_grid(sl["source"], used, pobj, vmap, amap, sl["dmap"], a_m, d_m,
                                                         priority=sl["score_clean"]))
        return out


def collate(samples: list[dict[str, Any]]) -> dict[str, Any]:
    """Stack a batch; grasp-point arrays are padded to the batch's largest count with IGNORE codes."""
    out: dict[str, Any] = {}
    for k in ("points", "objectness", "object_id", "point_gp", "T_world_camera", "augmentation"):
        out[k] = torch.stack([s[k] for s in samples])
    for k in ("scene_id", "view", "flip", "angle"):
        out[k] = [s[k] for s in samples]
    pmax = max(1, max(len(s["gp_xyz"]) for s in samples))
    for k in TARGET_KEYS:
        shape = samples[0][k].shape[1:]
        buf = torch.full((len(samples), pmax, *shape), G.IGNORE, dtype=torch.int8)
        for i, s in enumerate(samples):
            buf[i, : len(s[k])] = s[k]
        out[k] = buf
    xyz = torch.zeros(len(samples), pmax, 3)
    for i, s in enumerate(samples):
        xyz[i, : len(s["gp_xyz"])] = s["gp_xyz"]
    out["gp_xyz"] = xyz
    return out
