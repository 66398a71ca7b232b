"""`simgrasp experiment`: run (or resume) a grid of corruption × method × seed and its tables.

    simgrasp experiment CONFIG.toml --out DIR [--workers N] [--backend process|ray [--address ADDR]]
    simgrasp experiment --list-methods

Only parsing lives here; the work is `simgrasp.experiment.run_experiment`. OMP_WAIT_POLICY=PASSIVE is
set before torch is imported (on shared cores OpenMP's spinning threads slow the network 5-10x).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment",
        help="the paper's tables re-measured: corruption x method x seed, with intervals",
        description="Run the grid of an experiment file (experiments/*.toml): one clean dataset (generated "
        "or given), an overlay per corruption and seed, then per cell training and evaluation on the seen / "
        "similar / novel test scenes. Resumable: rerun the same command to continue; finished cells are "
        "reused. Writes DIR/results.json, table.md, table.csv and table.png (docs/experiments.md).",
    )
    p.add_argument(
        "config", type=Path, nargs="?", help="experiment TOML file, e.g. experiments/table1_cpu.toml"
    )
    p.add_argument("--out", type=Path, help="output directory (created; rerun with the same one to resume)")
    p.add_argument(
        "--workers", type=int, default=None, help="cells run at once (default: the file's [run] workers)"
    )
    p.add_argument(
        "--backend",
        choices=("process", "ray"),
        default=None,
        help="where cells and the data phase run: local processes (default) or Ray tasks (docs/scale-out.md)",
    )
    p.add_argument(
        "--address", default=None, help="with --backend ray: the cluster (default: a local instance)"
    )
    p.add_argument(
        "--list-methods", action="store_true", help="list the methods and their resolved parameters"
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch loads (here or in a worker)
    from simgrasp.core.errors import InputError
    from simgrasp.experiment import METHODS, load_experiment, resolve_method, run_experiment
    from simgrasp.experiment.methods import describe_params

    if args.list_methods:
        for name, m in METHODS.items():
            print(f"{name:15s} [{m.table}] {describe_params(resolve_method(name))}\n{'':15s} {m.summary}")
        return 0
    if args.config is None or args.out is None:
        raise InputError("experiment: give CONFIG.toml and --out DIR (or --list-methods)")
    cfg = load_experiment(args.config, workers=args.workers, backend=args.backend, address=args.address)
    rep = run_experiment(cfg, args.out)
    print(
        f"{rep.done}/{rep.total} cells finished ({rep.reused} reused, {len(rep.failed)} failed); "
        f"table: {rep.files.get('table')}"
    )
    for cell, reason in sorted(rep.failed.items()):
        print(f"failed: {cell}: {reason}")
    return 1 if rep.failed else 0
