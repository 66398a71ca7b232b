"""`simgrasp trial`: run grasps from a GraspGroup file as MuJoCo trials in a dataset scene.

Prints one line per grasp (outcome, reason, lift, slip), optionally writes the results (`--out`, an
`.npz` of the TrialResults arrays plus a JSON metadata string) and pictures of one trial
(`--png-strip` frames side by side, or `--video` mp4).
"""

from __future__ import annotations

import argparse
import json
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

    from simgrasp.assets.library import Library
    from simgrasp.core.errors import DatasetError, InputError
    from simgrasp.gripper.geometry import GripperGeometry
    from simgrasp.io.atomic import atomic_save_npz
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.io.grasps import load_graspgroup
    from simgrasp.io.hashing import sha256_file
    from simgrasp.io.meta import artifact_meta
    from simgrasp.physics.config import TrialConfig
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.trials import OUTCOMES, REASONS, run_trials
    from simgrasp.scenes.spec import SceneSpec

    dset = SceneDataset(args.dataset)
    spec = SceneSpec.from_json(dset.scene_json(args.scene))
    library = Library.load(args.library or dset.meta.get("library_root"))
    if library.hash != spec.library_hash:
        raise DatasetError(
            f"library {library.root} is not the one scene {args.scene} was made with; pass it with --library"
        )
    grasps = load_graspgroup(args.grasps, max_width=GripperGeometry().max_width)  # validated: R, widths
    targets = np.full(len(grasps), args.target, dtype=np.int64) if args.target is not None else grasps.object_id
    cfg = TrialConfig.fast() if args.fast else TrialConfig.reference()
    cfg = dataclasses.replace(cfg, threads=args.threads)
    if args.index < 0 or (len(grasps) and args.index >= len(grasps)):
        raise InputError(f"--index {args.index}: the grasp file has {len(grasps)} grasps")
    tm = TrialModel(spec, library, cfg)
    res = run_trials(spec, library, grasps, targets, cfg, args.friction, trial_model=tm)
    scores = None
    if args.score:
        from simgrasp.physics.score import physical_scores

        scores = physical_scores(spec, library, grasps, targets, cfg, trial_model=tm)
    print(f"{'grasp':>5s} {'target':>6s} {'mu':>5s} {'outcome':8s} {'reason':22s} {'lift cm':>7s} {'slip cm':>7s} {'slip deg':>8s}"
          + (f" {'score':>5s}" if scores is not None else ""))
    for k in range(len(res)):
        line = (f"{k:5d} {res.target[k]:6d} {res.friction[k]:5.2f} {OUTCOMES[res.outcome[k]]:8s} "
                f"{REASONS[res.reason[k]]:22s} {100 * res.lifted_height[k]:7.1f} {100 * res.slip_distance[k]:7.2f} "
                f"{np.degrees(res.slip_angle[k]):8.1f}")
        if scores is not None:
            line += f" {scores.score[k]:5.2f}"
        print(line)
    print(json.dumps(res.summary()))
    if args.out is not None:
        meta = artifact_meta("trial-results", cfg, seed=cfg.seed, parent_hash=sha256_file(args.grasps),
                             scene=args.scene, dataset=str(args.dataset), reasons=list(REASONS), outcomes=list(OUTCOMES))
        arrays = res.arrays()
        if scores is not None:
            arrays.update(physical_score=scores.score, score_tested=scores.tested, score_frictions=scores.frictions)
        atomic_save_npz(args.out, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
        print(args.out)
    if args.png_strip is not None or args.video is not None:
        _pictures(args, spec, tm, grasps, targets, cfg)
    return 0


def _pictures(args, spec, tm, grasps, targets, cfg) -> None:
    """Render one trial (always the full reference protocol, plain loop) as a strip or a video."""
    import mujoco
    import numpy as np

    from simgrasp.io.atomic import atomic_write_bytes
    from simgrasp.physics.trials import trial_trajectory
    from simgrasp.sensing.pictures import write_png

    k = args.index
    states, _times = trial_trajectory(tm, grasps[k], int(targets[k]), cfg, args.friction)
    m = tm.model
    d = mujoco.MjData(m)
    w, h = 320, 240
    r = mujoco.Renderer(m, h, w)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = grasps.translation[k] + np.array([0.0, 0.0, 0.07])
    cam.distance, cam.azimuth, cam.elevation = 0.55, -60.0, -25.0
    opt = mujoco.MjvOption()
    opt.geomgroup[3] = 1  # show the convex hulls the trial collides

    def frame(s: np.ndarray) -> np.ndarray:
        mujoco.mj_setState(m, d, s, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        mujoco.mj_forward(m, d)
        r.update_scene(d, camera=cam, scene_option=opt)
        return r.render().copy()

    if args.png_strip is not None:
        idx = np.linspace(0, len(states) - 1, 8).round().astype(int)
        write_png(args.png_strip, np.concatenate([frame(states[i]) for i in idx], axis=1))
        print(args.png_strip)
    if args.video is not None:
        import io

        import imageio.v3 as iio

        step = max(1, round(1 / 30 / cfg.timestep))
        frames = np.stack([frame(states[i]) for i in range(0, len(states), step)])
        buf = io.BytesIO()
        iio.imwrite(buf, frames, extension=".mp4", fps=30)
        atomic_write_bytes(args.video, buf.getvalue())
        print(args.video)
    r.close()
