"""Per-cell cost of an experiment config, measured on a pilot of its grid, and the projected wall time.

1. the experiment's real data phase (reused when OUT/data is already complete);
2. a pilot grid: the first seed, the clean row and the first corruption level, the baseline and the next
   method (`--pilot-epochs` shortens their training), `--workers` cells at once, through
   `run_experiment`; each cell's wall and CPU seconds of training and evaluation come from its timing.json;
3. the steady cost of a training step: the first pilot run continued by `--steady-epochs` more epochs,
   twice in this process (the second, warm, is the figure), so that start-up costs of a cell (imports,
   label caches, the first epoch's BN recalibration) are counted once per cell and not per step.

Projection of the whole config (cells on `--workers` cores, one torch thread each):

    cell_cpu = fixed + steps x (CPU s / step, steady) + test views x (CPU s / view)
    total    = data + overlays + cells x cell_cpu / workers

CPU seconds are what a cell costs when each worker has a core to itself; wall seconds on a shared
machine are larger by the contention (both are printed). Writes JSON (--json).

    python scripts/bench_experiment.py --config experiments/table1_cpu.toml --out /tmp/bench_t1 --workers 2
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import statistics
import sys
import time
from pathlib import Path


def pilot(cfg, epochs: int | None):
    """The pilot grid of a config (see the module docstring)."""
    g = cfg.grid
    keep = (g.baseline, *[m for m in g.methods if m != g.baseline][:1])
    grid = dataclasses.replace(
        g,
        seeds=g.seeds[:1],
        kappa=g.kappa[:1],
        factor=g.factor[:1],
        methods=keep,
        method_params=tuple(p for p in g.method_params if p[0] in keep),
    )
    train = cfg.train if epochs is None else cfg.train.scaled_to(epochs, decay=cfg.lr_schedule)
    return dataclasses.replace(cfg, grid=grid, train=train, name=f"{cfg.name}-pilot")


def steady_step(cfg, out: Path, cell: str, epochs: int) -> dict:
    """CPU and wall seconds per training step of `cell`'s run continued `epochs` more epochs (warm)."""
    from simgrasp.losses.spec import loss_from_name
    from simgrasp.stages.experiment.grid import _init_worker, prepare_data
    from simgrasp.train import fit

    _init_worker()
    src = out / "cells" / cell
    tc_doc = json.loads((src / "cell.json").read_text())["inputs"]["train"]
    data = prepare_data(cfg, out / "data")
    base = cfg.train.replace(
        seed=tc_doc["seed"],
        loss=loss_from_name(tc_doc["loss"], dict(tc_doc["loss_params"]), tc_doc["noisy_delta"]),
        loss_requested=tc_doc["loss_requested"],
        threads=1,
    )
    more = base.replace(epochs=base.epochs + epochs)
    figures = []
    for k in range(2):  # the first continuation pays this process's start-up; the second is the figure
        run = out / "steady" / f"run{k}"
        shutil.rmtree(run, ignore_errors=True)
        shutil.copytree(src / "run", run)
        (run / "summary.json").unlink(missing_ok=True)
        t0, c0 = time.perf_counter(), time.process_time()
        s = fit(data.train, more, run, resume=True, progress=False, corruption=tc_doc["corruption"])
        steps = s.steps - json.loads((src / "run" / "summary.json").read_text())["steps"]
        figures.append(
            {
                "steps": steps,
                "wall_s_per_step": (time.perf_counter() - t0) / steps,
                "cpu_s_per_step": (time.process_time() - c0) / steps,
            }
        )
    return {"cold": figures[0], "warm": figures[1]}


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--pilot-epochs", type=int, default=None, help="epochs of the pilot cells (default: the config's)"
    )
    ap.add_argument(
        "--steady-epochs", type=int, default=1, help="epochs of the steady-step measurement (0: off)"
    )
    ap.add_argument("--json", type=Path, default=None, help="write the figures here too")
    args = ap.parse_args(argv)

    from simgrasp.experiment import load_experiment
    from simgrasp.experiment.cells import corruptions
    from simgrasp.stages import run_experiment
    from simgrasp.stages.experiment import ExperimentInputs
    from simgrasp.stages.experiment.grid import prepare_data

    full = load_experiment(args.config)
    cfg = pilot(full, args.pilot_epochs)
    reused = (args.out / "data" / "train" / "labels_meta.json").is_file()
    t0 = time.perf_counter()
    prepare_data(full, args.out / "data", workers=args.workers, say=lambda m: print(m, file=sys.stderr))
    data_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rep = run_experiment(dataclasses.replace(cfg, workers=args.workers), ExperimentInputs(), args.out)
    pilot_s = time.perf_counter() - t0
    # Each pilot cell's timing.json (also for cells an earlier run of this benchmark computed).
    timings = {
        p.parent.relative_to(args.out / "cells").as_posix(): json.loads(p.read_text())
        for p in sorted((args.out / "cells").glob("*/*/*/timing.json"))
    }
    cells = {
        k: c
        for k, c in timings.items()
        if k in json.loads((args.out / "results.json").read_text())["finished"]
    }
    if not cells:
        print("no pilot cell finished", file=sys.stderr)
        return 1
    per_view = statistics.median(c["evaluate_cpu_s"] / c["views"] for c in cells.values())
    pilot_steps = next(iter(cells.values()))["steps"]
    views = next(iter(cells.values()))["views"]
    steps = pilot_steps * full.train.epochs // cfg.train.epochs  # the full config's steps per cell
    out = {
        "config": str(args.config),
        "workers": args.workers,
        "cpu_count": os.cpu_count(),
        "load_average_1min_at_end": os.getloadavg()[0],
        "data_s": data_s,
        "data_reused": reused,
        "pilot_s": pilot_s,
        "pilot_cells": len(cells),
        "pilot_steps_per_cell": pilot_steps,
        "train_cpu_s_per_step_pilot": statistics.median(
            c["train_cpu_s"] / c["steps"] for c in cells.values()
        ),
        "train_wall_s_per_step_pilot": statistics.median(c["train_s"] / c["steps"] for c in cells.values()),
        "evaluate_cpu_s_per_view": per_view,
        "evaluate_wall_s_per_view": statistics.median(c["evaluate_s"] / c["views"] for c in cells.values()),
        "test_views_per_cell": views,
        "train_steps_per_cell": steps,
        "per_cell": cells,
        "failed": dict(rep.failed),
    }
    cpu_step, fixed = out["train_cpu_s_per_step_pilot"], 0.0
    if args.steady_epochs > 0:
        out["steady"] = steady_step(cfg, args.out, next(iter(cells)), args.steady_epochs)
        cpu_step = out["steady"]["warm"]["cpu_s_per_step"]
        fixed = max(statistics.median(c["train_cpu_s"] - c["steps"] * cpu_step for c in cells.values()), 0.0)
    rows = corruptions(full.grid.table, full.grid.kappa, full.grid.factor)
    n_cells = len(rows) * len(full.grid.methods) * len(full.grid.seeds)
    cell_cpu = fixed + steps * cpu_step + views * per_view
    total = (0.0 if reused else data_s) + n_cells * cell_cpu / args.workers
    out.update(
        {
            "train_cpu_s_per_step": cpu_step,
            "cell_fixed_cpu_s": fixed,
            "cell_cpu_s": cell_cpu,
            "cells": n_cells,
            "overlays": (len(rows) - 1) * len(full.grid.seeds),
            "projected_cells_h": n_cells * cell_cpu / args.workers / 3600,
            "projected_total_h": total / 3600,
        }
    )
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
