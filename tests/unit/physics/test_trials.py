"""Grasp trials pinned to what a robot would see (docs/design.md §6), with hand-computable answers."""

import dataclasses
import inspect

import numpy as np
import pytest
from physics_scenes import box_record, library, scene, topdown

from simgrasp.core.errors import InputError
from simgrasp.core.vocabulary import FAIL, INVALID, SUCCESS
from simgrasp.gripper.collision import GRAZE
from simgrasp.gripper.dynamics import GripperDynamics
from simgrasp.physics.config import TrialConfig
from simgrasp.physics.model import TrialModel
from simgrasp.physics.score import physical_scores, robustness_trials
from simgrasp.physics.trials import run_trials

LIB = library(
    box_record("box5", (0.05, 0.05, 0.05), 0.2),
    box_record("plate", (0.05, 0.05, 0.01), 0.1),
    box_record("long", (0.05, 0.12, 0.05), 0.2),
    box_record("tall", (0.05, 0.05, 0.12), 0.3),
    box_record("heavy", (0.05, 0.05, 0.08), 1.5),
)
UP = (1.0, 0.0, 0.0, 0.0)
CFG = TrialConfig()


def _box_scene(name="box5", z=0.025, mass=0.2, friction=0.5):
    return scene([(name, (0.0, 0.0, z), UP, friction, mass)])


def _run(sc, grasps, cfg=CFG, **kw):
    return run_trials(TrialModel(sc, LIB, cfg), grasps, **kw)


def test_centred_grasp_across_5cm_box_succeeds():
    r = _run(_box_scene(), topdown([[0, 0, 0.025]], 0.05), frictions=0.5)
    assert r.reason_names == ["success"] and r.outcome[0] == SUCCESS
    assert r.lifted_object[0] == 0 and r.n_lifted[0] == 1
    assert r.lifted_height[0] > 0.9 * CFG.lift_height
    assert r.slip_distance[0] < 0.005 and r.slip_angle[0] < np.deg2rad(5)
    assert r.contacts_left[0] > 0 and r.contacts_right[0] > 0
    assert abs(r.opening[0] - 0.05) < 0.003  # fingers stopped on the box faces
    assert r.approach_error[0] < 1e-3  # the arm reaches its command


@pytest.mark.parametrize("name,z", [("box5", 0.025), ("plate", 0.005)])
def test_fingertips_in_the_table_fail_with_reason_table(name, z):
    """Fingertips 5 mm and 9 mm into the table: `gripper_in_table`, never simulated; 0.5 mm above succeeds.

    Top-down grasp through the object's centre (height z): the tips sit at z - depth."""
    depths = [z + 0.005, z + 0.009, z - 0.0005]
    g = topdown([[0, 0, z]] * 3, 0.05, depth=0.0)
    g.depth[:] = depths
    r = _run(_box_scene(name, z=z, mass=0.1 if name == "plate" else 0.2), g, frictions=0.8)
    assert r.reason_names[:2] == ["gripper_in_table"] * 2
    np.testing.assert_allclose(r.table_depth, [0.005, 0.009, -0.0005], atol=1e-12)
    assert np.all(r.steps[:2] == 0) and np.all(r.decided_at[:2] == -1)
    assert r.reason_names[2] == "success"


def test_table_graze_is_the_one_collision_rule():
    """Top-down, the boxes are axis-aligned: tips 1.5 mm into the table reach deeper than the rule's 1 mm
    graze (`gripper_in_table`, never simulated); tips 0.8 mm in are a graze and the trial runs."""
    assert GRAZE == 0.001
    g = topdown([[0, 0, 0.025]] * 2, 0.05, depth=0.0)
    g.depth[:] = [0.0265, 0.0258]
    r = _run(_box_scene(), g, frictions=0.8)
    assert r.reason_names[0] == "gripper_in_table" and r.steps[0] == 0
    assert r.reason_names[1] != "gripper_in_table" and r.steps[1] > 0


def test_blocked_approach_that_still_lifts_has_its_own_reason():
    """The fingers land on a 5 cm box standing beside the target and close 2.5 cm short of the commanded
    depth: the target is still lifted, but the commanded grasp was not executed."""
    sc = scene([("tall", (0.0, 0.0, 0.06), UP, 0.8, 0.3), ("box5", (0.05, 0.0, 0.025), UP, 0.5, 0.2)])
    g = topdown([[0, 0, 0.08]], 0.05, depth=0.06, yaw=0.0)  # tips would reach z = 0.02, beside the box top at 0.05
    r = _run(sc, g, frictions=0.8)
    assert r.reason_names == ["lifted_after_blocked_approach"] and r.outcome[0] == FAIL
    assert r.approach_error[0] > CFG.approach_tolerance and r.lifted_height[0] > 0.5 * CFG.lift_height
    assert r.decided_at[0] == 2


def test_box_turned_with_12cm_side_across_fingers_fails():
    sc = _box_scene("long")
    ok = _run(sc, topdown([[0, 0, 0.025]], 0.05, yaw=0.0), frictions=0.5)
    assert ok.reason_names == ["success"]  # 5 cm side across: graspable
    r = _run(sc, topdown([[0, 0, 0.025]], 0.10, yaw=np.pi / 2), frictions=0.5)
    assert r.outcome[0] == FAIL and r.reason_names == ["collision_on_approach"]
    assert r.approach_error[0] > 0.04 and r.decided_at[0] == 0  # resting on the box top, nothing between the fingers


def test_fingers_beside_the_object_close_on_air():
    r = _run(_box_scene(), topdown([[0.09, 0.0, 0.025]], 0.05, yaw=np.pi / 2))
    assert r.reason_names == ["closed_on_air"] and r.outcome[0] == FAIL
    assert r.opening[0] < 0.002


def test_pregrasp_inside_a_neighbour_fails_without_simulating():
    sc = scene([("box5", (0, 0, 0.025), UP, 0.5, 0.2), ("tall", (0.062, 0.0, 0.06), UP, 0.5, 0.3)])
    r = _run(sc, topdown([[0, 0, 0.025]], 0.05, object_id=0))
    assert r.reason_names == ["collision_at_pregrasp"] and r.steps[0] == 0
    np.testing.assert_array_equal(r.final_pose[0, :, :3], [[0, 0, 0.025], [0.062, 0.0, 0.06]])


def test_heavy_slippery_object_physical_score_between():
    sc = _box_scene("heavy", z=0.04, mass=1.5)
    tm = TrialModel(sc, LIB, CFG)
    g = topdown([[0, 0, 0.06]] * 2, 0.05)
    r = run_trials(tm, g, None, np.array([0.1, 1.0]))
    assert r.reason_names[0] in ("dropped", "slipped") and r.reason_names[1] == "success"
    s = physical_scores(tm, g[:1])
    assert 0.1 < s.score[0] < 1.0
    assert s.n_trials[0] <= 5  # bisection, not all 10
    i = int(np.nonzero(s.frictions == s.score[0])[0][0])
    assert s.tested[0, i] == SUCCESS and s.tested[0, i - 1] == FAIL
    assert s.at_max.equals(run_trials(tm, g[:1], None, s.frictions[-1]))  # the stored top trial


@pytest.mark.parametrize("sleep", [False, True])
def test_batched_threaded_one_by_one_and_loop_agree_exactly(sleep):
    sc = scene([("box5", (0, 0, 0.025), UP, 0.5, 0.2), ("heavy", (0.12, 0.0, 0.04), UP, 0.6, 1.5)])
    tm = TrialModel(sc, LIB, dataclasses.replace(CFG, sleep=sleep, short_protocol=True))
    g = topdown([[0, 0, 0.025], [0.003, 0.0, 0.025], [0.12, 0, 0.06], [0.12, 0, 0.06], [0.2, 0, 0.03]],
                0.05, yaw=[0.0, 0.1, 0.0, 0.4, 0.0], object_id=[0, 0, 1, 1, 1])
    mus = np.array([0.5, 0.3, 1.0, 0.2, 0.5])
    a = run_trials(tm, g, None, mus)
    again = run_trials(tm, g, None, mus)
    single = run_trials(tm.with_execution(threads=1, batch_size=1), g, None, mus)
    loop = run_trials(tm, g, None, mus, backend="loop")
    rev = np.arange(len(g))[::-1]
    reordered = run_trials(tm, g[rev], None, mus[rev])[rev]
    assert a.equals(again) and a.equals(single) and a.equals(loop) and a.equals(reordered)
    assert len(set(a.reason_names)) >= 2  # the set exercises more than one outcome


def test_unstable_setup_is_invalid_never_success():
    cfg = dataclasses.replace(CFG, dynamics=GripperDynamics(grip_force=1e9, finger_kp=1e12))
    r = _run(_box_scene(), topdown([[0, 0, 0.025]], 0.05), cfg)
    assert r.outcome[0] == INVALID and r.reason_names == ["invalid"] and r.invalid_cause[0] != 0


def test_early_exit_decides_once_at_the_same_point():
    """Hand-computable decision points: blocked (resting on a box top, nothing between the fingers) after
    the approach; closed on air after closing; dropped (mu 0.02) after the lift; success at the end. With
    and without early exit the results are the same except the steps simulated (and the final poses)."""
    from simgrasp.physics.protocol import segment_steps

    sc = scene([("box5", (0, 0, 0.025), UP, 0.5, 0.2), ("long", (0.2, 0.0, 0.025), UP, 0.5, 0.2)])
    g = topdown([[0.2, 0, 0.025], [0.09, 0, 0.025], [0, 0, 0.025], [0, 0, 0.025]], [0.10, 0.05, 0.05, 0.05],
                yaw=[np.pi / 2, np.pi / 2, 0, 0], object_id=[1, 0, 0, 0])
    mus = np.array([0.5, 0.5, 0.02, 0.5])
    ref = _run(sc, g, CFG, frictions=mus)
    fast = _run(sc, g, dataclasses.replace(CFG, early_exit=True), frictions=mus)
    assert ref.reason_names == ["collision_on_approach", "closed_on_air", "dropped", "success"]
    np.testing.assert_array_equal(ref.decided_at, [0, 1, 2, 3])
    assert fast.equals(ref, ignore=("steps", "final_pose"))
    n = segment_steps(CFG)
    cum = np.cumsum([n["approach"], n["close"], n["lift"], n["shake_hold"]])
    np.testing.assert_array_equal(fast.steps, cum)
    np.testing.assert_array_equal(ref.steps, [cum[-1]] * 4)


def test_robustness_trials_store_replayable_seeds():
    tm = TrialModel(_box_scene(), LIB, dataclasses.replace(CFG, robust_trials=2, short_protocol=True, seed=7))
    g = topdown([[0, 0, 0.025]], 0.05)
    a = robustness_trials(tm, g, frictions=0.8)
    b = robustness_trials(tm, g, frictions=0.8)
    assert a.trials.equals(b.trials) and np.all(a.trials.seed >= 0) and len(set(a.trials.seed)) == 2
    assert 0.0 <= a.success_fraction[0] <= 1.0 and a.n_valid[0] == 2


def test_bad_inputs_are_reported():
    with pytest.raises(InputError, match="target object ids"):
        _run(_box_scene(), topdown([[0, 0, 0.025]], 0.05, object_id=3))
    with pytest.raises(InputError, match="TrialModel"):
        run_trials(_box_scene(), topdown([[0, 0, 0.025]], 0.05))  # a scene is not a compiled model
    # The config comes from the model only: no parameter can disagree with it.
    assert "config" not in inspect.signature(run_trials).parameters


def test_final_poses_are_the_end_state():
    sc = scene([("box5", (0.0, 0.0, 0.025), UP, 0.5, 0.2), ("box5", (0.15, 0.0, 0.025), UP, 0.5, 0.2)])
    r = _run(sc, topdown([[0, 0, 0.025]], 0.05), frictions=0.5)
    fin = r.final_pose
    assert r.reason_names == ["success"] and fin.shape == (1, 2, 7)
    assert abs(fin[0, 0, 2] - (0.025 + r.lifted_height[0])) < 1e-9  # decided at the end: same state
    np.testing.assert_allclose(fin[0, 1, :3], (0.15, 0.0, 0.025), atol=1e-3)
    np.testing.assert_allclose(np.linalg.norm(fin[0, :, 3:], axis=1), 1.0, atol=1e-12)
    assert np.all(fin[0, :, 3] >= 0)
