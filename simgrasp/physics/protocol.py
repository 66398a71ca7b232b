"""The open-loop trial protocol: gripper poses of each grasp and the per-step control sequences.

A trial is a fixed sequence of commands, so the whole trial is known before it runs and many trials
batch in `mujoco.rollout`. The gripper's base (a mocap body, `simgrasp.gripper.mjcf`) sits at the
grasp's tip frame for the whole trial; the hand moves on four arm joints whose values are its
displacement from the grasp pose in the grasp frame (slides x, y, z; hinge `pitch` about y). Each
arm joint gets a position and a velocity command (the analytic derivative of the position command),
so the servos track a moving command without lag.

The protocol is cut into segments at the points where an outcome can be decided (after approach, after
closing, after lifting, end); each segment is one rollout call that starts from the previous segment's
final state with a zero solver warm start, in the reference as with every lever, so stopping a decided
trial at a boundary never changes another trial.

Control vector per step (mjSTATE_CTRL | MOCAP_POS | MOCAP_QUAT, in that order), NCONTROL = 17:
`[left finger, right finger, arm x, y, z, pitch targets, arm x, y, z, pitch velocities,
base x, y, z, base qw, qx, qy, qz]`.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from simgrasp.core.grasp import GraspSet
from simgrasp.core.transforms import mat_to_quat
from simgrasp.physics.config import TrialConfig

CONTROL_SPEC = (
    mujoco.mjtState.mjSTATE_CTRL.value
    | mujoco.mjtState.mjSTATE_MOCAP_POS.value
    | mujoco.mjtState.mjSTATE_MOCAP_QUAT.value
)
NCONTROL = 17
SEGMENTS = ("approach", "close", "lift", "shake_hold")
_ARM_POS = slice(2, 6)
_ARM_VEL = slice(6, 10)
_BASE = slice(10, 17)


@dataclass(frozen=True)
class TrialPoses:
    """Per-grasp poses of the tip frame (fingertips' midpoint); arrays over grasps.

    The base of the arm sits at (`p_grasp`, `R`); arm joint values are displacements in that frame.
    """

    p_grasp: np.ndarray  # (N, 3) world tip position at the grasp
    R: np.ndarray  # (N, 3, 3) world-from-tip rotation (= the grasp rotation)
    quat: np.ndarray  # (N, 4) wxyz of R
    open_half: np.ndarray  # (N,) commanded half-opening while open
    pregrasp: float  # m, the pre-grasp's distance back along the approach (x) axis

    def __len__(self) -> int:
        return int(self.p_grasp.shape[0])

    def __getitem__(self, idx) -> TrialPoses:
        return TrialPoses(self.p_grasp[idx], self.R[idx], self.quat[idx], self.open_half[idx], self.pregrasp)

    @property
    def p_pre(self) -> np.ndarray:
        """(N, 3) world tip position at the pre-grasp."""
        return self.p_grasp - self.pregrasp * self.R[:, :, 0]

    def up(self) -> np.ndarray:
        """(N, 3) the world's vertical (+z) in each grasp frame (lift and shake direction of the arm)."""
        return self.R[:, 2, :]

    def hand_pose(self, q_arm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World tip position (..., 3) and rotation (..., 3, 3) from arm joint values (..., 4).

        `q_arm` has the trials on its first axis, matching this set's grasps.
        """
        q = np.asarray(q_arm, dtype=np.float64)
        extra = q.ndim - 2
        R = self.R.reshape(self.R.shape[:1] + (1,) * extra + (3, 3))
        p = (self.p_grasp.reshape(self.p_grasp.shape[:1] + (1,) * extra + (3,))
             + np.einsum("...ij,...j->...i", R, q[..., :3]))
        c, s = np.cos(q[..., 3]), np.sin(q[..., 3])
        Ry = np.zeros(q.shape[:-1] + (3, 3))
        Ry[..., 0, 0], Ry[..., 0, 2], Ry[..., 1, 1], Ry[..., 2, 0], Ry[..., 2, 2] = c, s, 1.0, -s, c
        return p, R @ Ry


def trial_poses(grasps: GraspSet, config: TrialConfig) -> TrialPoses:
    """T_world_tip = T_world_grasp @ translate(depth along x); pre-grasp `pregrasp_offset` back along x."""
    R = np.asarray(grasps.rotation, dtype=np.float64)
    p_grasp = grasps.translation + grasps.depth[:, None] * R[:, :, 0]
    width = config.geometry.clip_width(grasps.width + config.open_margin)
    return TrialPoses(p_grasp, R, mat_to_quat(R), 0.5 * width, float(config.pregrasp_offset))


def segment_steps(config: TrialConfig) -> dict[str, int]:
    """Number of steps of each segment."""
    ph = config.active_phases
    dt = config.timestep
    n = lambda t: max(1, round(t / dt))
    shake = ph.shake_cycles / config.shake_frequency
    return {
        "approach": n(ph.approach) + n(ph.dwell),
        "close": n(ph.close),
        "lift": n(ph.lift),
        "shake_hold": n(shake) + n(ph.hold),
    }


def _min_jerk(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Min-jerk profile s(tau) at tau = k/n, k = 1..n, and ds/dtau."""
    tau = np.arange(1, n + 1) / n
    return tau**3 * (10 - 15 * tau + 6 * tau**2), 30 * tau**2 * (1 - tau) ** 2


def shake_profile(config: TrialConfig, n_shake: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(steps,) shake factor in [-1, 1] and its time derivative (1/s): a sine at shake_frequency under a
    Hann envelope, so the shake starts and ends at rest (no velocity jump in the command)."""
    dt = config.timestep
    t = np.arange(1, n_shake + 1) * dt
    T = n_shake * dt
    w, W = 2 * np.pi * config.shake_frequency, 2 * np.pi / T
    osc, dosc = np.zeros(steps), np.zeros(steps)
    env = 0.5 * (1 - np.cos(W * t))
    osc[:n_shake] = np.sin(w * t) * env
    dosc[:n_shake] = w * np.cos(w * t) * env + np.sin(w * t) * 0.5 * W * np.sin(W * t)
    return osc, dosc


def arm_commands(poses: TrialPoses, config: TrialConfig, segment: str) -> tuple[np.ndarray, np.ndarray]:
    """(N, nstep, 4) arm joint targets and (N, nstep, 4) their velocities for one segment."""
    ph = config.active_phases
    dt = config.timestep
    N = len(poses)
    steps = segment_steps(config)[segment]
    q = np.zeros((N, steps, 4))
    v = np.zeros((N, steps, 4))
    up = poses.up()  # (N, 3)
    h = config.lift_height
    if segment == "approach":
        na = max(1, round(ph.approach / dt))
        s, ds = np.ones(steps), np.zeros(steps)
        s[:na], ds[:na] = _min_jerk(na)
        ds[:na] /= na * dt
        q[:, :, 0] = -poses.pregrasp * (1.0 - s)[None, :]
        v[:, :, 0] = poses.pregrasp * ds[None, :]
    elif segment == "close":
        pass
    elif segment == "lift":
        s, ds = _min_jerk(steps)
        q[:, :, :3] = h * s[None, :, None] * up[:, None, :]
        v[:, :, :3] = h * (ds / (steps * dt))[None, :, None] * up[:, None, :]
    elif segment == "shake_hold":
        ns = max(1, round(ph.shake_cycles / config.shake_frequency / dt))
        osc, dosc = shake_profile(config, ns, steps)
        q[:, :, :3] = (h + config.shake_amplitude * osc)[None, :, None] * up[:, None, :]
        v[:, :, :3] = (config.shake_amplitude * dosc)[None, :, None] * up[:, None, :]
        # Rotation about the hand's own closing axis (y) through the fingertips' midpoint.
        q[:, :, 3] = config.shake_angle * osc[None, :]
        v[:, :, 3] = config.shake_angle * dosc[None, :]
    else:
        raise ValueError(f"unknown segment {segment!r}; use one of {SEGMENTS}")
    return q, v


def segment_controls(poses: TrialPoses, config: TrialConfig, segment: str) -> np.ndarray:
    """(N, nstep, NCONTROL) controls of one segment for every grasp."""
    q, v = arm_commands(poses, config, segment)
    N, steps = q.shape[:2]
    u = np.empty((N, steps, NCONTROL))
    u[:, :, 0:2] = (poses.open_half if segment == "approach"
                    else np.full(N, config.dynamics.close_target))[:, None, None]
    u[:, :, _ARM_POS] = q
    u[:, :, _ARM_VEL] = v
    u[:, :, _BASE] = np.concatenate([poses.p_grasp, poses.quat], axis=1)[:, None, :]
    return u


def segment_end_command(poses: TrialPoses, config: TrialConfig, segment: str) -> np.ndarray:
    """(N, 4) commanded arm joint values at the end of a segment (for tracking checks)."""
    q = np.zeros((len(poses), 4))
    if segment in ("lift", "shake_hold"):
        q[:, :3] = config.lift_height * poses.up()
    elif segment not in ("approach", "close"):
        raise ValueError(f"unknown segment {segment!r}; use one of {SEGMENTS}")
    return q


def commanded_tip_trajectory(poses: TrialPoses, config: TrialConfig) -> tuple[np.ndarray, np.ndarray]:
    """World tip positions (N, T, 3) and rotations (N, T, 3, 3) the whole protocol commands, step by step
    (for the hand-model benchmark: the acceleration the protocol asks of a held object)."""
    q = np.concatenate([arm_commands(poses, config, s)[0] for s in SEGMENTS], axis=1)
    return poses.hand_pose(q)
