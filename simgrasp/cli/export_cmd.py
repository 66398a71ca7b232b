"""`simgrasp export`: a dataset in other tools' formats (parsing only; `simgrasp.export` does the work).

* `export DATASET --format graspnet1b --out DIR [--overlay NAME] [--split S] [--score S]`: GraspNet-1Billion's
  layout (graspnet-baseline, graspnetAPI); docs/interop.md;
* `export DATASET --scene I --grasps OUT.npy [--ply OUT.ply]` (`--format graspgroup`, the default): one
  scene's labelled grasps as a graspnetAPI GraspGroup array, its fused point cloud as PLY;
* `export EXPORT_DIR --format graspnet1b-dump --dump DUMP --out FOLDER [--source DATASET]`: graspnet-baseline's
  test.py predictions on an export, back as a `--planner grasps:FOLDER` for `simgrasp evaluate`.

Nothing heavy (mujoco, open3d, torch) is imported at module level.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    e = sub.add_parser("export", help="a dataset as GraspNet-1Billion (--format graspnet1b) or a scene as GraspGroup .npy",
                       description="--format graspnet1b: the labelled scenes in GraspNet-1Billion's directory layout "
                       "(graspnet-baseline's GraspNetDataset and graspnetAPI read it; docs/interop.md). Several "
                       "datasets (train, test splits) can be exported into one --out. --format graspgroup: one "
                       "scene's labelled grasps as GraspGroup rows (N, 17).")
    e.add_argument("dataset", type=Path)
    e.add_argument("--format", choices=("graspgroup", "graspnet1b", "graspnet1b-dump"), default="graspgroup",
                   help="default: graspgroup; graspnet1b-dump: DATASET is an export dir, --dump graspnet-baseline's "
                   "test.py --dump_dir, --out the grasps folder to write")
    g = e.add_argument_group("--format graspnet1b")
    g.add_argument("--out", type=Path, default=None, help="export directory (created, or added to)")
    g.add_argument("--overlay", default=None, help="corruption overlay NAME of the dataset (labels per scene)")
    g.add_argument("--split", default="auto", choices=("auto", "train", "test_seen", "test_similar", "test_novel"),
                   help="GraspNet split of the scenes (auto: seen -> train, similar -> test_similar, novel -> test_novel)")
    g.add_argument("--labels", default="auto", choices=("auto", "object", "scene"),
                   help="object: GraspNet's per-object labels (clean analytic only); scene: per-scene labels "
                   "(overlays, physical scores); auto: object when possible")
    g.add_argument("--camera", default="realsense", choices=("realsense", "kinect"), help="camera folder name")
    g.add_argument("--no-rgb", action="store_true", help="skip the RGB renders (graspnet-baseline reads rgb/ too)")
    g.add_argument("--factor-depth", type=float, default=1000.0, help="depth PNG units per metre (default 1000: mm)")
    g.add_argument("--first-id", type=int, default=None, help="first GraspNet scene id (default: the split's next free)")
    g.add_argument("--scenes", default=None, help="comma-separated simgrasp scene ids (default: every labelled scene)")
    g.add_argument("--dump", type=Path, default=None, help="graspnet1b-dump: graspnet-baseline test.py's --dump_dir")
    g.add_argument("--source", type=Path, default=None,
                   help="graspnet1b-dump: the simgrasp dataset whose exported scenes to convert")
    s = e.add_argument_group("--format graspgroup")
    s.add_argument("--scene", type=int, default=None, help="scene id")
    s.add_argument("--grasps", type=Path, default=None, help="output GraspGroup .npy (N, 17)")
    s.add_argument("--ply", type=Path, default=None, help="output PLY of the scene's fused point cloud")
    e.add_argument("--score", choices=("physical", "analytic", "hybrid"), default=None,
                   help="graspgroup: physical (default; verified grasps) or analytic; graspnet1b: analytic (default, "
                   "GraspNet's semantics), physical or hybrid (physical where verified, else analytic)")
    e.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from simgrasp.core.errors import InputError

    if args.format == "graspgroup":
        if args.scene is None or args.grasps is None:
            raise InputError("--format graspgroup needs --scene I and --grasps OUT.npy (or pass --format graspnet1b --out DIR)")
        from simgrasp.export.graspgroup import export_graspgroup

        r = export_graspgroup(args.dataset, args.scene, args.grasps, score=args.score or "physical", ply=args.ply)
        print(f"{r['grasps']}: {r['n']} grasps ({r['positive']} positive), score = {r['score']}")
        if "ply" in r:
            print(f"{r['ply']}: {r['points']} points (all views fused, world frame)")
        return 0
    if args.out is None:
        raise InputError(f"--format {args.format} needs --out DIR")
    if args.format == "graspnet1b-dump":
        if args.dump is None:
            raise InputError("--format graspnet1b-dump needs --dump DUMP_DIR (graspnet-baseline test.py's --dump_dir)")
        from simgrasp.export.graspnet_dump import dump_to_folder

        print(json.dumps(dump_to_folder(args.dataset, args.dump, args.out, dataset=args.source, camera=args.camera)))
        return 0
    try:
        scenes = None if args.scenes is None else tuple(int(x) for x in args.scenes.split(",") if x.strip())
    except ValueError:
        raise InputError(f"--scenes {args.scenes!r}: use comma-separated scene ids, e.g. 0,1,2") from None
    from simgrasp.export import GraspNet1BConfig, export_graspnet1b

    cfg = GraspNet1BConfig(split=args.split, overlay=args.overlay, score=args.score or "analytic", labels=args.labels,
                           camera=args.camera, rgb=not args.no_rgb, factor_depth=args.factor_depth,
                           first_id=args.first_id, scene_ids=scenes)
    doc = export_graspnet1b(args.dataset, args.out, cfg)
    print(json.dumps({"out": str(args.out), "label_mode": doc["layout"]["label_mode"], "splits": doc["splits"],
                      "objects": len(doc["objects"]), "grid": doc["layout"]["grid"]}, indent=2))
    return 0
