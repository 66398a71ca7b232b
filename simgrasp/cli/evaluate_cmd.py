"""`simgrasp evaluate`: a planner on a dataset in simulation (analytic AP, physics, clutter removal).

Writes EVAL/results.json (per scene and aggregated, config, seeds, planner with its checkpoint hash,
dataset hash; atomic), EVAL/table.md and EVAL/table.json (the results table, docs/results.md's layout)
and PNG plots, and ends by printing the table (`--json`: as JSON). Heavy modules (mujoco, torch,
open3d, matplotlib) load inside the command, never at import.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="evaluate a grasp planner in simulation: analytic AP, physics success, clutter removal",
        description="Evaluate a planner (a `simgrasp train` RUN_DIR or checkpoint, analytic, random, oracle, or "
        "grasps:FOLDER of GraspGroup .npy files named scene_XXXXX/VVVV.npy) on a dataset's scenes.",
    )
    p.add_argument("dataset", type=Path, help="dataset directory (`simgrasp scenes` / `simgrasp generate`)")
    p.add_argument("--planner", required=True, help="RUN_DIR | CHECKPOINT | analytic | random | oracle | grasps:FOLDER")
    p.add_argument("--split", default="all", help="seen | similar | novel | all (default: all, reported per split)")
    p.add_argument("--out", type=Path, required=True, help="output directory EVAL")
    p.add_argument("--mode", default="analytic", choices=["analytic", "physics", "clutter", "all"],
                   help="analytic AP; physics (AP + trials of the same grasps); clutter removal; all")
    p.add_argument("--scenes", type=int, default=None, help="evaluate only the first N scenes of the split")
    p.add_argument("--views", default="0", help="comma-separated view ids per scene, or 'all' (default: 0)")
    p.add_argument("--top-k", type=int, default=10, help="physics: grasps executed per view (default 10)")
    p.add_argument("--no-physics-ap", action="store_true", help="physics: skip the physical-score bisection")
    p.add_argument("--trial", default="fast", choices=["fast", "reference", "fastest"], help="trial protocol levers")
    p.add_argument("--threads", type=int, default=2, help="trial threads")
    p.add_argument("--rounds", type=int, default=2, help="clutter: rounds per seed")
    p.add_argument("--clutter-seeds", default="0,1", help="clutter: comma-separated seeds")
    p.add_argument("--clutter-family", default="pile", choices=["pile", "packed"])
    p.add_argument("--seed", type=int, default=0, help="seed of the random / analytic planners")
    p.add_argument("--library", type=Path, default=None, help="object library (default: the dataset's)")
    p.add_argument("--no-collision-filter", action="store_true",
                   help="judge planners' grasps as returned (default: graspnet-baseline's test-time collision "
                        "check on the observed cloud, 1 cm voxels, threshold 0.01, for every planner but the oracle)")
    p.add_argument("--contact-rule", default="crossing", choices=["crossing", "graspnetapi"],
                   help="AP force closure: crossing (default, the labels' rule: a finger's contact may lie past the "
                        "grasp centre, where coupled fingers push the object) or graspnetapi (graspnetAPI's rule: each "
                        "finger only on its own half of the grasp line)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--json", action="store_true", help="print the results table as JSON instead of markdown")
    p.set_defaults(func=_run)


def _ints(text: str, what: str) -> tuple[int, ...]:
    from simgrasp.core.errors import InputError

    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise InputError(f"{what} {text!r}: use comma-separated integers, e.g. 0,1") from None


def _run(args: argparse.Namespace) -> int:
    from simgrasp.evaluate.cloud_filter import CollisionFilterConfig
    from simgrasp.evaluate.config import APConfig, ClutterConfig, EvalConfig, PhysicsEvalConfig
    from simgrasp.evaluate.planners import make_planner
    from simgrasp.evaluate.report import markdown_table, table_json, write_outputs
    from simgrasp.evaluate.runner import evaluate_dataset

    modes = ("analytic", "physics", "clutter") if args.mode == "all" else \
        ("analytic", "physics") if args.mode == "physics" else (args.mode,)
    split_for_clutter = args.split if args.split in ("seen", "similar", "novel") else "seen"
    cfg = EvalConfig(
        modes=modes, split=args.split, max_scenes=args.scenes,
        views=None if args.views == "all" else _ints(args.views, "--views"),
        ap=APConfig(contact_rule=args.contact_rule),
        collision_filter=CollisionFilterConfig(enabled=not args.no_collision_filter),
        physics=PhysicsEvalConfig(top_k=args.top_k, physics_ap=not args.no_physics_ap, trial=args.trial,
                                  threads=args.threads),
        clutter=ClutterConfig(rounds=args.rounds, seeds=_ints(args.clutter_seeds, "--clutter-seeds"),
                              family=args.clutter_family, split=split_for_clutter,
                              library=str(args.library) if args.library else None),
        plots=not args.no_plots,
    )
    planner = make_planner(args.planner, seed=args.seed)
    doc = evaluate_dataset(args.dataset, planner, cfg, library=args.library,
                           progress=lambda m: print(m, file=sys.stderr, flush=True))
    files = write_outputs(args.out, [doc], plots=cfg.plots)
    if args.json:
        import json

        print(json.dumps({**table_json([doc]), "files": files}, indent=1))
        return 0
    for k, v in files.items():
        print(f"{k}: {v}")
    print()
    print(markdown_table([doc]), end="")
    return 0
