"""Every state of one trial exactly as `run_trials` runs it (same model, config and levers), for pictures.

`trial_trajectory(model, grasp)` runs the grasp through the engine with a recorder on the segment
runner, so the states are the ones its result was decided on: with early exit the trajectory ends
where the trial was decided, with the crop levers disabled objects stand still, and a trial decided
before any simulation (gripper in the table, pre-grasp collision) is its single initial state.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.core.vocabulary import REASONS
from simgrasp.physics.checks import pregrasp_qpos
from simgrasp.physics.model import TrialModel
from simgrasp.physics.protocol import SEGMENTS, trial_poses
from simgrasp.physics.results import TrialResults
from simgrasp.physics.trials import _run


@dataclass(frozen=True, eq=False)
class TrialTrajectory:
    """One trial's result and its states (T, nstate full physics), the first at the pre-grasp."""

    result: TrialResults  # length 1
    states: np.ndarray  # (T, nstate)
    segment: np.ndarray  # (T,) int8: -1 the initial state, else the segment index of each state
    base_pos: np.ndarray  # (3,) where the gripper's base (mocap) stands: the grasp's tip frame
    base_quat: np.ndarray  # (4,) wxyz

    @property
    def reason(self) -> str:
        return REASONS[int(self.result.reason[0])]

    def apply(self, tm: TrialModel, data: mujoco.MjData, k: int) -> None:
        """Set `data` to state k (with the base in place) and run forward kinematics (for rendering)."""
        mujoco.mj_setState(tm.model, data, self.states[k], mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        tm.set_base(data, self.base_pos, self.base_quat)
        mujoco.mj_forward(tm.model, data)


def trial_trajectory(model: TrialModel, grasp: GraspSet, target: int | None = None,
                     friction: float | None = None, backend: str = "rollout") -> TrialTrajectory:
    """Run one grasp with `model`'s config and keep every state it simulated."""
    if len(grasp) != 1:
        raise InputError(f"trial_trajectory takes exactly one grasp, got {len(grasp)}")
    chunks: list[np.ndarray] = []
    segs: list[np.ndarray] = []
    def record(_rows: np.ndarray, seg: str, states: np.ndarray) -> None:
        chunks.append(states[0])
        segs.append(np.full(states.shape[1], SEGMENTS.index(seg), dtype=np.int8))

    targets = None if target is None else np.array([int(target)])
    res = _run(model, grasp, targets, friction, None, backend, record)
    poses = trial_poses(grasp, model.config)
    d = mujoco.MjData(model.model)
    d.qpos[:] = pregrasp_qpos(model, poses)[0]
    s0 = model.full_state(d)
    states = np.concatenate([s0[None]] + chunks)
    segment = np.concatenate([np.array([-1], dtype=np.int8)] + segs)
    return TrialTrajectory(res, states, segment, poses.p_grasp[0].copy(), poses.quat[0].copy())


def picture_frames(traj: TrialTrajectory, n_strip: int | None = 8, every_s: float | None = None,
                   timestep: float = 0.002) -> tuple[np.ndarray, list[str]]:
    """(state indices, captions) of a trial's pictures: `n_strip` evenly spaced states, or one every
    `every_s` seconds (video). A trial decided before simulating is its one initial state, captioned
    with its reason; otherwise each frame names its segment and the last one the outcome."""
    T = len(traj.states)
    if T == 1:
        return np.zeros(1, dtype=np.int64), [f"not simulated: {traj.reason}"]
    if every_s is not None:
        idx = np.arange(0, T, max(1, round(every_s / timestep)))
    else:
        idx = np.linspace(0, T - 1, int(n_strip or 8)).round().astype(np.int64)
    if idx[-1] != T - 1:
        idx = np.append(idx, T - 1)
    names = ["pre-grasp"] + list(SEGMENTS)
    caps = [names[int(traj.segment[k]) + 1] for k in idx]
    caps[-1] = f"{caps[-1]}: {traj.reason}"
    return idx, caps


def trial_pictures(model: TrialModel, grasp: GraspSet, target: int | None = None, friction: float | None = None,
                   *, strip=None, video=None, fps: int = 30) -> list:
    """Run one grasp as `run_trials` would and draw it: a PNG strip (`strip`) and/or an mp4 (`video`).

    Returns the paths written. The camera looks at the grasp point from the side; frames are captioned
    with the segment and, on the last one, the trial's reason."""
    from simgrasp.sensing.pictures import render_trial_frames, write_strip, write_video

    traj = trial_trajectory(model, grasp, target, friction)
    lookat = grasp.translation[0] + np.array([0.0, 0.0, 0.07])
    apply = lambda data, k: traj.apply(model, data, k)
    out = []
    if strip is not None:
        idx, caps = picture_frames(traj, n_strip=8)
        out.append(write_strip(strip, render_trial_frames(model.model, apply, idx, lookat, caps)))
    if video is not None:
        idx, caps = picture_frames(traj, n_strip=None, every_s=1.0 / fps, timestep=model.config.timestep)
        out.append(write_video(video, render_trial_frames(model.model, apply, idx, lookat, caps), fps=fps))
    return out
