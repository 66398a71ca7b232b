"""What the cloud collision filter and tolerance decoding do to each planner's AP and physics success.

Every planner (`analytic`, `random`, and network RUN_DIRs) is evaluated on the same test datasets in
analytic + physics modes (`simgrasp.evaluate.runner.evaluate_planner`, `TrialConfig.fast()`), with the
graspnet-baseline collision filter on and off; network planners also with the score ranked with and
without the predicted tolerance. Prints one row per (planner, variant): AP per split, success@1,
top-k success, physics AP over k = 1..top-k, the grasps planned and removed by the filter per view.

    .venv/bin/python scripts/bench_fairness.py --test DEMO/test_seen DEMO/test_novel \
        --planner analytic --planner DEMO/runs/baseline_missing_0.5 --planner DEMO/runs/robust_missing_0.5 \
        --json /tmp/fairness.json

Deterministic (same data, same figures on one machine); only the timings depend on load.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simgrasp.evaluate.planners import make_planner
from simgrasp.evaluate.runner import evaluate_planner, pool_results
from simgrasp.evaluate.settings import EvaluateConfig


def variants(spec: str):
    """(variant name, planner, filter on) for one --planner value."""
    for filt in (True, False):
        tag = "filter" if filt else "no filter"
        if spec in ("analytic", "random"):
            yield tag, make_planner(spec), filt
            continue
        from simgrasp.train.planner import NetworkPlanner

        for tol in (True, False):
            yield (f"{tag}, {'score x tolerance' if tol else 'score only'}", NetworkPlanner(spec, use_tolerance=tol),
                   filt)


def summary(doc: dict) -> dict:
    agg = doc["aggregate"]
    views = [v for s in doc["scenes"] for v in s["views"]]
    ph = agg.get("all", {}).get("physics", {})
    out = {f"{s} AP": agg[s]["AP"] for s in ("seen", "similar", "novel") if s in agg}
    out.update({"AP": agg["all"]["AP"], "success@1": 100 * ph.get("success_at_1", float("nan")),
                "success top-k": 100 * ph.get("topk_success_rate", float("nan")), "phys AP": ph.get("phys_AP"),
                "planned / view": float(np.mean([v["n_planned"] for v in views])),
                "filtered / view": float(np.mean([v["n_collision_filtered"] for v in views])),
                "reasons": ph.get("reasons")})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--test", type=Path, nargs="+", required=True, help="test datasets (scenes dirs)")
    ap.add_argument("--planner", action="append", required=True, help="analytic | random | RUN_DIR (repeat)")
    ap.add_argument("--views", default="0,1")
    ap.add_argument("--top-k", type=int, default=5)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    import torch

    torch.set_num_threads(1)
    views = tuple(int(v) for v in args.views.split(","))
    rows = []
    for spec in args.planner:
        for tag, planner, filt in variants(spec):
            cfg = EvaluateConfig(mode="physics", views=views, top_k=args.top_k, collision_filter=filt)
            t0 = time.perf_counter()
            res = [evaluate_planner(ds, planner, cfg) for ds in args.test]
            doc = (pool_results(res, cfg) if len(res) > 1 else res[0]).document
            row = {"planner": Path(spec).name if spec not in ("analytic", "random") else spec, "variant": tag,
                   **summary(doc), "wall_s": time.perf_counter() - t0}
            rows.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    cols = ["planner", "variant"] + [c for c in rows[0] if c not in ("planner", "variant", "reasons", "wall_s")]
    print("| " + " | ".join(cols) + " |")
    print("|" + "|".join(["---", "---"] + ["---:"] * (len(cols) - 2)) + "|")
    for r in rows:
        print("| " + " | ".join(str(r[c]) if isinstance(r[c], str) else f"{r[c]:.2f}" for c in cols) + " |")
    if args.json:
        args.json.write_text(json.dumps({"views": views, "top_k": args.top_k, "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
