"""The grasp-trial engine: `run_trials(model, grasps, ...)`, the one entry point that executes grasps.

`run_trials(model, grasps, targets, frictions)` takes a `TrialModel` (which holds the scene, the
library and the `TrialConfig` it was compiled with, so nothing can disagree with it) and returns one
`TrialResults` (struct of arrays, including every object's final pose). Every trial follows
`simgrasp.physics.protocol`: the checks before simulation (`simgrasp.physics.checks`: gripper inside
the table, pre-grasp collision, both the one collision rule of `simgrasp.gripper.collision`), then four
segments (approach, close, lift, shake + hold), each one
rollout call (`simgrasp.physics.backend`) over the live trials of a batch. The rules that decide an
outcome at each boundary are `simgrasp.physics.classify`; every reason is documented in
docs/dataset-format.md.

Decisions: a trial is decided at the first boundary whose rule decides it, with and without early exit,
and its diagnostics are read at that boundary; `early_exit` only stops simulating decided trials (so it
changes `steps` and `final_pose`, nothing else). A numerical failure (non-finite state, a MuJoCo
warning, a solver reset, a dof faster than `max_speed`, the hand more than `max_hand_error` from its
command) before the decision makes the trial `invalid`, never a success; after it, it ends the
simulation of an already decided trial.

Determinism: a trial's result depends only on its inputs. Each segment starts from the previous
segment's final state with reset data (all bodies awake, no warnings; with `sleep_carry`, the objects
that slept at the end of the trial's previous segment asleep) and a zero warm start, so batched,
threaded and one-by-one runs give bit-identical results (tested).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.core.transforms import rotation_angle
from simgrasp.core.vocabulary import FAIL, R_INVALID, R_PREGRASP, R_TABLE, outcome_of
from simgrasp.physics import classify
from simgrasp.physics.backend import Runner
from simgrasp.physics.checks import pregrasp_qpos, rule_checks, table_depth, target_between_fingers
from simgrasp.physics.config import TrialConfig
from simgrasp.physics.crop import crop_sets, post_close_disabled
from simgrasp.physics.model import TrialModel
from simgrasp.physics.protocol import (
    SEGMENTS,
    TrialPoses,
    segment_controls,
    segment_end_command,
    segment_steps,
    trial_poses,
)
from simgrasp.physics.results import (
    CAUSE_HAND,
    CAUSE_NONFINITE,
    CAUSE_SPEED,
    CAUSE_TIME,
    CAUSE_WARNING,
    TrialResults,
)

# A hook that sees every simulated segment: (batch trial indices, segment, states (n, nstep, nstate)).
Recorder = Callable[[np.ndarray, str, np.ndarray], None]


def run_trials(
    model: TrialModel,
    grasps: GraspSet,
    targets: np.ndarray | None = None,
    frictions: np.ndarray | float | None = None,
    *,
    seeds: np.ndarray | None = None,
    backend: str = "rollout",
) -> TrialResults:
    """Run one trial per grasp in `model`'s scene with `model.config`; outcomes and diagnostics as arrays.

    `targets` (N,) default to the grasps' object ids; `frictions` (N,) or a scalar is the pad-object mu
    per trial (default: each target's friction in the scene). `backend="loop"` steps each trial in a
    plain Python loop (the reference implementation; same results). `seeds` are stored with the results
    (robustness trials). `final_pose` holds every object's pose in the trial's last simulated state:
    the end of the trial, or with early exit the boundary where it was decided (the gripper still in
    place); a trial that never simulated leaves the scene's rest poses; an invalid one may hold NaN.
    """
    return _run(model, grasps, targets, frictions, seeds, backend, None)


def _checked_inputs(tm: TrialModel, grasps: GraspSet, targets, frictions) -> tuple[np.ndarray, np.ndarray]:
    N = len(grasps)
    t = grasps.object_id if targets is None else np.asarray(targets, dtype=np.int64)
    if t.shape != (N,):
        raise InputError(f"targets have shape {t.shape}, expected ({N},)")
    bad = (t < 0) | (t >= tm.n_objects)
    if np.any(bad):
        raise InputError(
            f"grasps {np.nonzero(bad)[0][:10].tolist()} target object ids {t[bad][:10].tolist()} not in "
            f"scene {tm.scene.scene_id} (objects 0..{tm.n_objects - 1}); pass --target or fix column 16"
        )
    if frictions is None:
        mus = np.array([tm.scene.objects[i].friction for i in t], dtype=np.float64)
    else:
        mus = np.broadcast_to(np.asarray(frictions, dtype=np.float64), (N,)).copy()
    if np.any(~np.isfinite(mus)) or np.any(mus <= 0):
        raise InputError("frictions must be positive finite numbers")
    return t, mus


def _run(tm: TrialModel, grasps: GraspSet, targets, frictions, seeds, backend: str,
         record: Recorder | None) -> TrialResults:
    if not isinstance(tm, TrialModel):
        raise InputError(f"run_trials takes a TrialModel (TrialModel(scene, library, config)), got {type(tm).__name__}")
    config = tm.config
    targets, mus = _checked_inputs(tm, grasps, targets, frictions)
    N = len(grasps)
    res = TrialResults.empty(N, tm.rest_poses())
    res.target[:], res.friction[:] = targets, mus
    if seeds is not None:
        res.seed[:] = np.asarray(seeds, dtype=np.int64)
    if N == 0:
        return res
    poses = trial_poses(grasps, config)
    width = config.geometry.clip_width(grasps.width)
    res.table_depth[:] = table_depth(config.geometry, poses, tuple(0.5 * np.asarray(tm.scene.table.size_xy)), width)
    in_table, pre = rule_checks(tm, grasps)
    qpos0 = pregrasp_qpos(tm, poses)
    res.reason[in_table], res.reason[pre] = R_TABLE, R_PREGRASP
    res.outcome[in_table | pre] = FAIL
    live = np.nonzero(~in_table & ~pre)[0]
    if live.size == 0:
        return res

    need_sets = config.crop or config.sleep_carry or (config.sleep and config.sleep_awake == "reached")
    sets = crop_sets(tm, poses[live], targets[live], config) if need_sets else None
    disabled = [s.disabled if config.crop else frozenset() for s in sets] if sets else [frozenset()] * live.size
    awake = _awake_sets(config, sets, targets[live])
    models = [tm.variant(mus[k], disabled[j], awake[j]) for j, k in enumerate(live)]
    asleep0 = None
    if config.sleep_carry:
        # Objects the gripper or the carried target can reach start awake, as in the reference.
        resting = tm.resting_objects(config.sleep_settle_steps)
        asleep0 = np.stack([resting & ~np.isin(np.arange(tm.n_objects), list(s.reached)) for s in sets])  # type: ignore[union-attr]  # crop sets exist when crops are on (this branch)
    states0 = np.empty((live.size, tm.layout.size))
    d = mujoco.MjData(tm.model)
    for j, k in enumerate(live):
        mujoco.mj_resetData(tm.model, d)
        d.qpos[:] = qpos0[k]
        states0[j] = tm.full_state(d)

    runner = Runner(tm, backend)
    try:
        B = config.batch_size
        for start in range(0, live.size, B):
            sl = slice(start, min(start + B, live.size))
            batch = _Batch(tm, poses[live[sl]], targets[live[sl]], models[sl], disabled[sl], awake[sl], states0[sl],
                           None if asleep0 is None else asleep0[sl])
            batch.simulate(runner, record)
            batch.write(res, live[sl])
    finally:
        runner.close()
    return res


def _awake_sets(config: TrialConfig, sets, targets: np.ndarray) -> list[frozenset]:
    """Per trial, the objects that never sleep (`TrialConfig.sleep_awake`)."""
    if not config.sleep or config.sleep_awake == "none":
        return [frozenset()] * len(targets)
    if config.sleep_awake == "target":
        return [frozenset({int(t)}) for t in targets]
    return [s.reached for s in sets]


class _Batch:
    """The trials of one batch, simulated segment by segment; decisions and diagnostics as arrays."""

    def __init__(self, tm: TrialModel, poses: TrialPoses, targets: np.ndarray, models: list, disabled: list,
                 awake: list, state0: np.ndarray, asleep0: np.ndarray | None):
        n = len(poses)
        self.tm, self.cfg, self.poses, self.targets = tm, tm.config, poses, targets
        self.models, self.disabled, self.awake = list(models), list(disabled), list(awake)
        self.state = state0.copy()
        self.final_state = state0.copy()
        self.asleep = None if asleep0 is None else asleep0.copy()
        self.alive = np.ones(n, dtype=bool)
        self.reason = np.full(n, classify.UNDECIDED, dtype=np.int8)
        self.decided_at = np.full(n, -1, dtype=np.int8)
        self.blocked = np.zeros(n, dtype=bool)
        self.causes = np.zeros(n, dtype=np.int8)
        self.nsteps = np.zeros(n, dtype=np.int64)
        self.t_expected = np.zeros(n)
        nsens = tm.model.nsensordata
        self.close_state, self.close_sens = np.full_like(self.state, np.nan), np.zeros((n, nsens))
        self.dec_state, self.dec_sens = np.full_like(self.state, np.nan), np.zeros((n, nsens))
        self.approach_err = np.full(n, np.nan)
        self.z0 = tm.initial_qpos()[tm.obj_qpos + 2]  # (n_objects,) rest heights

    def _decide(self, rows: np.ndarray, reasons: np.ndarray, si: int, end: np.ndarray, sens: np.ndarray) -> None:
        """Record the decision of trials `rows` (batch indices; `end`/`sens` aligned with them)."""
        reasons = np.broadcast_to(np.asarray(reasons, dtype=np.int8), rows.shape)
        new = reasons != classify.UNDECIDED
        r = rows[new]
        self.reason[r], self.decided_at[r] = reasons[new], si
        self.dec_state[r], self.dec_sens[r] = end[new], sens[new]

    def _validity(self, run: np.ndarray, seg: str, st: np.ndarray, warned: np.ndarray) -> np.ndarray:
        """CAUSE_* bits of each trial of `run` over every step of the segment."""
        tm, cfg, L = self.tm, self.cfg, self.tm.layout
        finite = np.isfinite(st).all(axis=(1, 2))
        qv = np.abs(np.nan_to_num(st[:, :, L.qvel : L.qvel + tm.model.nv], nan=np.inf)).max(axis=(1, 2))
        times = st[:, :, L.time]
        dt = cfg.timestep
        reset = (np.abs(times[:, -1] - self.t_expected[run]) > 0.5 * dt) | np.any(np.diff(times, axis=1) <= 0, axis=1)
        cmd = segment_end_command(self.poses[run], cfg, seg)
        herr = np.linalg.norm(tm.arm_q(st[:, -1])[:, :3] - cmd[:, :3], axis=1)
        return (~finite * CAUSE_NONFINITE | warned * CAUSE_WARNING | reset * CAUSE_TIME
                | (qv > cfg.max_speed) * CAUSE_SPEED | ~(herr <= cfg.max_hand_error) * CAUSE_HAND).astype(np.int8)

    def _rise(self, s: np.ndarray) -> np.ndarray:
        """(n, n_objects) height each object rose above its rest pose."""
        return s[:, self.tm.layout.qpos + self.tm.obj_qpos + 2] - self.z0[None, :]

    def _lift_observations(self, rows: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rise = self._rise(s)
        t = self.targets[rows]
        lifted = rise >= self.cfg.lifted_fraction * self.cfg.lift_height
        lifted[np.arange(rows.size), t] = False
        return rise[np.arange(rows.size), t], np.asarray(lifted.any(axis=1))

    def rel_pose(self, rows: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Target pose in the hand frame at states `s` of trials `rows`: (n, 3), (n, 3, 3)."""
        from simgrasp.core.transforms import quat_to_mat

        with np.errstate(invalid="ignore", divide="ignore"):  # invalid trials may carry NaN states
            hp, hR = self.poses[rows].hand_pose(self.tm.arm_q(s))
            pose = self.tm.object_pose(s)[np.arange(rows.size), self.targets[rows]]
            oR = quat_to_mat(pose[:, 3:7])
        hRt = np.swapaxes(hR, -1, -2)
        return np.einsum("nij,nj->ni", hRt, pose[:, :3] - hp), hRt @ oR

    def _slip(self, rows: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p_c, R_c = self.rel_pose(rows, self.close_state[rows])
        p_e, R_e = self.rel_pose(rows, s)
        return np.linalg.norm(p_e - p_c, axis=1), rotation_angle(np.swapaxes(R_c, -1, -2) @ R_e)

    def _boundary(self, si: int, seg: str, run: np.ndarray, end: np.ndarray, sens: np.ndarray) -> None:
        """Apply the boundary rule of segment `seg` to the undecided trials of `run`."""
        tm = self.tm
        open_ = self.reason[run] == classify.UNDECIDED
        rows, e, sd = run[open_], end[open_], sens[open_]
        if seg == "approach":
            err = np.linalg.norm(tm.arm_q(e)[:, :3], axis=1)
            self.approach_err[rows] = err
            blocked = ~(err <= self.cfg.approach_tolerance)
            between = np.ones(rows.size, dtype=bool)
            if np.any(blocked):
                b = rows[blocked]
                between[blocked] = target_between_fingers(tm, self.poses[b], e[blocked], self.targets[b])
            reasons, self.blocked[rows] = classify.after_approach(err, between, self.cfg)
        elif seg == "close":
            touching = (sd[:, tm.sens_left] + sd[:, tm.sens_right]).sum(axis=1) > 0
            q = tm.layout.qpos + tm.finger_qpos
            reasons = classify.after_close(touching, e[:, q[0]] + e[:, q[1]], self.blocked[rows])
        elif seg == "lift":
            rise, other = self._lift_observations(rows, e)
            reasons = classify.after_lift(rise, other, self.blocked[rows], self.cfg)
        else:
            rise, other = self._lift_observations(rows, e)
            slip_d, slip_a = self._slip(rows, e)
            reasons = classify.at_end(rise, other, slip_d, slip_a, self.cfg)
        self._decide(rows, reasons, si, e, sd)

    def simulate(self, runner: Runner, record: Recorder | None) -> None:
        tm, cfg = self.tm, self.cfg
        steps = segment_steps(cfg)
        for si, seg in enumerate(SEGMENTS):
            run = np.nonzero(self.alive)[0]
            if run.size == 0:
                break
            ctrl = segment_controls(self.poses[run], cfg, seg)
            near = cfg.after_close_margin if (seg == "close" and cfg.crop_after_close) else 0.0
            st, sd, warned, asleep_end, touch = runner.run(
                [self.models[j] for j in run], self.state[run], ctrl, None if self.asleep is None else self.asleep[run],
                near, self.targets[run])
            if record is not None:
                record(run, seg, st)
            if self.asleep is not None:
                self.asleep[run] = asleep_end
            self.nsteps[run] += steps[seg]
            self.t_expected[run] += steps[seg] * cfg.timestep
            cause = self._validity(run, seg, st, warned)
            end, sens = st[:, -1], sd[:, -1]
            self.state[run] = self.final_state[run] = end
            open_ = self.reason[run] == classify.UNDECIDED
            self.causes[run[open_]] |= cause[open_]
            bad = (cause != 0) & open_
            self._decide(run[bad], R_INVALID, si, end[bad], sens[bad])  # type: ignore[arg-type]  # a reason code broadcast over the rows
            if seg == "close":
                self.close_state[run], self.close_sens[run] = end, sens
                if cfg.crop_after_close:
                    # Each trial has its own slot: swapping its variant affects only its later segments.
                    for j, k in enumerate(run):
                        self.disabled[k] = post_close_disabled(tm, touch[j], int(self.targets[k]), self.disabled[k])
                        mu = float(self.models[k].geom_friction[tm.pad_geoms[0], 0])
                        self.models[k] = tm.variant(mu, self.disabled[k], self.awake[k] - self.disabled[k])
            self._boundary(si, seg, run, end, sens)
            self.alive[run[cause != 0]] = False  # a failed state cannot be continued
            if cfg.early_exit:
                self.alive[run[self.reason[run] != classify.UNDECIDED]] = False

    def write(self, res: TrialResults, idx: np.ndarray) -> None:
        """Write the batch's results into rows `idx` of `res` (diagnostics at each trial's decision)."""
        tm, L = self.tm, self.tm.layout
        n = len(self.poses)
        rows = np.arange(n)
        closed = self.decided_at >= 1  # slip, opening and grip contacts exist once closing has ended
        s = self.dec_state
        slip_d, slip_a = self._slip(rows, s)
        rise = self._rise(s)
        lifted = rise >= self.cfg.lifted_fraction * self.cfg.lift_height
        t_lift = lifted[rows, self.targets]
        other = np.where(lifted, rise, -np.inf)
        other[rows, self.targets] = -np.inf
        q = L.qpos + tm.finger_qpos
        cs = self.close_sens
        res.reason[idx] = self.reason
        res.outcome[idx] = outcome_of(self.reason)
        res.lifted_height[idx] = rise[rows, self.targets]
        res.slip_distance[idx] = np.where(closed, slip_d, np.nan)
        res.slip_angle[idx] = np.where(closed, slip_a, np.nan)
        res.lifted_object[idx] = np.where(t_lift, self.targets,
                                          np.where(np.isfinite(other.max(axis=1)), other.argmax(axis=1), -1))
        res.n_lifted[idx] = lifted.sum(axis=1)
        res.contacts_left[idx] = np.where(closed, cs[rows, tm.sens_left[self.targets]], 0).astype(np.int64)
        res.contacts_right[idx] = np.where(closed, cs[rows, tm.sens_right[self.targets]], 0).astype(np.int64)
        others = cs[:, tm.sens_hand].sum(axis=1) - cs[rows, tm.sens_hand[self.targets]]
        res.contacts_other[idx] = np.where(closed, others, 0).astype(np.int64)
        table = cs[:, tm.sens_table] if tm.sens_table >= 0 else np.zeros(n)
        res.contacts_table[idx] = np.where(closed, table, 0).astype(np.int64)
        res.contacts_end[idx] = self.dec_sens[rows, tm.sens_hand[self.targets]].astype(np.int64)
        res.approach_error[idx] = self.approach_err
        res.opening[idx] = np.where(closed, self.close_state[:, q[0]] + self.close_state[:, q[1]], np.nan)
        res.steps[idx] = self.nsteps
        res.decided_at[idx] = self.decided_at
        res.invalid_cause[idx] = self.causes
        res.final_pose[idx] = _normalised_poses(tm.object_pose(self.final_state))


def _normalised_poses(poses: np.ndarray) -> np.ndarray:
    """(..., 7) pos + quat wxyz with the quaternions normalised and w >= 0 (as `scenes.build.object_poses`)."""
    out = np.array(poses, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):  # invalid trials may carry NaN states
        q = out[..., 3:7] / np.linalg.norm(out[..., 3:7], axis=-1, keepdims=True)
    out[..., 3:7] = np.where(q[..., :1] < 0, -q, q)
    return out
