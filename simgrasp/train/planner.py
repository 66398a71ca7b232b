"""`NetworkPlanner`: a trained checkpoint as a `simgrasp.core.planner.Planner`.

`plan(observation)` (the protocol) and `plan_cloud(points_camera (N, 3), T_world_camera (4, 4))` return
grasps in the WORLD frame (GraspGroup layout, docs/design.md §3); the planner reads only the observed
cloud and the camera pose. The cloud is first cropped to the workspace exactly as the run's training
samples were (`simgrasp.data.workspace_mask` with the run's `workspace_margin` and `table_z`: the box of
the points above the table, in the world frame), because a network fed the whole view (mostly table, at a
point density it never saw) classifies nothing as an object. Then it is sampled or padded to the
network's point count with a numpy Generator seeded per call from the planner's seed (same cloud, same
grasps), run in eval mode and decoded with `simgrasp.model.decode_grasps` (objectness filter, best angle
and depth per seed, score x tolerance as graspnet-baseline's test-time decoding), then mapped from the
camera frame to the world frame. Object ids are -1 (the network does not segment instances). `describe()`
carries the run's training record (`loss_record`), which the results tables print beside every network
row.

BatchNorm at inference (`bn_stats`): "cloud" (default) normalises with the statistics of the cloud
being planned (train-mode BatchNorm, running averages untouched), "running" with the stored running
averages (plain eval mode). Why: trained with batches of 2 clouds, BatchNorm normalises per batch, and a
briefly trained network separates objects from the table relative to its batch's statistics, so with
running averages a demo-sized run classifies almost no seed as an object (docs/benchmarks.md);
per-cloud statistics match what the network saw in training.

Widths are decoded x `width_scale` = 1.2, as graspnet-baseline's pred_decode does. `passes` (default
16): the network runs on that many different point subsets of the cropped cloud and the grasps of all
passes are pooled (sorted by score): one pass of the `cpu` network (256 seeds) leaves fewer grasps a
view after NMS than the AP's top 50, and more passes give more seeds on the same cloud.
`view_weight` (default on): the score is also multiplied by the predicted view score of the seed's
chosen approach. `cloud_check` (default on): grasps whose
fingers, palm or last `approach_back` m of approach sweep hold a point of the observed cloud (the whole
view, table included, voxelised at `voxel`) are dropped, with the same test and settings the analytic
planner picks its approaches with (`simgrasp.gripper.cloud_check`), so the two planners know the same
about the scene. docs/results.md, "Decoding", measures each setting on validation piles.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.core.planner import Observation
from simgrasp.data import DataConfig, workspace_mask
from simgrasp.gripper.cloud_check import APPROACH_BACK, CLOUD_VOXEL, cloud_collides, voxel_mean
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.model import NetConfig, build_model, decode_grasps
from simgrasp.train.checkpoint import load_checkpoint
from simgrasp.train.compute import torch_threads

DEFAULT_WIDTH_SCALE = 1.2  # graspnet-baseline's pred_decode
DEFAULT_PASSES = 16  # point subsets pooled per view (docs/results.md, "Decoding")


def _net_from_dict(d: dict) -> NetConfig:
    from simgrasp.model.config import BinSpec

    kw = dict(d)
    for k in ("view_bins", "score_bins", "width_bins", "tolerance_bins"):
        kw[k] = BinSpec(**kw[k])
    for k, v in kw.items():
        if isinstance(v, list):
            kw[k] = tuple(tuple(x) if isinstance(x, list) else x for x in v)
    return NetConfig(**kw)


def loss_record(train_config: dict[str, Any]) -> dict[str, Any]:
    """The resolved training record of a run, from its stored TrainConfig: the loss and every parameter
    it resolved to, the corruption overlay and the score source. The results tables print it beside each
    network row (`simgrasp.evaluate.report`); this is the one place that reads it from a run."""
    c = dict(train_config or {})
    params = c.get("loss_params") or []
    rec: dict[str, Any] = {"loss": c.get("loss"), **{str(k): v for k, v in (dict(params) if params else {}).items()}}
    if c.get("noisy_delta") is not None:
        rec["noisy_delta"] = c["noisy_delta"]
    rec["corruption"] = c.get("corruption")
    rec["score"] = c.get("score")
    rec["epochs"] = c.get("epochs")
    return rec


class NetworkPlanner:
    """A checkpoint (RUN directory or checkpoint.pt) as a planner.

    name: the results' row label (default: the run directory's name). topk: keep the best `topk` grasps
    left after the cloud check (None: every object seed's of every pass). seed: sampling of the cloud.
    min_grasps: `decode_grasps`' fallback when fewer seeds are classified as objects (0: none).
    threads: torch threads during a call (None: the package policy, `simgrasp.train.compute`).
    use_teacher: plan with the EMA teacher's weights when the run has one. use_tolerance: score x
    predicted tolerance (graspnet-baseline's decoding; False ranks by the score head alone).
    width_scale: decoded widths x this (graspnet-baseline: 1.2). passes: forward passes on different
    point subsets whose grasps are pooled (1: one subset, graspnet-baseline's).
    cloud_check: drop grasps blocked by the observed cloud; view_weight: score x the chosen view's
    predicted view score (module docstring).
    """

    def __init__(self, checkpoint: str | Path, name: str | None = None, topk: int | None = None, seed: int = 0,
                 threads: int | None = None, device: str = "cpu", use_teacher: bool = False,
                 min_grasps: int = 0, bn_stats: str = "cloud", use_tolerance: bool = True,
                 width_scale: float = DEFAULT_WIDTH_SCALE, passes: int = DEFAULT_PASSES,
                 cloud_check: bool = True, view_weight: bool = True, voxel: float = CLOUD_VOXEL,
                 approach_back: float = APPROACH_BACK,
                 geometry: GripperGeometry | None = None) -> None:
        self.path = Path(checkpoint)
        if not self.path.exists():
            raise InputError(f"planner {checkpoint}: no such run directory or checkpoint; pass a RUN_DIR written by "
                             "`simgrasp train`, or analytic|random|oracle|grasps:FOLDER")
        self.name = name or (self.path.name if self.path.is_dir() else self.path.parent.name)
        doc = load_checkpoint(checkpoint)
        self.net = _net_from_dict(doc["net"])
        self.model = build_model(self.net, seed=0)
        state = doc["model"]
        if use_teacher:
            if doc.get("teacher") is None:
                raise InputError(f"{checkpoint} has no EMA teacher; plan with use_teacher=False")
            state = {k[len("module."):]: v for k, v in doc["teacher"].items() if k.startswith("module.")}
        self.model.load_state_dict(state)
        self.model.to(device).eval()
        self.device = device
        self.topk, self.seed, self.threads = topk, int(seed), threads
        self.min_grasps = int(min_grasps)
        if not width_scale > 0 or int(passes) < 1:
            raise InputError(f"width_scale={width_scale}, passes={passes}: need width_scale > 0 and passes >= 1")
        self.width_scale, self.passes, self.view_weight = float(width_scale), int(passes), bool(view_weight)
        self.cloud_check, self.voxel, self.approach_back = bool(cloud_check), float(voxel), float(approach_back)
        self.geometry = GripperGeometry() if geometry is None else geometry
        self.use_tolerance, self.use_teacher = bool(use_tolerance), bool(use_teacher)
        self.train_config = dict(doc.get("config") or {})
        if bn_stats not in ("cloud", "running"):
            raise InputError(f"bn_stats={bn_stats!r}; use 'cloud' or 'running'")
        self.bn_stats = bn_stats
        if bn_stats == "cloud":
            self.model.train()  # BatchNorm from the batch (one cloud); nothing else in the net differs in train mode
            for m in self.model.modules():
                if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
                    m.momentum = 0.0  # running averages stay as trained
        self.epoch = int(doc["epoch"])
        # Runs written before DataConfig had table_z stored only the margin; the defaults stand in.
        data = dict(doc.get("config", {}).get("data") or {})
        default = DataConfig()
        self.workspace_margin = data.get("workspace_margin", default.workspace_margin)
        self.table_z = float(data.get("table_z", default.table_z))

    def describe(self) -> dict[str, Any]:
        """The results' record of this planner: the run, its network and its training record."""
        return {"name": self.name, "kind": "network", "path": str(self.path), "net": self.net.name,
                "epoch": self.epoch, "use_teacher": self.use_teacher, "use_tolerance": self.use_tolerance,
                "bn_stats": self.bn_stats, "seed": self.seed, "width_scale": self.width_scale, "passes": self.passes,
                "view_weight": self.view_weight,
                "cloud_check": self.cloud_check, "voxel": self.voxel, "approach_back": self.approach_back,
                "loss": loss_record(self.train_config)}

    def plan(self, observation: Observation) -> GraspSet:
        """World-frame grasps from the observation's camera-frame cloud (the `Planner` protocol)."""
        return self.plan_cloud(observation.points_camera, observation.T_world_camera)  # type: ignore[arg-type]  # filled in by Observation.__post_init__

    def crop(self, points_camera: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
        """The camera-frame points inside the training workspace crop (all of them without a crop)."""
        if self.workspace_margin is None:
            return points_camera
        world = points_camera @ T_world_camera[:3, :3].T + T_world_camera[:3, 3]
        return points_camera[workspace_mask(world, float(self.workspace_margin), self.table_z)]

    def sample(self, points: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Indices of `num_points` points of the cloud (without replacement, padded by repeats); `rng`
        (default: a Generator seeded by the planner's seed) draws them."""
        n, want = len(points), self.net.num_points
        rng = np.random.default_rng(self.seed) if rng is None else rng
        if n >= want:
            return rng.choice(n, want, replace=False)
        return np.concatenate([np.arange(n), rng.choice(n, want - n, replace=True)])

    def plan_cloud(self, points_camera: np.ndarray, T_world_camera: np.ndarray) -> GraspSet:
        """World-frame grasps from a camera-frame cloud (N, 3) and the camera pose T_world_camera."""
        pts = np.asarray(points_camera, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or not len(pts):
            raise InputError(f"points_camera must be a non-empty (N, 3) camera-frame cloud, got {pts.shape}")
        T = np.asarray(T_world_camera, dtype=np.float64)
        if T.shape != (4, 4):
            raise InputError(f"T_world_camera must be a 4x4 transform, got {T.shape}")
        full = pts
        pts = self.crop(pts, T)
        rng = np.random.default_rng(self.seed)  # one stream for all passes: pass 0 is the single-pass subset
        found = []
        with torch_threads(self.threads), torch.no_grad():  # the package's thread policy (simgrasp.train.compute)
            for _ in range(self.passes):
                # One cloud per forward: with per-cloud BatchNorm (bn_stats="cloud") a batch would mix statistics.
                x = torch.from_numpy(pts[self.sample(pts, rng)].astype(np.float32))[None].to(self.device)
                found.append(decode_grasps(self.model(x), self.net, min_grasps=self.min_grasps,
                                           use_tolerance=self.use_tolerance, width_scale=self.width_scale,
                                           view_weight=self.view_weight))
        rows = np.concatenate(found)
        rows = rows[np.argsort(-rows[:, 0], kind="stable")]
        gs = GraspSet.from_graspgroup_array(rows)
        R = np.einsum("ij,njk->nik", T[:3, :3], gs.rotation)
        t = gs.translation @ T[:3, :3].T + T[:3, 3]
        out = GraspSet(gs.score, gs.width, gs.height, gs.depth, R, t, gs.object_id)
        if self.cloud_check and len(out):
            cloud = voxel_mean(full @ T[:3, :3].T + T[:3, 3], self.voxel)
            out = out[np.flatnonzero(~cloud_collides(cloud, out, self.geometry, self.approach_back))]
        return out if self.topk is None else out[: self.topk]  # the best `topk` of the unblocked grasps
