"""How the network planner's decoding settings change its analytic AP: width scale and passes.

Evaluates each RUN_DIR (a `simgrasp train` run) on a dataset of test scenes, views 0 and 1, in analytic
mode (the graspnetAPI protocol after the cloud collision filter, `simgrasp.evaluate.runner.evaluate_planner`),
once per `--variant` `WIDTH_SCALE:PASSES:FLAGS`, FLAGS a subset of `t` (score x predicted tolerance),
`c` (the observed-cloud gripper check), `v` (score x the chosen view's predicted view score): `1.0:1:t`
is the decoding before the recipe (graspnet-baseline's, widths as decoded, one point subset), `1.2:8:tcv`
the default since. Prints one row per (run, variant): AP, AP0.8, AP0.4, and per view the grasps
planned, left after the evaluation's collision filter and NMS, in collision and with force closure.

    .venv/bin/python scripts/bench_decode.py --data VAL_DIR --run RUN_DIR --variant 1.0:1:t 1.2:1:t 1.2:8:tcv

Choose the settings on validation scenes (not the test piles a results table reports). Deterministic:
same data and run, same figures on one machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simgrasp.evaluate.runner import evaluate_planner
from simgrasp.evaluate.settings import EvaluateConfig
from simgrasp.train.planner import NetworkPlanner

COUNTS = ("n_input", "n_after_nms", "n_collision", "n_force_closure")


def measure(run: str, data: str, width_scale: float, passes: int, flags: str, split: str) -> dict:
    """One (run, variant) row: the AP columns and the per-view grasp counts."""
    planner = NetworkPlanner(run, width_scale=width_scale, passes=passes, threads=1, use_tolerance="t" in flags,
                             cloud_check="c" in flags, view_weight="v" in flags)
    t0 = time.perf_counter()
    cfg = EvaluateConfig(mode="analytic", split=split, views=(0, 1), plots=False)
    doc = evaluate_planner(data, planner, cfg).document
    views = [v for s in doc["scenes"] for v in s["views"]]
    agg = doc["aggregate"]["all"]
    row = {"run": run, "width_scale": width_scale, "passes": passes, "flags": flags, "views": len(views),
           "AP": agg["AP"], "AP_0.8": agg["AP_0.8"], "AP_0.4": agg["AP_0.4"],
           "planned_per_view": sum(v["n_planned"] for v in views) / len(views),
           "seconds": time.perf_counter() - t0}
    for k in COUNTS:
        row[f"{k}_per_view"] = sum(v["ap"].get(k, 0) for v in views) / len(views)
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="dataset of test (or validation) scenes")
    ap.add_argument("--run", nargs="+", required=True, help="RUN_DIRs written by `simgrasp train`")
    ap.add_argument("--variant", nargs="+", default=["1.0:1:t", "1.2:1:t", "1.2:8:t", "1.2:8:tc", "1.2:8:tcv"],
                    help="WIDTH_SCALE:PASSES:FLAGS settings (module docstring)")
    ap.add_argument("--split", default="all")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    rows = []
    print("| run | width scale | passes | flags | AP | AP0.8 | AP0.4 | planned | after filter | after NMS | "
          "in collision | force closure |")
    print("|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for run in a.run:
        for var in a.variant:
            ws, ps, flags = (var.split(":") + [""])[:3]
            r = measure(run, a.data, float(ws), int(ps), flags, a.split)
            rows.append(r)
            print(f"| {Path(run).name} | {r['width_scale']} | {r['passes']} | {flags} | {r['AP']:.1f} | "
                  f"{r['AP_0.8']:.1f} | "
                  f"{r['AP_0.4']:.1f} | {r['planned_per_view']:.0f} | {r['n_input_per_view']:.0f} | "
                  f"{r['n_after_nms_per_view']:.0f} | {r['n_collision_per_view']:.0f} | "
                  f"{r['n_force_closure_per_view']:.0f} |", flush=True)
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
