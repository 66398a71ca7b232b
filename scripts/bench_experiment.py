"""Per-cell cost of an experiment config, measured on a pilot of its grid, and the projected wall time.

Runs the experiment's real data phase and a pilot grid (the first seed, the clean row and the first
corruption level, the baseline and the next method) with `--workers` cells at once, then projects the
whole config from the measured costs:

    cell_s   = train steps x (train s / step) + test views x (evaluation s / view)    (measured under
               the same concurrency, so the per-cell figures already include the workers' contention)
    total_s  = data_s + overlays_s x (overlays / pilot overlays) + cells x cell_s / workers

Prints and writes JSON (--json). Figures measured on a shared machine are "under load"; rerun on a
quiet one for the quiet figure:

    python scripts/bench_experiment.py --config experiments/table1_cpu.toml --out /tmp/bench_t1 --workers 2
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path


def pilot(cfg):
    g = cfg.grid
    others = [m for m in g.methods if m != g.baseline]
    grid = dataclasses.replace(
        g,
        seeds=g.seeds[:1],
        kappa=g.kappa[:1],
        factor=g.factor[:1],
        methods=(g.baseline, *others[:1]),
        method_params=tuple(p for p in g.method_params if p[0] in (g.baseline, *others[:1])),
    )
    return dataclasses.replace(cfg, grid=grid, name=f"{cfg.name}-pilot")


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None, help="write the figures here too")
    args = ap.parse_args(argv)

    from simgrasp.experiment import load_experiment, run_experiment
    from simgrasp.experiment.cells import corruptions
    from simgrasp.experiment.stages import prepare_data

    full = load_experiment(args.config)
    cfg = pilot(full)
    t0 = time.perf_counter()
    prepare_data(full, args.out / "data", workers=args.workers, say=lambda m: print(m, file=sys.stderr))
    data_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rep = run_experiment(cfg, args.out, workers=args.workers)
    pilot_s = time.perf_counter() - t0
    log = json.loads((args.out / "run.json").read_text())
    cells = [c for c in log["cells"].values() if c.get("status") == "done" and "train_s" in c]
    if not cells:
        print("no cell was computed in this run (all reused?): use a fresh --out", file=sys.stderr)
        return 1
    s_step = statistics.median(c["train_s"] / c["steps"] for c in cells)
    s_view = statistics.median(c["evaluate_s"] / c["views"] for c in cells)
    cpu_step = statistics.median(c["train_cpu_s"] / c["steps"] for c in cells)
    cpu_view = statistics.median(c["evaluate_cpu_s"] / c["views"] for c in cells)
    steps, views = cells[0]["steps"], cells[0]["views"]
    cell_s = steps * s_step + views * s_view
    rows = corruptions(full.grid.table, full.grid.kappa, full.grid.factor)
    n_cells = len(rows) * len(full.grid.methods) * len(full.grid.seeds)
    n_overlays = (len(rows) - 1) * len(full.grid.seeds)
    overlay_s = max(pilot_s - sum(c["wall_s"] for c in cells) / args.workers, 0.0)  # pilot: one overlay
    total = data_s + overlay_s * n_overlays + n_cells * cell_s / args.workers
    # Without contention each worker gets one core: a cell costs its CPU seconds (physics threads included).
    cell_cpu = steps * cpu_step + views * cpu_view
    quiet = data_s * cell_cpu / cell_s + overlay_s * n_overlays + n_cells * cell_cpu / args.workers
    out = {
        "config": str(args.config),
        "workers": args.workers,
        "cpu_count": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "data_s": data_s,
        "pilot_cells": len(cells),
        "train_steps_per_cell": steps,
        "train_s_per_step": s_step,
        "test_views_per_cell": views,
        "evaluate_s_per_view": s_view,
        "cell_s": cell_s,
        "train_cpu_s_per_step": cpu_step,
        "evaluate_cpu_s_per_view": cpu_view,
        "cell_cpu_s": cell_cpu,
        "projected_total_h_from_cpu_time": quiet / 3600,
        "cells": n_cells,
        "overlays": n_overlays,
        "overlay_s_each_upper_bound": overlay_s,
        "projected_total_s": total,
        "projected_total_h": total / 3600,
        "per_cell": log["cells"],
        "failed": rep.failed,
    }
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
