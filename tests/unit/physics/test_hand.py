"""The hand follows its command, and a held box slips where the rigid model says (2 mu F >= m max|a - g|).

max|a - g| is what the protocol commands for the box centre (rigidly attached to the hand): 13.4 m/s^2
for the default lift and shake (`scripts/bench_hand.py` measures the full table of docs/benchmarks.md).
"""

import dataclasses

import numpy as np
import pytest
from physics_scenes import box_record, library, scene, topdown

from simgrasp.gripper.dynamics import GripperDynamics
from simgrasp.physics.config import TrialConfig
from simgrasp.physics.model import TrialModel
from simgrasp.physics.protocol import commanded_tip_trajectory, segment_steps, trial_poses
from simgrasp.physics.trajectory import trial_trajectory
from simgrasp.physics.trials import run_trials

UP = (1.0, 0.0, 0.0, 0.0)
G = np.array([0.0, 0.0, -9.81])
DEPTH = 0.02


def _model(mass: float, force: float) -> tuple[TrialModel, object]:
    lib = library(box_record("box", (0.05, 0.05, 0.05), mass))
    cfg = dataclasses.replace(TrialConfig(), dynamics=dataclasses.replace(GripperDynamics(), grip_force=force))
    return (TrialModel(scene([("box", (0.0, 0.0, 0.025), UP, 0.5, mass)]), lib, cfg),
            topdown([[0, 0, 0.025]], 0.05, depth=DEPTH))


def _accel(p: np.ndarray, dt: float) -> np.ndarray:
    return (p[2:] - 2 * p[1:-1] + p[:-2]) / dt**2


def _commanded_box_accel(cfg: TrialConfig, g) -> np.ndarray:
    p, R = commanded_tip_trajectory(trial_poses(g, cfg), cfg)
    return _accel(p[0] + R[0] @ np.array([-DEPTH, 0.0, 0.0]), cfg.timestep)


def test_protocol_commands_max_a_minus_g_of_13_4():
    tm, g = _model(0.2, 20.0)
    a = _commanded_box_accel(tm.config, g)
    assert np.linalg.norm(a - G, axis=1).max() == pytest.approx(13.4, abs=0.05)


def test_held_box_follows_the_command():
    """A 1 kg box: the hand stays within 2 mm of its command and the box's peak acceleration is within
    20% of the commanded peak (the compliant weld it replaces gave 8-9 m/s^2 for a commanded 3.5)."""
    tm, g = _model(1.0, 20.0)
    tr = trial_trajectory(tm, g, friction=1.0)
    assert tr.reason == "success"
    cfg = tm.config
    n = segment_steps(cfg)
    start = n["approach"] + n["close"]
    poses = trial_poses(g, cfg)
    p_cmd, _ = commanded_tip_trajectory(poses, cfg)
    p_hand, _ = poses.hand_pose(tm.arm_q(tr.states[1:])[None])
    assert np.linalg.norm(p_hand[0] - p_cmd[0], axis=1)[start:].max() < 0.002
    a_box = _accel(tm.object_pose(tr.states)[:, 0, :3], cfg.timestep)[start:]
    a_cmd = _commanded_box_accel(cfg, g)[start - 1 :]
    assert np.linalg.norm(a_box, axis=1).max() <= 1.2 * np.linalg.norm(a_cmd, axis=1).max()


@pytest.mark.parametrize("mass,force", [(0.5, 20.0), (2.0, 40.0)])
def test_box_holds_above_the_rigid_boundary_and_slips_below_it(mass, force):
    tm, g = _model(mass, force)
    mu_star = mass * 13.4 / (2 * force)
    r = run_trials(tm, g[[0, 0]], None, np.array([1.2 * mu_star, 0.7 * mu_star]))
    assert r.reason_names[0] == "success"
    assert r.reason_names[1] in ("slipped", "dropped")


def test_success_is_monotone_in_mu():
    """A 0.02 sweep across the boundary of a 1 kg box at 20 N (mu* = 0.335): failures, then successes."""
    tm, g = _model(1.0, 20.0)
    mus = np.round(np.arange(0.24, 0.40, 0.02), 2)
    ok = run_trials(tm, g[np.zeros(len(mus), dtype=int)], None, mus).success
    first = int(np.argmax(ok))
    assert 0 < first < len(mus) - 1 and ok[first:].all() and not ok[:first].any()
    assert 0.85 * 0.335 <= mus[first] <= 1.05 * 0.335
