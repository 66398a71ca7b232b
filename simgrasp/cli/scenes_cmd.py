"""`simgrasp scenes`: generate (or resume) a dataset of settled scenes with depth views and point clouds."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from simgrasp.cli.parallel_opts import add_parallel_options, workers_of


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "scenes",
        help="sample, settle and render cluttered scenes into a dataset directory (resumable)",
        description="Sample scenes of a family (scenes/pile.toml, packed.toml, bin.toml), settle them in MuJoCo, "
        "render depth/segmentation views and point clouds, and write one atomic shard per scene. Rerun the "
        "same command to resume an interrupted run.",
    )
    p.add_argument("--config", type=Path, required=True, help="scene family TOML, e.g. scenes/pile.toml")
    p.add_argument("--count", type=int, required=True, help="number of scenes")
    p.add_argument("--seed", type=int, default=0, help="base seed; scene i uses derive_seed(seed, i)")
    p.add_argument("--out", type=Path, required=True, help="dataset directory (created, or resumed)")
    p.add_argument("--views", type=int, default=None, help="camera views per scene (default: the config's)")
    p.add_argument("--library", type=Path, default=None, help="object library directory (default: built-in)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_parallel_options(p, "scenes")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from simgrasp.sensing.stage import load_stage_config, run_scenes

    cfg = load_stage_config(args.config, count=args.count, seed=args.seed, views=args.views,
                            library=str(args.library.resolve()) if args.library else None)
    meta = run_scenes(cfg, args.out, workers=workers_of(args), progress=not args.no_progress, backend=args.backend,
                      address=args.address)
    keys = ("status", "scenes_accepted", "scenes_failed", "attempts_rejected", "rejected_reasons")
    print(json.dumps({k: meta[k] for k in keys} | {"out": str(args.out)}, indent=2))
    return 0 if meta["status"] == "complete" else 1
