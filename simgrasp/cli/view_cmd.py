"""`simgrasp view`: one dataset scene in Rerun (parsing only; `simgrasp.view` does the work).

`simgrasp view DATASET --scene I [--planner P [--execute]] [--trial K] --save FILE.rrd` writes a recording
headless; without --save it opens the Rerun viewer when a display is there. Needs the `view` extra.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="look at a scene in Rerun: meshes, clouds, labelled grasps, planner top-k, trials",
                       description="Log one scene of a dataset to Rerun (pip install 'simgrasp[view]'): its meshes, "
                       "each camera's cloud with segmentation, labelled grasps coloured by score or outcome, a "
                       "planner's top-k and a trial's trajectory on the 'trial' timeline. --save writes an .rrd "
                       "(open it with `rerun FILE.rrd`); without it the viewer opens when a display is there.")
    p.add_argument("dataset", type=Path)
    p.add_argument("--scene", type=int, required=True, help="scene id")
    p.add_argument("--views", default=None, help="comma-separated camera views to show (default: all)")
    p.add_argument("--labels", default="score", choices=("score", "outcome", "none"),
                   help="colour labelled grasps by mu (score) or by physics trial outcome; none: no labels")
    p.add_argument("--score", default="analytic", choices=("analytic", "physical"), help="mu source of --labels score")
    p.add_argument("--max-grasps", type=int, default=300, help="labelled grasps drawn (default 300)")
    p.add_argument("--planner", default=None, help="analytic | random | oracle | RUN_DIR: draw its top-k")
    p.add_argument("--planner-view", type=int, default=0, help="the camera view the planner sees (default 0)")
    p.add_argument("--top-k", type=int, default=10)
    p.add_argument("--execute", action="store_true", help="run the planner's top-k in MuJoCo, colour by outcome")
    p.add_argument("--trial", type=int, default=None,
                   help="index of a grasp shown (planner top-k, else labels): its trial on the 'trial' timeline")
    p.add_argument("--library", type=Path, default=None, help="object library (default: the dataset's)")
    p.add_argument("--save", type=Path, default=None, help="write the recording to this .rrd file (headless)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import json

    from simgrasp.core.errors import InputError

    try:
        import rerun  # noqa: F401
    except ImportError:
        raise InputError("simgrasp view needs rerun-sdk: pip install 'simgrasp[view]'") from None
    from simgrasp.view import SceneViewConfig, view_scene

    try:
        views = None if args.views is None else tuple(int(x) for x in args.views.split(",") if x.strip())
    except ValueError:
        raise InputError(f"--views {args.views!r}: use comma-separated view indices, e.g. 0,3") from None
    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if args.save is None and not display:
        raise InputError("no display here: pass --save FILE.rrd and open it with `rerun FILE.rrd` elsewhere")
    cfg = SceneViewConfig(scene=args.scene, views=views, labels=args.labels, score=args.score,
                          max_grasps=args.max_grasps, planner=args.planner, planner_view=args.planner_view,
                          top_k=args.top_k, execute=args.execute, trial=args.trial,
                          library=str(args.library) if args.library else None)
    report = view_scene(args.dataset, cfg, save=args.save, spawn=args.save is None)
    print(json.dumps(report))
    return 0
