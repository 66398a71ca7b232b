"""The reference planners (analytic, random, oracle) on an experiment's own test views, for reading its tables.

`simgrasp experiment` trains and evaluates networks; a reader of its tables also wants to know where the
hand-written planners stand on exactly the same test scenes, views and evaluation (same AP protocol,
same top-k, same trial levers, same collision filter). This script evaluates them with the experiment's
resolved evaluation config (OUT/experiment.json) on its test sets (OUT/data/test_<split>) and writes
OUT/references.json and OUT/references.md (one markdown table: AP columns and physics columns per split).
The analytic and random planners take `--seed`; the oracle reads the labels of the test scenes.

    python scripts/experiment_references.py --config experiments/table1_cpu.toml --out runs/table1_cpu
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

SPLITS = ("seen", "similar", "novel")
PLANNERS = ("analytic", "random", "oracle")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, required=True, help="the experiment's TOML config")
    ap.add_argument("--out", type=Path, required=True, help="the experiment's output folder (data prepared)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the analytic and random planners")
    ap.add_argument("--planners", default=",".join(PLANNERS), help="comma-separated planners")
    args = ap.parse_args(argv)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

    import dataclasses

    from simgrasp.evaluate.planners import make_planner
    from simgrasp.evaluate.runner import evaluate_planner
    from simgrasp.experiment.config import load_experiment
    from simgrasp.experiment.data import cell_metrics
    from simgrasp.io.atomic import atomic_write_json, atomic_write_text
    from simgrasp.stages.experiment.grid import prepare_data

    cfg = load_experiment(args.config)
    data = prepare_data(cfg, args.out / "data", workers=1, say=lambda m: print(m, file=sys.stderr))
    rows: dict[str, dict[str, dict]] = {}
    for name in args.planners.split(","):
        rows[name] = {}
        for test in data.tests:
            ecfg = dataclasses.replace(cfg.evaluate, split=test.split)
            doc = evaluate_planner(test.path, make_planner(name, seed=args.seed), ecfg, library=test.library).document
            rows[name][test.split] = cell_metrics(doc, test.split)
            print(f"{name} {test.split}: {rows[name][test.split]}", file=sys.stderr, flush=True)
    atomic_write_json(args.out / "references.json", {"seed": args.seed, "planners": rows})
    atomic_write_text(args.out / "references.md", _markdown(cfg.name, rows))
    print(_markdown(cfg.name, rows))
    return 0


def _fmt(v: float | None) -> str:
    return "–" if v is None else f"{v:.2f}"


def _markdown(name: str, rows: dict[str, dict[str, dict]]) -> str:
    keys = [("AP", "AP"), ("AP0.8", "AP_0.8"), ("AP0.4", "AP_0.4")]
    head = ["planner"] + [f"{s} {k}" for s in SPLITS for k, _ in keys]
    lines = [f"Reference planners on the test views of `{name}` (one run; the oracle reads the labels).", "",
             "| " + " | ".join(head) + " |", "|---" + "|---:" * (len(head) - 1) + "|"]
    for p, per in rows.items():
        cells = [_fmt(per.get(s, {}).get(src)) for s in SPLITS for _, src in keys]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    phead = ["planner"] + [f"{s} {k}" for s in SPLITS for k in ("top-k success", "phys AP")]
    lines += ["", "| " + " | ".join(phead) + " |", "|---" + "|---:" * (len(phead) - 1) + "|"]
    for p, per in rows.items():
        cells = [_fmt(per.get(s, {}).get(k)) for s in SPLITS for k in ("topk_success", "phys_AP")]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
