"""Which head limits a trained network: decode grasps with some heads replaced by their training targets.

Usage (docs/benchmarks.md, "Crop density", has the exact command):

    .venv/bin/python scripts/diag_grid_oracle.py --dataset LABELED_DIR --run RUN_DIR \
        [--modes network score view-targets all-targets] [--scenes 8] [--views 0 1]

For each labeled (scene, view) the cloud is sampled as in training (no augmentation), the network runs,
and `simgrasp.data.seed_targets` reads the targets at its seeds on the network's own grid. Modes:

* ``network``: the network's outputs, decoded as the planner does (one point subset, view weight);
* ``score``: the network's view, angle, width and tolerance; the target score at those cells;
* ``view-targets``: the network's view; target score, angle (the best target score), width and tolerance;
* ``all-targets``: the best labeled view of each seed as well.

Each mode's grasps pass the planner's observed-cloud gripper check and are scored with simgrasp's
analytic AP (`simgrasp.evaluate`). Printed per mode: AP, the share of the best 1 and 5 grasps per view
in force closure at their object's friction ("proxy"), and the Spearman correlation of the decoded score
with −μ over the force-closure grasps (how well the score ranks quality). The dataset must be labeled
(the targets come from its labels): use training scenes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.stats import spearmanr

from simgrasp.core.grasp import GraspSet
from simgrasp.core.planner import Observation
from simgrasp.data import DataConfig, GraspDataset, collate, seed_targets
from simgrasp.data.assign import label_view_index
from simgrasp.evaluate.runner import evaluate_planner
from simgrasp.evaluate.settings import EvaluateConfig
from simgrasp.gripper.cloud_check import cloud_collides, voxel_mean
from simgrasp.model import decode_grasps
from simgrasp.train.planner import NetworkPlanner

MODES = ("network", "score", "view-targets", "all-targets")


def _one_hot(codes: torch.Tensor, k: int, fill: int) -> torch.Tensor:
    """Logits that decode to class `codes` (MISSING / IGNORE codes become class `fill`)."""
    c = torch.where(codes < 0, torch.full_like(codes, fill), codes).clamp(0, k - 1).long()
    return torch.zeros(*c.shape, k).scatter_(-1, c[..., None], 30.0)


class TargetPlanner:
    """A planner whose grasps come from the network with some heads replaced by their targets."""

    def __init__(self, planner: NetworkPlanner, dataset: GraspDataset, mode: str) -> None:
        self.planner, self.dataset, self.mode = planner, dataset, mode
        self.name = f"targets:{mode}"
        self.index = {s: i for i, s in enumerate(dataset.samples)}

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "mode": self.mode}

    def plan(self, observation: Observation) -> GraspSet:
        p, cfg = self.planner, self.planner.net
        batch = collate([self.dataset[self.index[(observation.scene_id, observation.view)]]])
        with torch.no_grad():
            fn = (lambda o: label_view_index(batch, o, 1.0)) if self.mode == "all-targets" else None
            out = p.model(batch["points"], view_fn=fn)
            t = seed_targets(batch, out)
        o = dict(out)
        if self.mode != "network":
            score = torch.where(t["score_obs"] < 0, torch.zeros_like(t["score_obs"]), t["score_obs"])
            o["score_logits"] = _one_hot(score, cfg.score_bins.num, 0)
        if self.mode in ("view-targets", "all-targets"):
            # The best target score's angle (the first on ties, as the angle target).
            a = score.shape[-1]
            o["angle_logits"] = score.float() + 1e-3 * torch.arange(a, 0, -1).float()
            o["width_logits"] = _one_hot(t["width_obs"], cfg.width_bins.num, cfg.width_bins.num - 3)
            o["tolerance_logits"] = _one_hot(t["tol_obs"], cfg.tolerance_bins.num, 0)
            o["objectness_logits"] = _one_hot((t["objectness"] > 0).long(), 2, 0)
        rows = decode_grasps(o, cfg, width_scale=p.width_scale, view_weight=self.mode == "network")
        gs = GraspSet.from_graspgroup_array(rows)
        T = observation.T_world_camera
        world = GraspSet(gs.score, gs.width, gs.height, gs.depth, np.einsum("ij,njk->nik", T[:3, :3], gs.rotation),
                         gs.translation @ T[:3, :3].T + T[:3, 3], gs.object_id)
        cloud = voxel_mean(observation.points_world, p.voxel)
        return world[np.flatnonzero(~cloud_collides(cloud, world, p.geometry, p.approach_back))]


def run_mode(dataset: Path, planner: NetworkPlanner, ds: GraspDataset, mode: str, scenes: int,
             views: tuple[int, ...]) -> dict[str, float]:
    """AP, proxy top-1 / top-5 and Spearman(score, −μ) of one mode."""
    friction = {}
    for sd in sorted(Path(dataset, "scenes").iterdir()):
        d = json.loads((sd / "scene.json").read_text())
        friction[d["scene_id"]] = [o["friction"] for o in d["objects"]]
    cfg = EvaluateConfig(mode="analytic", split="all", max_scenes=scenes, views=views, plots=False)
    doc = evaluate_planner(dataset, TargetPlanner(planner, ds, mode), cfg).document
    top: dict[int, list[float]] = {1: [], 5: []}
    score, quality = [], []
    for s in doc["scenes"]:
        mu = friction[s["scene_id"]]
        for v in s["views"]:
            q = np.asarray(v["ap"]["quality"], dtype=float)
            obj = np.asarray(v["ap"]["object_id"], dtype=int)
            ok = (q > 0) & (q <= np.asarray([mu[i] for i in obj])) if len(q) else np.zeros(0, bool)
            for k, hits in top.items():
                hits.append(float(ok[:k].mean()) if len(ok) else 0.0)
            score += list(v["ap"]["score"])
            quality += list(q)
    S, Q = np.asarray(score), np.asarray(quality)
    fc = Q > 0
    return {"AP": doc["aggregate"]["all"]["AP"], "proxy_top1": float(np.mean(top[1])),
            "proxy_top5": float(np.mean(top[5])), "spearman": float(spearmanr(S[fc], -Q[fc])[0])}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, required=True, help="a labeled dataset (training scenes)")
    ap.add_argument("--run", type=Path, required=True, help="a RUN_DIR written by simgrasp train")
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--views", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    planner = NetworkPlanner(args.run, threads=1)
    data = dict(planner.train_config.get("data") or {})
    data["augment"] = False
    ds = GraspDataset(args.dataset, planner.net, DataConfig(**data))
    rows = []
    for mode in args.modes:
        r = {"mode": mode, **run_mode(args.dataset, planner, ds, mode, args.scenes, tuple(args.views))}
        rows.append(r)
        print(f"| {mode} | {r['AP']:.1f} | {r['proxy_top1']:.2f} | {r['proxy_top5']:.2f} | {r['spearman']:.2f} |",
              flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
