"""Clutter removal (VGN / GIGA protocol): observe, plan, execute the best grasp, continue from its end state.

A round samples a fresh scene of `n_objects` objects of the split (pile or packed, `simgrasp.scenes`),
settles it, then repeats: render one depth view (`simgrasp.sensing`) -> planner (an oracle is told the
current scene through `GroundTruthPlanner.set_truth`; every other planner's grasps pass the cloud
collision filter, `simgrasp.evaluate.cloud_filter`) -> the highest-scoring remaining grasp is executed as
a MuJoCo trial (`simgrasp.physics`) aimed at the object nearest its centre -> the
next scene is the trial's physical end state: every object at its pose in the trial's last simulated
state (`TrialResults.final_pose` of `run_trials`), the object held up by the gripper removed on a
success, the gripper removed, the rest re-settled (`simgrasp.scenes.settle.settle_scene`) -> observe
again. A failed grasp therefore disturbs the pile (pushes, tips or knocks objects) and the next view
differs, as in VGN/GIGA where grasps run in the one simulated scene. Objects that end below the table
top or beyond its edge (`fell_off`) or outside the workspace (`left_workspace`), at the end of the trial
or after re-settling, are removed and counted as such, never as successes. A round ends when the table
is clear, the planner returns no grasp, two attempts in a row fail, or after
`n_objects * max_attempts_factor` attempts.

A success is a trial that lifts and holds an object through the shake: its target (`success`) or, as in
VGN where the target is not defined, another object (`wrong_object`, counted and reported apart).
Simplifications, stated in the results: velocities at the end of the trial are dropped (re-settling
starts from rest at the end poses); with the trial config's levers (early exit, crop) the end state is
that of the lever-run trial (a trial decided early ends with the gripper in place; cropped objects stay
where they were); an invalid trial (the simulation failed) leaves the scene as it was.

GSR = successes / attempts, DR = objects removed by successful grasps / objects, per seed over its
rounds; mean and sample standard deviation over seeds (undefined, NaN, with one seed). Round r of seed s uses
scene seed `derive_seed(s, r)`, recorded with
the round; each attempt records the poses of the scene it observed (with the round's first scene, enough
to replay it alone), what was removed, what fell off or left the workspace, and how far the remaining
objects moved.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.planner import Observation, Planner
from simgrasp.core.rng import derive_seed
from simgrasp.evaluate.cloud_filter import CollisionFilterConfig
from simgrasp.evaluate.config import ClutterConfig, PhysicsEvalConfig
from simgrasp.evaluate.oracle import SceneTruth
from simgrasp.evaluate.planners import plan_view
from simgrasp.scenes.spec import SceneObject, SceneSpec


def observe(spec: SceneSpec, library: Library, config: ClutterConfig) -> Observation:
    """Render the clutter camera's depth view of `spec` into a world-frame cloud (workspace crop)."""
    from simgrasp.sensing.camera import CameraConfig, depth_to_world_points, free_view_pose
    from simgrasp.sensing.render import SceneRenderer, render_model

    cam = CameraConfig().scaled(config.camera_width, config.camera_height)
    x0, x1, y0, y1 = spec.workspace_xy
    T_world_camera = free_view_pose(config.camera_azimuth_deg, config.camera_elevation_deg, config.camera_distance,
                                    ((x0 + x1) / 2, (y0 + y1) / 2, 0.0))
    model, data = render_model(spec, library, cam)
    with SceneRenderer(model, data, cam) as r:
        depth, _ = r.depth_and_segmentation(T_world_camera)
    pc, pw, _ = depth_to_world_points(depth, cam.K, T_world_camera)
    m = 0.05
    keep = (pw[:, 0] >= x0 - m) & (pw[:, 0] <= x1 + m) & (pw[:, 1] >= y0 - m) & (pw[:, 1] <= y1 + m) & (pw[:, 2] >= -m)
    return Observation(pw[keep].astype(np.float64), T_world_camera, pc[keep].astype(np.float64),
                       scene_id=int(spec.scene_id), view=0)


def scene_from_poses(spec: SceneSpec, poses: np.ndarray,
                     drop: set[int] | frozenset[int] = frozenset()) -> SceneSpec | None:
    """`spec` with its objects at `poses` ((n, 7) pos + quat wxyz) and the objects in `drop` removed.

    None when nothing is left; not yet re-settled (`settled=False`, no drop box: it re-settles from
    these poses)."""
    poses = np.asarray(poses, dtype=np.float64)
    objs = tuple(SceneObject(o.name, tuple(float(x) for x in poses[i, :3]), tuple(float(x) for x in poses[i, 3:7]),  # type: ignore[arg-type]  # tuple() of fixed-size slices: mypy cannot see their length
                             o.friction, o.mass_kg)
                 for i, o in enumerate(spec.objects) if i not in drop)
    if not objs:
        return None
    extra = {k: v for k, v in spec.extra.items() if k != "drop_box"}  # re-settle from the current poses
    return SceneSpec(spec.scene_id, spec.seed, spec.family, spec.split, spec.library_hash, objs, spec.table,
                     spec.workspace_xy, False, extra)


def spec_poses(spec: SceneSpec) -> np.ndarray:
    """(n, 7) pos + quat wxyz of the objects of `spec`."""
    return np.array([list(o.pos) + list(o.quat) for o in spec.objects], dtype=np.float64).reshape(-1, 7)


def without_object(spec: SceneSpec, index: int) -> SceneSpec | None:
    """The scene with object `index` removed (None when it was the last one); not yet re-settled."""
    return scene_from_poses(spec, spec_poses(spec), {index})


def left_scene(spec: SceneSpec, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(fell_off, left_workspace) (n,) bool: objects whose centre is below the table top or beyond its
    edge, and (the others) objects outside the workspace in x-y."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 7)[:, :3]
    hx, hy = spec.table.size_xy[0] / 2, spec.table.size_xy[1] / 2
    with np.errstate(invalid="ignore"):
        off = ~(p[:, 2] >= 0.0) | ~(np.abs(p[:, 0]) <= hx) | ~(np.abs(p[:, 1]) <= hy)  # NaN counts as off
        x0, x1, y0, y1 = spec.workspace_xy
        out = ~off & ((p[:, 0] < x0) | (p[:, 0] > x1) | (p[:, 1] < y0) | (p[:, 1] > y1))
    return off, out


def next_scene(spec: SceneSpec, end_poses: np.ndarray, gone: int, library: Library,
               scfg: Any) -> tuple[SceneSpec | None, dict[str, Any]]:
    """The scene after an executed trial: objects at the trial's end poses, object `gone` (>= 0: lifted
    away) removed, re-settled without the gripper; objects off the table or outside the workspace (at
    the end of the trial or after settling) removed. Returns the settled scene (None when empty) and what
    happened: `fell_off` / `left_workspace` (indices into `spec.objects`), `settle` (the last report's
    accepted / reason)."""
    from simgrasp.core.errors import SimgraspError
    from simgrasp.scenes.settle import REASON_UNSTABLE, settle_scene

    n = len(spec.objects)
    keep = [i for i in range(n) if i != gone]  # indices into spec.objects of the current scene's objects
    fell: list[int] = []
    left: list[int] = []
    poses = np.asarray(end_poses, dtype=np.float64).reshape(n, 7)
    cur: SceneSpec | None = None
    info: dict[str, Any] = {"settle": None}
    for _ in range(n + 1):  # each pass removes at least one object or ends
        off, out = left_scene(spec, poses)
        fell += [i for i in keep if off[i]]
        left += [i for i in keep if out[i]]
        keep = [i for i in keep if not (off[i] or out[i])]
        if not keep:
            cur = None
            break
        drop = set(range(n)) - set(keep)
        nxt = scene_from_poses(spec, poses, drop)
        assert nxt is not None  # `keep` is not empty
        try:
            settled, rep = settle_scene(nxt, library, scfg)  # accepted or not: where things came to rest
            info["settle"] = {"accepted": bool(rep.accepted), "reason": rep.reason}
        except SimgraspError as exc:
            settled, rep = nxt, None
            info["settle"] = {"accepted": False, "reason": f"error: {exc}"}
        if rep is not None and rep.reason == REASON_UNSTABLE:
            settled = nxt  # the settling simulation failed: continue from the unsettled end poses
        sp = spec_poses(settled)
        poses = poses.copy()
        poses[keep] = sp
        off, out = left_scene(spec, poses)
        if not np.any((off | out)[keep]):
            cur = settled
            break
    info["fell_off"] = sorted(fell)
    info["left_workspace"] = sorted(left)
    return cur, info


def _attempt(planner: Planner, cur: SceneSpec, library: Library, config: ClutterConfig, tc: Any, scfg: Any,
             attempt: int, collision_filter: CollisionFilterConfig | None
             ) -> tuple[dict[str, Any], SceneSpec | None, dict[str, Any], bool] | None:
    """Plan on one view of `cur`, execute the best grasp and settle what is left; None when the planner
    has no grasp, else (the attempt's record, the next scene (None: cleared), next_scene's info, success)."""
    from simgrasp.core.vocabulary import INVALID, REASONS, SUCCESS
    from simgrasp.evaluate.ap import SceneGeometry
    from simgrasp.evaluate.config import APConfig
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.trials import run_trials

    obs = observe(cur, library, config)
    grasps = plan_view(planner, obs, SceneTruth(cur, library), collision_filter).grasps
    if len(grasps) == 0:
        return None
    names = [o.name for o in cur.objects]
    before = spec_poses(cur)
    best = grasps[[int(np.argmax(grasps.score))]]
    target = int(SceneGeometry(cur, library, APConfig(collision="none")).assign(best.translation)[0])
    res = run_trials(TrialModel(cur, library, tc), best, np.array([target]))
    end = res.final_pose
    reason = REASONS[int(res.reason[0])]
    lifted = int(res.lifted_object[0])
    ok = bool(res.outcome[0] == SUCCESS) or (reason == "wrong_object" and lifted >= 0)
    gone = target if res.outcome[0] == SUCCESS else (lifted if ok else -1)
    entry: dict[str, Any] = {
        "attempt": attempt, "scene_seed": int(cur.seed), "objects": names, "poses": before.tolist(),
        "score": float(best.score[0]), "target": names[target], "reason": reason, "success": ok,
        "removed": names[gone] if gone >= 0 else None, "fell_off": [], "left_workspace": [],
    }
    nxt: SceneSpec | None
    info: dict[str, Any]
    if res.outcome[0] == INVALID or not np.all(np.isfinite(end[0])):
        nxt, info = cur, {"fell_off": [], "left_workspace": [], "settle": None}  # nothing to continue from
        entry["scene_kept"] = True
    else:
        nxt, info = next_scene(cur, end[0], gone, library, scfg)
    entry["fell_off"] = [names[i] for i in info["fell_off"]]
    entry["left_workspace"] = [names[i] for i in info["left_workspace"]]
    entry["settle"] = info["settle"]
    if nxt is not None and nxt is not cur:
        stay = [i for i in range(len(names)) if i != gone and i not in info["fell_off"]
                and i not in info["left_workspace"]]
        entry["moved_m"] = float(np.max(np.linalg.norm(spec_poses(nxt)[:, :3] - before[stay, :3], axis=1)))
    return entry, nxt, info, ok


def run_round(planner: Planner, library: Library, config: ClutterConfig, physics: PhysicsEvalConfig,
              round_seed: int, round_index: int, spec: SceneSpec | None = None,
              progress: Callable[[str], None] | None = None,
              collision_filter: CollisionFilterConfig | None = None) -> dict[str, Any]:
    """One clutter-removal round; `spec` (settled) overrides sampling a scene (tests, replays);
    `collision_filter` defaults to `CollisionFilterConfig()` (graspnet-baseline's check, on)."""
    from simgrasp.scenes.config import SceneConfig
    from simgrasp.scenes.settle import make_scene

    t0 = time.perf_counter()
    scfg = SceneConfig(family=config.family, split=config.split, n_objects=(config.n_objects, config.n_objects))
    record: dict[str, Any] = {"round": round_index, "seed": int(round_seed), "attempts": []}
    if spec is None:
        made = make_scene(scfg, library, round_index, int(round_seed))
        if made.spec is None:
            record.update({"status": "scene_failed", "n_objects": 0, "removed": 0, "successes": 0, "n_attempts": 0,
                           "fell_off": 0, "left_workspace": 0, "remaining": 0})
            return record
        spec = made.spec
    n_objects = len(spec.objects)
    record["n_objects"] = n_objects
    record["objects"] = [o.name for o in spec.objects]
    tc = physics.trial_config()
    removed, successes, fails_in_row, n_fell, n_left = 0, 0, 0, 0, 0
    stop = "max_attempts"
    cur: SceneSpec = spec
    remaining = n_objects
    for attempt in range(config.n_objects * config.max_attempts_factor):
        done = _attempt(planner, cur, library, config, tc, scfg, attempt, collision_filter)
        if done is None:
            stop = "no_grasp"
            break
        entry, nxt, info, ok = done
        record["attempts"].append(entry)
        if progress:
            progress(f"round {round_index} attempt {attempt}: {entry['reason']}"
                     + (f", {len(entry['fell_off']) + len(entry['left_workspace'])} knocked out" if
                        entry["fell_off"] or entry["left_workspace"] else ""))
        n_fell += len(info["fell_off"])
        n_left += len(info["left_workspace"])
        if ok:
            successes += 1
            removed += 1
            fails_in_row = 0
        else:
            fails_in_row += 1
        if nxt is None:
            stop, remaining = "clear", 0
            break
        cur, remaining = nxt, len(nxt.objects)
        if not ok and fails_in_row >= config.max_consecutive_failures:
            stop = "consecutive_failures"
            break
    record.update({"status": stop, "n_attempts": len(record["attempts"]), "successes": successes, "removed": removed,
                   "fell_off": n_fell, "left_workspace": n_left, "remaining": remaining,
                   "wall_s": time.perf_counter() - t0})
    return record


def clutter_removal(planner: Planner, library: Library, config: ClutterConfig, physics: PhysicsEvalConfig,
                    progress: Callable[[str], None] | None = None,
                    collision_filter: CollisionFilterConfig | None = None) -> dict[str, Any]:
    """Every round of every seed; GSR / DR per seed and their mean and spread over seeds (the sample
    standard deviation; NaN, "undefined", with a single seed)."""
    per_seed = []
    for s in config.seeds:
        rounds = [run_round(planner, library, config, physics, derive_seed(int(s), r), r, progress=progress,
                            collision_filter=collision_filter)
                  for r in range(config.rounds)]
        att = sum(r["n_attempts"] for r in rounds)
        suc = sum(r["successes"] for r in rounds)
        objs = sum(r["n_objects"] for r in rounds)
        rem = sum(r["removed"] for r in rounds)
        per_seed.append({"seed": int(s), "rounds": rounds,
                         "GSR": 100.0 * suc / att if att else 0.0, "DR": 100.0 * rem / objs if objs else 0.0,
                         "attempts": att, "successes": suc, "objects": objs, "removed": rem,
                         "fell_off": sum(r["fell_off"] for r in rounds),
                         "left_workspace": sum(r["left_workspace"] for r in rounds)})
    gsr = np.array([p["GSR"] for p in per_seed])
    dr = np.array([p["DR"] for p in per_seed])
    return {
        "per_seed": per_seed,
        "GSR": float(gsr.mean()), "GSR_std": float(gsr.std(ddof=1)) if len(gsr) > 1 else float("nan"),
        "DR": float(dr.mean()), "DR_std": float(dr.std(ddof=1)) if len(dr) > 1 else float("nan"),
        "seeds": len(per_seed),
        "note": ("each attempt continues from the executed trial's physical end state (a failed grasp disturbs "
                 "the pile), re-settled without the gripper and with end velocities dropped; objects knocked off "
                 "the table or out of the workspace are removed and counted apart (fell_off, left_workspace), "
                 "not as removed; an invalid trial leaves the scene as it was"),
    }
