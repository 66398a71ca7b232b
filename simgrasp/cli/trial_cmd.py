"""`simgrasp trial`: run grasps from a GraspGroup file as MuJoCo trials in a dataset scene.

Prints one line per grasp (outcome, reason, lift, slip), optionally writes the results (`--out`, an
`.npz` of the TrialResults arrays plus a JSON metadata string) and pictures of one trial exactly as it
ran, with the same config and levers (`--png-strip` frames side by side, or `--video` mp4).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("trial", help="execute grasps physically in a dataset scene (MuJoCo grasp trials)")
    p.add_argument("dataset", type=Path, help="dataset directory written by `simgrasp scenes`")
    p.add_argument("--scene", type=int, required=True, help="scene id")
    p.add_argument("--grasps", type=Path, required=True, help="GraspGroup .npy (N, 17)")
    p.add_argument("--target", type=int, default=None, help="target object id for every grasp (default: column 16)")
    p.add_argument("--friction", type=float, default=None, help="pad-object mu (default: each target's friction)")
    p.add_argument("--score", action="store_true", help="also compute physical scores (smallest succeeding mu)")
    p.add_argument("--fast", action="store_true", help="all speed levers on (TrialConfig.fast()); default: reference")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--library", type=Path, default=None, help="object library (default: the dataset's)")
    p.add_argument("--out", type=Path, default=None, help="write results to this .npz")
    p.add_argument("--index", type=int, default=0, help="which grasp --png-strip / --video show")
    p.add_argument("--png-strip", type=Path, default=None, help="PNG with frames of one trial side by side")
    p.add_argument("--video", type=Path, default=None, help="mp4 of one trial (needs imageio-ffmpeg)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from simgrasp.core.errors import InputError
    from simgrasp.gripper.geometry import GripperGeometry
    from simgrasp.io.grasps import load_graspgroup
    from simgrasp.physics.config import TrialConfig
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.results import result_lines, write_trial_results
    from simgrasp.physics.trials import run_trials
    from simgrasp.sensing.pictures import load_dataset_scene

    spec, library = load_dataset_scene(args.dataset, args.scene, args.library)
    grasps = load_graspgroup(args.grasps, max_width=GripperGeometry().max_width)  # validated: R, widths
    targets = np.full(len(grasps), args.target, dtype=np.int64) if args.target is not None else grasps.object_id
    if args.index < 0 or (len(grasps) and args.index >= len(grasps)):
        raise InputError(f"--index {args.index}: the grasp file has {len(grasps)} grasps")
    cfg = dataclasses.replace(TrialConfig.fast() if args.fast else TrialConfig.reference(), threads=args.threads)
    tm = TrialModel(spec, library, cfg)
    res = run_trials(tm, grasps, targets, args.friction)
    scores = None
    if args.score:
        from simgrasp.physics.score import physical_scores

        scores = physical_scores(tm, grasps, targets)
    print("\n".join(result_lines(res, None if scores is None else scores.score)))
    if args.out is not None:
        write_trial_results(args.out, res, cfg, scores, parent=args.grasps, scene=args.scene, dataset=str(args.dataset))
        print(args.out)
    if args.png_strip is not None or args.video is not None:
        from simgrasp.physics.trajectory import trial_pictures

        for path in trial_pictures(tm, grasps[[args.index]], int(targets[args.index]), args.friction,
                                   strip=args.png_strip, video=args.video):
            print(path)
    return 0
