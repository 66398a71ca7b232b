"""Do the judges of a grasp agree? Labels vs the trial's pre-grasp check vs the AP evaluator, per family.

Part 1 ("agreement"), per scene family (`scenes/<family>.toml`: pile, packed, bin; split seen, library
objects), on settled scenes of scene seeds no other benchmark uses (`--seed`, default 2626):

* the analytic labels of every object (`label_scene_analytic`, the default grid) and their valid cells;
* a uniform sample of `--per-scene` valid cells per scene, judged by
  - the trial's checks before simulation (`gripper_in_table`, `collision_at_pregrasp`: what
    `run_trials` decides before it simulates anything; no trial is simulated),
  - the AP evaluator's collision test (`SceneGeometry.collides`, the grasp's own width and depth).

A valid cell should pass both: the table reports the share that fails each.

Part 2 (`--ap`): per family and split (`--splits`: seen, similar, novel), `--ap-scenes` generated scenes
(rendered clouds, `--views` views, labels on the default grid without physics), evaluated by the oracle, the analytic
baseline and the random planner (`evaluate_planner`, analytic AP): the oracle must be the ceiling and the
baseline above random.

The script runs against older checkouts too (the "before" column: `git archive <commit> | tar -x -C DIR`
then `PYTHONPATH=DIR python DIR_OF_THIS/bench_one_rule.py`): where the one collision rule does not exist
yet it calls the older checks (MuJoCo penetration at the pre-grasp, the table depth against the table
allowance).

    .venv/bin/python scripts/bench_one_rule.py --scenes 4 --per-scene 300 --ap --out /tmp/one_rule.json

Everything is deterministic given the seeds; timings depend on the machine's load.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(os.environ.get("SIMGRASP_ROOT", Path(__file__).resolve().parents[1]))
if "PYTHONPATH" not in os.environ:
    sys.path.insert(0, str(ROOT))

import simgrasp
from simgrasp.assets.library import Library
from simgrasp.candidates import label_scene_analytic
from simgrasp.core.rng import derive_seed, make_rng
from simgrasp.evaluate.ap import SceneGeometry
from simgrasp.physics.config import TrialConfig
from simgrasp.physics.model import TrialModel

FAMILIES = ("pile", "packed", "bin")


def make_scenes(family: str, library: Library, count: int, seed: int) -> list:
    from simgrasp.scenes.config import load_scene_config
    from simgrasp.scenes.settle import make_scene

    cfg = dataclasses.replace(load_scene_config(ROOT / "scenes" / f"{family}.toml"), split="seen")
    out = []
    for i in range(count):
        res = make_scene(cfg, library, i, derive_seed(seed, i))
        if res.spec is not None:
            out.append(res.spec)
    return out


def trial_checks(tm, grasps) -> tuple[np.ndarray, np.ndarray]:
    """(in_table, collision_at_pregrasp) as `run_trials` decides them before simulating."""
    from simgrasp.physics import checks

    if hasattr(checks, "rule_checks"):
        return checks.rule_checks(tm, grasps)
    from simgrasp.physics.protocol import trial_poses  # the checks before the one collision rule

    cfg = tm.config
    poses = trial_poses(grasps, cfg)
    depth = checks.table_depth(cfg.geometry, poses, tuple(0.5 * np.asarray(tm.scene.table.size_xy)))
    in_table = depth > cfg.table_allowance
    pre = np.zeros(len(grasps), dtype=bool)
    rest = np.nonzero(~in_table)[0]
    q = checks.pregrasp_qpos(tm, poses)
    pre[rest] = checks.pregrasp_collisions(tm, poses[rest], q[rest], cfg.pregrasp_penetration)
    return in_table, pre


def agreement(family: str, library: Library, args) -> dict:
    t0 = time.perf_counter()
    scenes = make_scenes(family, library, args.scenes, args.seed)
    rng = make_rng(args.seed, 7)
    rows = []
    for spec in scenes:
        al = label_scene_analytic(spec, library)
        valid = np.flatnonzero(al.valid)
        pick = np.sort(rng.choice(valid, size=min(args.per_scene, len(valid)), replace=False)) if len(valid) else valid
        g = al.to_graspset("graspnet", mask=pick)
        in_table, pre = trial_checks(TrialModel(spec, library, TrialConfig.reference()), g)
        ev = SceneGeometry(spec, library).collides(g)
        rows.append({"scene_id": int(spec.scene_id), "objects": len(spec.objects), "cells": len(al),
                     "valid": len(valid), "sampled": len(pick), "gripper_in_table": int(in_table.sum()),
                     "collision_at_pregrasp": int(pre.sum()), "evaluator_collides": int(ev.sum()),
                     "either": int((in_table | pre | ev).sum())})
        print(f"[{family}] scene {spec.scene_id}: {rows[-1]}", flush=True)
    tot = {k: int(sum(r[k] for r in rows)) for k in ("valid", "sampled", "gripper_in_table", "collision_at_pregrasp",
                                                    "evaluator_collides", "either")}
    n = max(tot["sampled"], 1)
    return {"family": family, "scenes": rows, **tot,
            "share_failing_trial_checks": (tot["gripper_in_table"] + tot["collision_at_pregrasp"]) / n,
            "share_evaluator_collides": tot["evaluator_collides"] / n, "share_any": tot["either"] / n,
            "wall_s": time.perf_counter() - t0}


def ap_ordering(family: str, split: str, library_dir: str | None, args, work: Path) -> dict:
    from simgrasp.evaluate.planners import AnalyticPlanner, OraclePlanner, RandomPlanner
    from simgrasp.evaluate.runner import evaluate_planner
    from simgrasp.evaluate.settings import EvaluateConfig
    from simgrasp.labels.config import LabelConfig
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels
    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    root = work / f"{family}_{split}"
    cfg = ScenesConfig(count=args.ap_scenes, seed=derive_seed(args.seed, 11), views=args.views, split=split, ply=False,
                       no_progress=True)
    run_scenes(cfg, ScenesInputs(ROOT / "scenes" / f"{family}.toml",
                                 library=Path(library_dir) if library_dir else None), root)
    run_labels(LabelsConfig(LabelConfig(physics_budget=0), threads=1, no_progress=True), LabelsInputs(), root)
    out = {}
    for p in (OraclePlanner(), AnalyticPlanner(), RandomPlanner()):
        doc = evaluate_planner(root, p, EvaluateConfig(mode="analytic")).document
        views = [v for s in doc["scenes"] for v in s["views"]]
        out[p.name] = {"AP": doc["aggregate"]["all"]["AP"],
                       "collisions_in_selected": int(sum(v["ap"]["n_collision"] for v in views)),
                       "selected": int(sum(v["ap"]["n_selected"] for v in views))}
    ap = {k: v["AP"] for k, v in out.items()}
    print(f"[{family} {split}] AP {ap}", flush=True)
    return {"family": family, "split": split, "scenes": args.ap_scenes, "views": args.views, **out,
            "oracle_ge_analytic_ge_random": bool(ap["oracle"] >= ap["analytic"] >= ap["random"])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--families", nargs="+", default=list(FAMILIES))
    ap.add_argument("--scenes", type=int, default=4, help="settled scenes per family (agreement)")
    ap.add_argument("--per-scene", type=int, default=300, help="valid cells sampled per scene")
    ap.add_argument("--seed", type=int, default=2626)
    ap.add_argument("--ap", action="store_true", help="also the AP ordering per family and split")
    ap.add_argument("--ap-scenes", type=int, default=2)
    ap.add_argument("--views", type=int, default=2)
    ap.add_argument("--library", default=None)
    ap.add_argument("--skip-agreement", action="store_true")
    ap.add_argument("--splits", nargs="+", default=["seen", "similar", "novel"], help="splits of the AP part")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    library = Library.load(args.library)
    report: dict = {"command": "scripts/bench_one_rule.py " + " ".join(sys.argv[1:]), "simgrasp": simgrasp.__file__,
                    "machine": f"{os.cpu_count()} CPU cores", "load_average_at_start": list(os.getloadavg()),
                    "agreement": [], "ap": []}

    def save() -> None:
        if args.out:
            args.out.write_text(json.dumps(report, indent=1))

    if not args.skip_agreement:
        for fam in args.families:
            report["agreement"].append(agreement(fam, library, args))
            save()
    if args.ap:
        with tempfile.TemporaryDirectory(prefix="one_rule_") as tmp:
            for fam in args.families:
                for split in args.splits:
                    report["ap"].append(ap_ordering(fam, split, args.library, args, Path(tmp)))
                    save()
    report["load_average_at_end"] = list(os.getloadavg())
    save()
    print("family  valid-sampled  trial-check fails  evaluator collides")
    for r in report["agreement"]:
        print(f"{r['family']:7s} {r['sampled']:8d} {100 * r['share_failing_trial_checks']:10.2f}% "
              f"{100 * r['share_evaluator_collides']:10.2f}%")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
