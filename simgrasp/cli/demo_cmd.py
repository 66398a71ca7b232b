"""`simgrasp demo`: the end-to-end demo (data, corruption, training, evaluation in simulation)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="end-to-end demo: small dataset, kappa1=0.5 missing labels, baseline vs robust "
                       "loss, evaluation in simulation (about 10-12 min on 2 CPU cores)")
    p.add_argument("--out", type=Path, default=Path("demo_out"), help="output directory (default: demo_out)")
    p.add_argument("--train-scenes", type=int, default=None, help="training scenes (default 10)")
    p.add_argument("--test-scenes", type=int, default=None, help="test scenes per split (default 2)")
    p.add_argument("--views", type=int, default=None, help="rendered views per scene (default 8)")
    p.add_argument("--epochs", type=int, default=None, help="training epochs per loss (default 8)")
    p.add_argument("--lr-schedule", choices=("late", "graspnet"), default=None,
                   help="late (default): full lr until the last epoch, then x0.1; graspnet: graspnet-baseline's "
                        "decays at the same fractions of the run (TrainConfig.scaled_to)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print the results table (and output files, timings) as JSON")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    from simgrasp.evaluate.demo import DemoConfig, run_demo

    over = {k: v for k, v in (("train_scenes", args.train_scenes), ("test_scenes", args.test_scenes),
                              ("train_epochs", args.epochs), ("views", args.views),
                              ("lr_schedule", args.lr_schedule), ("seed", args.seed)) if v is not None}
    rep = run_demo(args.out, dataclasses.replace(DemoConfig(), **over))
    if args.json:
        import json

        print(json.dumps({**rep.table_json, "files": rep.files, "timings_s": rep.timings}, indent=1))
        return 0
    for k, v in rep.files.items():
        print(f"{k}: {v}")
    print("timings (s): " + ", ".join(f"{k} {v:.0f}" for k, v in rep.timings.items()))
    print()
    print(rep.table, end="")
    return 0
