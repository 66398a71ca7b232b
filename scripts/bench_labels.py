"""Benchmark of the labels stage (simgrasp.labels) on 10-object piles: time per scene split by stage.

For each grid (default, GraspNet's full grid) on the same settled piles: the scenes stage (sample,
settle, render, write; `simgrasp.stages.scenes.run_scenes`), the analytic stage cold (fresh candidate
cache) and warm, and the physics stage on a stratified budget (TrialConfig.fast(), bisection over the
physics mu list). Reports analytic candidates/s per core (CPU time of one process), physics-verified
labels/s and trials/s (wall, `--threads` trial threads), and extrapolates a 100-scene dataset.

    .venv/bin/python scripts/bench_labels.py --scenes 2 --budget 300 --threads 2 --out bench_labels.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simgrasp.assets.library import Library
from simgrasp.candidates import CandidateConfig, label_scene_analytic
from simgrasp.io.dataset import SceneDataset
from simgrasp.labels.config import LabelConfig
from simgrasp.labels.scene import physics_stage, select_cells
from simgrasp.scenes.spec import SceneSpec
from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--budget", type=int, default=300, help="physics budget per scene")
    ap.add_argument("--threads", type=int, default=2, help="trial threads")
    ap.add_argument("--grids", default="default,graspnet")
    ap.add_argument("--points", type=int, default=None, help="grasp points per object (default: the grid's)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    work = Path(tempfile.mkdtemp(prefix="bench_labels_"))
    cfg = ScenesConfig(count=args.scenes, seed=args.seed, n_objects=(args.objects, args.objects), no_progress=True)
    t0 = time.perf_counter()
    srep = run_scenes(cfg, ScenesInputs(ROOT / "scenes" / "pile.toml"), work / "ds")
    scenes_s = (time.perf_counter() - t0) / max(1, args.scenes)
    scenes_cpu = float(srep.timings_mean_s.get("cpu_s", scenes_s))
    dset = SceneDataset(work / "ds")
    library = Library.load(None)
    specs = [SceneSpec.from_json(dset.scene_json(i)) for i in dset.scene_ids]
    out: dict = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                             "python": platform.python_version(),
                             "load_avg_start": os.getloadavg()},
                 "scenes": len(specs), "objects": args.objects, "budget": args.budget, "threads": args.threads,
                 "scenes_stage_s_per_scene": scenes_s, "scenes_stage_cpu_s_per_scene": scenes_cpu,
                 "scenes_stage_timings": dict(srep.timings_mean_s),
                 "grids": {}}
    for grid in args.grids.split(","):
        cache = work / f"cache_{grid}"
        extra = {} if args.points is None else {"n_points": args.points}
        cand = (CandidateConfig.graspnet if grid == "graspnet" else CandidateConfig)(cache_dir=str(cache), **extra)
        lcfg = LabelConfig(candidates=cand, grid=grid, physics_budget=args.budget)
        rows = []
        for k, spec in enumerate(specs):
            c0, t0 = time.process_time(), time.perf_counter()
            label_scene_analytic(spec, library, cand)  # cold for new objects, warm for repeats
            cold_wall, cold_cpu = time.perf_counter() - t0, time.process_time() - c0
            c0, t0 = time.process_time(), time.perf_counter()
            al = label_scene_analytic(spec, library, cand)  # warm: object stage from the cache
            warm_wall, warm_cpu = time.perf_counter() - t0, time.process_time() - c0
            cells, weights = select_cells(al, lcfg, k)
            c0, t0 = time.process_time(), time.perf_counter()
            phys, pst = physics_stage(spec, library, al, cells, weights, lcfg, threads=args.threads)
            phys_s, phys_cpu = time.perf_counter() - t0, time.process_time() - c0  # CPU: all trial threads
            succ = int(np.isfinite(phys["phys_score"]).sum())
            rows.append({"scene": k, "objects": len(spec.objects), "candidates": len(al), "valid": int(al.valid.sum()),
                         "analytic_cold_wall_s": cold_wall, "analytic_cold_cpu_s": cold_cpu,
                         "analytic_warm_wall_s": warm_wall, "analytic_warm_cpu_s": warm_cpu,
                         "verified": pst["verified"], "physical_success": succ, "trials": pst["trials"],
                         "physics_s": phys_s, "physics_cpu_s": phys_cpu})
            print(json.dumps({"grid": grid, **rows[-1]}), flush=True)
        m = {key: float(np.mean([r[key] for r in rows])) for key in rows[0] if key != "scene"}
        per_scene = scenes_s + m["analytic_warm_wall_s"] + m["physics_s"]
        out["grids"][grid] = {
            "rows": rows, "mean": m,
            "analytic_candidates_per_s_per_core_cold": m["candidates"] / m["analytic_cold_cpu_s"],
            "analytic_candidates_per_s_per_core_warm": m["candidates"] / m["analytic_warm_cpu_s"],
            "verified_labels_per_s": m["verified"] / m["physics_s"],
            "trials_per_s": m["trials"] / m["physics_s"],
            "verified_labels_per_cpu_s": m["verified"] / m["physics_cpu_s"],
            "time_per_scene_s": {"scenes": scenes_s, "analytic_warm": m["analytic_warm_wall_s"],
                                 "analytic_cold": m["analytic_cold_wall_s"], "physics": m["physics_s"]},
            # One process; physics already uses `threads` threads, scenes and analytic one core each.
            "extrapolated_100_scenes_min": 100 * per_scene / 60.0,
            # CPU-bound estimate on 2 free cores (2 workers): the stages' CPU time over 2 cores.
            "extrapolated_100_scenes_min_cpu_bound_2_cores": 100 * (scenes_cpu + m["analytic_warm_cpu_s"]
                                                                    + m["physics_cpu_s"]) / 2 / 60.0,
        }
    out["machine"]["load_avg_end"] = os.getloadavg()
    print(json.dumps({g: {k: v for k, v in d.items() if k not in ("rows",)} for g, d in out["grids"].items()},
                     indent=2))
    if args.out:
        args.out.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
