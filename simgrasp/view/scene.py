"""`view_scene`: one dataset scene in a Rerun recording (`simgrasp view`).

Entities (world frame = simgrasp's: table top at z = 0, z up)::

    world/scene/<body>/g<k>          the scene's visual geoms as MuJoCo has them (meshes, table)
    world/cameras/view_<v>           camera pose + pinhole (K), with its RGB (MuJoCo render), depth and
                                     segmentation images
    world/clouds/view_<v>            that view's point cloud, coloured by object (class ids: object id + 1)
    world/labels                     labelled grasps (gripper outlines) coloured by score or trial outcome
    world/planner/<name>             a planner's top-k on one view, coloured by rank (or outcome, executed)
    world/trial/<body>/g<k>          one trial's model (scene + gripper); body poses on the `trial` timeline

`ViewConfig` is what is shown (the view stage's settings). The recording is saved to an `.rrd` file
headless (`save`) or streamed to a spawned viewer (`spawn`).
Torch is imported only for a network planner; mujoco for geometry and trials.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet

SUCCESS_RGB, FAIL_RGB, UNKNOWN_RGB = (40, 190, 60), (220, 50, 40), (150, 150, 150)


@dataclass(frozen=True)
class ViewConfig:
    """What is shown of the scene."""

    scene: int
    """scene id"""
    views: tuple[int, ...] | Literal["all"] = "all"
    """camera views to show (e.g. 0 1), or all"""
    labels: Literal["score", "outcome", "none"] = "score"
    """colour labelled grasps by mu (score) or by physics trial outcome; none: no labels"""
    score: Literal["analytic", "physical"] = "analytic"
    """mu source of --labels score"""
    max_grasps: int = 300
    """labelled grasps drawn (a deterministic spread over the valid cells)"""
    planner: str | None = None
    """analytic | random | oracle | RUN_DIR: draw its top-k"""
    planner_view: int = 0
    """the camera view the planner sees"""
    top_k: int = 10
    """planner grasps drawn"""
    execute: bool = False
    """run the planner's top-k in MuJoCo, colour by outcome"""
    trial: int | None = None
    """index of a grasp shown (planner top-k, else labels): its trial on the 'trial' timeline"""
    trial_fps: float = 50.0
    """timeline samples per simulated second of the trial"""

    def __post_init__(self) -> None:
        if self.views != "all" and (not self.views or min(self.views) < 0):
            raise InputError(f"--views {' '.join(map(str, self.views))}: give one or more view ids >= 0, or all")
        if self.top_k < 1 or self.max_grasps < 0:
            raise InputError("--top-k must be >= 1 and --max-grasps >= 0")
        if not self.trial_fps > 0:
            raise InputError(f"--trial-fps {self.trial_fps}: use a number > 0")


def gripper_strips(grasps: GraspSet, finger_length: float = 0.06, stem: float = 0.03) -> list[np.ndarray]:
    """Two line strips per grasp in the world: the U of fingers and palm, and the approach stem behind it."""
    out = []
    for k in range(len(grasps)):
        R, t = grasps.rotation[k], grasps.translation[k]
        d, w = float(grasps.depth[k]), float(min(grasps.width[k], 0.10))
        root = d - finger_length
        u = np.array([[d, -w / 2, 0], [root, -w / 2, 0], [root, w / 2, 0], [d, w / 2, 0]])
        s = np.array([[root, 0, 0], [root - stem, 0, 0]])
        out += [u @ R.T + t, s @ R.T + t]
    return out


def score_rgb(mu: np.ndarray) -> np.ndarray:
    """(N, 3) uint8: green for the smallest mu (best grasp) through yellow to red at mu 1.2; NaN (holds at no
    mu) dark red."""
    m = np.asarray(mu, dtype=np.float64)
    t = np.clip((m - 0.2) / 1.0, 0.0, 1.0)
    rgb = np.stack([np.clip(2 * t, 0, 1), np.clip(2 * (1 - t), 0, 1), np.full_like(t, 0.1)], axis=1)
    rgb[~np.isfinite(m)] = (0.45, 0.05, 0.05)
    return (255 * rgb).astype(np.uint8)


def _log_grasps(rec: Any, path: str, grasps: GraspSet, rgb: np.ndarray, labels: list[str]) -> None:
    import rerun as rr

    rgb2 = np.repeat(np.asarray(rgb, dtype=np.uint8), 2, axis=0)
    rec.log(path, rr.LineStrips3D(gripper_strips(grasps), colors=rgb2, radii=0.0008,
                                  labels=[lab for lab in labels for _ in range(2)], show_labels=False), static=True)


def _log_cameras(rec: Any, dset: Any, sid: int, spec: Any, library: Any, views: tuple[int, ...] | None) -> None:
    import rerun as rr

    from simgrasp.scenes.build import object_rgba
    from simgrasp.sensing.camera import CameraConfig
    from simgrasp.sensing.render import SceneRenderer, render_model

    names = [o.name for o in spec.objects]
    n_objects = len(names)

    ann = [rr.AnnotationInfo(id=0, label="table/background", color=(120, 120, 120))]
    ann += [rr.AnnotationInfo(id=i + 1, label=f"{i}: {names[i]}",
                              color=tuple(int(255 * c) for c in object_rgba(i)[:3])) for i in range(n_objects)]
    rec.log("world", rr.AnnotationContext(ann), static=True)
    v = dset.views(sid)
    n = len(v["T_world_camera"])
    shown = list(range(n)) if views is None else [x for x in views if 0 <= x < n]
    # the dataset stores no colour: render it from the same camera, as the GraspNet export does
    cam_cfg = CameraConfig(**dset.meta["config"]["camera"])
    model, data = render_model(spec, library, cam_cfg)
    with SceneRenderer(model, data, cam_cfg) as renderer:
        rgb = {k: renderer.rgb(v["T_world_camera"][k]) for k in shown}
    for k in shown:
        T = v["T_world_camera"][k]
        cam = f"world/cameras/view_{k}"
        h, w = v["depth"][k].shape
        rec.log(cam, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), static=True)
        rec.log(cam, rr.Pinhole(image_from_camera=v["K"], resolution=[w, h], camera_xyz=rr.ViewCoordinates.RDF),
                static=True)
        rec.log(f"{cam}/rgb", rr.Image(rgb[k]), static=True)
        rec.log(f"{cam}/depth", rr.DepthImage(v.get("depth_noisy", v["depth"])[k], meter=1.0), static=True)
        rec.log(f"{cam}/segmentation", rr.SegmentationImage(v["segmentation"][k].astype(np.int32) + 1), static=True)
        pts, ids = dset.cloud(sid, k)
        rec.log(f"world/clouds/view_{k}", rr.Points3D(pts, class_ids=ids.astype(np.int32) + 1, radii=0.0015),
                static=True)


def _labelled(dataset: Path, sid: int, cfg: ViewConfig) -> tuple[GraspSet, np.ndarray, list[str]]:
    """Labelled grasps to draw, their colours and hover labels."""
    from simgrasp.core.vocabulary import REASONS
    from simgrasp.io.labels import load_scene_labels

    L = load_scene_labels(dataset, sid)
    if cfg.labels == "outcome":
        cells = L.phys_cell
        rgb = np.array([SUCCESS_RGB if o == 0 else FAIL_RGB if o == 1 else UNKNOWN_RGB for o in L.phys_outcome],
                       dtype=np.uint8).reshape(-1, 3)
        labels = [f"object {o}: {REASONS[r]}, physical mu {s:.1f}" for o, r, s in
                  zip(L.point_object_id[L.cell_indices(cells)[0]], L.phys_reason, L.phys_score)]
    else:
        valid = np.flatnonzero(L.valid)
        mu = (L.fc_score.reshape(-1) if cfg.score == "analytic" else L.physical_score_dense().reshape(-1))
        if cfg.score == "physical":
            valid = np.intersect1d(valid, L.phys_cell)
        pick = np.linspace(0, len(valid) - 1, min(cfg.max_grasps, len(valid))).round().astype(np.int64)
        cells = valid[np.unique(pick)] if len(valid) else valid
        rgb = score_rgb(mu[cells])
        labels = [f"object {o}: {cfg.score} mu {m:.1f}" for o, m in zip(L.point_object_id[L.cell_indices(cells)[0]],
                                                                          mu[cells])]
    if len(cells) > cfg.max_grasps:
        keep = np.linspace(0, len(cells) - 1, cfg.max_grasps).round().astype(np.int64)
        cells, rgb, labels = cells[keep], rgb[keep], [labels[i] for i in keep]
    return L.to_graspset(cells, np.zeros(len(cells))), rgb, labels


def _planned(dset: Any, sid: int, spec: Any, library: Any, cfg: ViewConfig) -> GraspSet:
    """The planner's top-k as the evaluation ranks them (NMS, top 50, each grasp assigned its object)."""
    from simgrasp.evaluate.ap import SceneGeometry, evaluate_view_ap
    from simgrasp.evaluate.planners import Observation, SceneTruth, make_planner, plan_view

    views = dset.views(sid)
    if not 0 <= cfg.planner_view < len(views["T_world_camera"]):
        raise InputError(f"--planner-view {cfg.planner_view}: scene {sid} has views 0..{len(views['K']) - 1}")
    pts, _ = dset.cloud(sid, cfg.planner_view)
    obs = Observation(pts, views["T_world_camera"][cfg.planner_view], scene_id=sid, view=cfg.planner_view)
    planned = plan_view(make_planner(cfg.planner), obs, SceneTruth(spec, library, dset.root))  # type: ignore[arg-type]  # planner is set when a planner view is asked for
    va = evaluate_view_ap(planned.grasps, SceneGeometry(spec, library))
    return va.grasps[np.arange(min(cfg.top_k, len(va.grasps)))]


def _trial_outcomes(spec: Any, library: Any, grasps: GraspSet) -> tuple[np.ndarray, list[str]]:
    """Outcome (0 success, 1 fail, 2 invalid) and reason of each grasp executed in the scene (fast trials)."""
    from simgrasp.core.vocabulary import REASONS
    from simgrasp.physics.config import TrialConfig
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.trials import run_trials

    res = run_trials(TrialModel(spec, library, TrialConfig.fast()), grasps, grasps.object_id)
    return np.asarray(res.outcome), [REASONS[r] for r in res.reason]


def _log_trial(rec: Any, spec: Any, library: Any, grasp: GraspSet, fps: float) -> dict[str, Any]:
    """One full-protocol trial of `grasp` (length 1): its model once, its body poses on the `trial` timeline."""
    import mujoco
    import rerun as rr

    from simgrasp.physics.config import TrialConfig
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.trajectory import trial_trajectory
    from simgrasp.view.mjlog import log_body_poses, log_model

    cfg = TrialConfig.reference()
    tm = TrialModel(spec, library, cfg)
    traj = trial_trajectory(tm, grasp, int(grasp.object_id[0]))
    states = traj.states
    times = np.arange(len(states)) * cfg.timestep
    d = mujoco.MjData(tm.model)
    traj.apply(tm, d, 0)
    bodies = log_model(rec, tm.model, d, "world/trial")
    step = max(1, round(1.0 / (fps * cfg.timestep)))
    frames = list(range(0, len(states), step)) + ([len(states) - 1] if (len(states) - 1) % step else [])
    for i in frames:
        traj.apply(tm, d, i)
        rec.set_time("trial", duration=float(times[i] - times[0]))
        log_body_poses(rec, tm.model, d, "world/trial", bodies)
    rec.log("world/trial", rr.TextLog(f"trial of grasp on object {int(grasp.object_id[0])}: "
                                      f"{len(frames)} frames over {float(times[-1] - times[0]):.2f} s"))
    return {"frames": len(frames), "seconds": float(times[-1] - times[0])}


def view_scene(dataset: str | Path, config: ViewConfig, save: str | Path | None = None,
               spawn: bool = False, library: str | Path | None = None) -> dict[str, Any]:
    """Log scene `config.scene` of `dataset` to Rerun: saved to `save` (.rrd) and/or a spawned viewer
    (`library`: the object library, default the dataset's)."""
    import mujoco
    import rerun as rr

    from simgrasp.assets.library import Library
    from simgrasp.core.errors import DatasetError
    from simgrasp.core.vocabulary import OUTCOMES
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.scenes.build import compile_scene
    from simgrasp.scenes.spec import SceneSpec
    from simgrasp.view.mjlog import log_model

    if save is None and not spawn:
        raise InputError("nothing to show to: pass --save FILE.rrd (headless) or run where a display is")
    root = Path(dataset)
    dset = SceneDataset(root)
    sid = config.scene
    spec = SceneSpec.from_json(dset.scene_json(sid))
    lib = Library.load(library or dset.meta.get("library_root"))
    if lib.hash != spec.library_hash:
        raise DatasetError(f"library {lib.root} is not the one scene {sid} was made with; pass it with --library")
    rec = rr.RecordingStream("simgrasp", recording_id=f"{root.name}-scene-{sid}")
    # Recorded in memory and written in one atomic step: a full disk is one OSError, never a partial .rrd
    # under the final name.
    memory = rec.memory_recording() if save is not None else None
    if spawn:
        rec.spawn(connect=save is None)
    report: dict[str, Any] = {"scene": sid, "save": str(save) if save else None}
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    model, data = compile_scene(spec, lib)
    mujoco.mj_forward(model, data)
    report["bodies"] = len(log_model(rec, model, data, "world/scene"))
    _log_cameras(rec, dset, sid, spec, lib, None if config.views == "all" else config.views)
    shown: GraspSet | None = None
    if config.labels != "none":
        shown, rgb, labels = _labelled(root, sid, config)
        _log_grasps(rec, "world/labels", shown, rgb, labels)
        report["labels"] = len(shown)
    if config.planner is not None:
        shown = _planned(dset, sid, spec, lib, config)
        path = f"world/planner/{Path(config.planner).name}"
        if config.execute:
            outcome, reasons = _trial_outcomes(spec, lib, shown)
            rgb = np.array([SUCCESS_RGB if o == 0 else FAIL_RGB if o == 1 else UNKNOWN_RGB for o in outcome],
                           dtype=np.uint8).reshape(-1, 3)
            labels = [f"rank {k + 1}: {r}" for k, r in enumerate(reasons)]
            report["outcomes"] = [OUTCOMES[int(o)] for o in outcome]
            report["reasons"] = list(reasons)
        else:
            rgb = score_rgb(np.linspace(0.2, 1.2, max(len(shown), 1))[: len(shown)])  # rank 1 green
            labels = [f"rank {k + 1}, score {s:.3f}" for k, s in enumerate(shown.score)]
        _log_grasps(rec, path, shown, rgb, labels)
        report["planned"] = len(shown)
    if config.trial is not None:
        if shown is None or not 0 <= config.trial < len(shown):
            raise InputError(f"--trial {config.trial}: pick one of the {0 if shown is None else len(shown)} grasps "
                             "shown (the planner's top-k, else the labelled grasps)")
        report["trial"] = _log_trial(rec, spec, lib, shown[np.array([config.trial])], config.trial_fps)
    rec.flush(timeout_sec=60.0)
    if memory is not None:
        from simgrasp.io.atomic import atomic_write_bytes

        atomic_write_bytes(Path(str(save)), memory.drain_as_bytes())
        rec.disconnect()
    return report
