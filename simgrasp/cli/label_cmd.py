"""`simgrasp label` and `generate`: grasp labels of a scenes dataset (`export`: cli/export_cmd.py; `stats`:
cli/stats_cmd.py).

* `label DATASET`: add analytic + physics labels (resumable, parallel; `simgrasp.labels.stage`);
* `generate --config scenes/pile.toml --count N --seed S --out DATASET`: the scenes stage, then labels.

Nothing heavy (mujoco, open3d, torch) is imported at module level.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from simgrasp.cli.parallel_opts import add_parallel_options, workers_of


def _label_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--physics-budget", default="300",
                   help="physics-verified candidates per scene (stratified sample; 'all' or 0 for none; default 300)")
    p.add_argument("--grid", choices=("default", "graspnet"), default="default",
                   help="candidate grid: the small default or GraspNet-1Billion's full 300 x 12 x 4 grid")
    p.add_argument("--trials", choices=("fast", "reference", "fastest"), default="fast",
                   help="trial protocol preset (TrialConfig.fast() keeps reference outcomes; default)")
    p.add_argument("--label-seed", type=int, default=None, help="base seed of the physics sample (default: --seed or 0)")
    p.add_argument("--threads", type=int, default=None, help="trial threads per worker (default: cores / workers)")
    p.add_argument("--overwrite", action="store_true", help="replace labels made with another label config")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_parallel_options(p, "labels")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("label", help="add analytic and physics-verified grasp labels to a scenes dataset (resumable)",
                       description="Label every accepted scene: the analytic stage over the candidate grid, then "
                       "MuJoCo trials of a stratified sample of the valid candidates. Rerun to resume.")
    p.add_argument("dataset", type=Path, help="dataset directory written by `simgrasp scenes`")
    p.add_argument("--library", type=Path, default=None, help="object library (default: the dataset's)")
    _label_options(p)
    p.set_defaults(func=_label)

    g = sub.add_parser("generate", help="scenes then labels in one go (resumable)",
                       description="`simgrasp scenes` followed by `simgrasp label` on the same directory.")
    g.add_argument("--config", type=Path, required=True, help="scene family TOML, e.g. scenes/pile.toml")
    g.add_argument("--count", type=int, required=True, help="number of scenes")
    g.add_argument("--seed", type=int, default=0, help="base seed of the scenes (and of the labels' sample)")
    g.add_argument("--out", type=Path, required=True, help="dataset directory (created, or resumed)")
    g.add_argument("--views", type=int, default=None, help="camera views per scene (default: the config's)")
    g.add_argument("--library", type=Path, default=None, help="object library directory (default: built-in)")
    _label_options(g)
    g.set_defaults(func=_generate)


def _config(args: argparse.Namespace):
    from simgrasp.core.errors import InputError
    from simgrasp.labels.config import LabelConfig

    b = str(args.physics_budget).lower()
    try:
        budget = None if b == "all" else int(b)
    except ValueError:
        raise InputError(f"--physics-budget {args.physics_budget!r}: use a count (0: no physics) or 'all'") from None
    seed = args.label_seed if args.label_seed is not None else getattr(args, "seed", 0)
    return LabelConfig.for_grid(args.grid, trials=args.trials, physics_budget=budget, seed=seed,
                                sampling="all" if budget is None else "stratified")


def _print_run(meta: dict) -> int:
    keys = ("status", "scenes", "scenes_labeled", "scenes_failed", "candidates", "valid", "verified",
            "physical_success", "trials")
    print(json.dumps({k: meta.get(k) for k in keys} | {"failed": meta.get("failed", {}),
                                                       "timings_mean_s": meta.get("run", {}).get("timings_mean_s")},
                     indent=2))
    return 0 if meta.get("status") == "complete" else 1


def _label(args: argparse.Namespace) -> int:
    from simgrasp.labels.stage import run_labels

    meta = run_labels(args.dataset, _config(args), workers=workers_of(args), threads=args.threads,  # type: ignore[arg-type]  # run_labels resolves workers=None (its default rule)
                      library=args.library, overwrite=args.overwrite, progress=not args.no_progress,
                      backend=args.backend, address=args.address)
    return _print_run(meta)


def _generate(args: argparse.Namespace) -> int:
    from simgrasp.labels.stage import run_labels
    from simgrasp.sensing.stage import load_stage_config, run_scenes

    cfg = load_stage_config(args.config, count=args.count, seed=args.seed, views=args.views,
                            library=str(args.library.resolve()) if args.library else None)
    smeta = run_scenes(cfg, args.out, workers=workers_of(args), progress=not args.no_progress, backend=args.backend,
                       address=args.address)
    print(json.dumps({k: smeta[k] for k in ("status", "scenes_accepted", "scenes_failed")} | {"stage": "scenes"}))
    meta = run_labels(args.out, _config(args), workers=workers_of(args), threads=args.threads,  # type: ignore[arg-type]  # run_labels resolves workers=None (its default rule)
                      overwrite=args.overwrite, progress=not args.no_progress, backend=args.backend,
                      address=args.address)
    rc = _print_run(meta)
    return rc if smeta["status"] == "complete" else 1
