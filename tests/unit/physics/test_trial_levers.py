"""The speed levers that act between segments (sleep carried across segments, crop after closing):
same outcomes as the full-fidelity reference on small primitive scenes, and deterministic."""

import dataclasses

import numpy as np
import pytest
from physics_scenes import box_record, library, scene, topdown

from simgrasp.core.errors import ConfigError
from simgrasp.physics.config import TrialConfig
from simgrasp.physics.crop import crop_sets, post_close_disabled
from simgrasp.physics.model import TrialModel
from simgrasp.physics.protocol import trial_poses
from simgrasp.physics.trials import run_trials

LIB = library(
    box_record("box5", (0.05, 0.05, 0.05), 0.2),
    box_record("tall", (0.05, 0.05, 0.12), 0.3),
)
UP = (1.0, 0.0, 0.0, 0.0)
CFG = TrialConfig()
# The target box, a neighbour touching it along y (so closing along x pushes on nothing but the
# target, yet the neighbour is in the target's contact graph) and two far boxes the crop must disable.
SCENE = scene([
    ("box5", (0.0, 0.0, 0.025), UP, 0.5, 0.2),
    ("tall", (0.0, 0.05, 0.06), UP, 0.5, 0.3),
    ("box5", (0.2, 0.2, 0.025), UP, 0.5, 0.2),
    ("box5", (-0.2, 0.2, 0.025), UP, 0.5, 0.2),
])
GRASPS = topdown(
    [[0, 0, 0.025], [0.003, 0, 0.025], [0.09, -0.1, 0.025], [0, 0, 0.025], [0.2, 0.2, 0.025]],
    0.05, yaw=[0.0, 0.1, np.pi / 2, 0.0, 0.0], object_id=[0, 0, 0, 0, 2],
)
MUS = np.array([0.5, 0.8, 0.5, 0.05, 0.5])


def test_fast_levers_keep_reference_outcomes_on_a_primitive_scene():
    ref = run_trials(TrialModel(SCENE, LIB, CFG), GRASPS, None, MUS)
    assert set(ref.reason_names) >= {"success", "closed_on_air"}  # the set exercises several outcomes
    for cfg in (
        TrialConfig.fast(),
        dataclasses.replace(CFG, crop_after_close=True),
        dataclasses.replace(CFG, crop=True),
        dataclasses.replace(CFG, sleep=True, sleep_carry=True),
    ):
        fast = run_trials(TrialModel(SCENE, LIB, cfg), GRASPS, None, MUS)
        np.testing.assert_array_equal(ref.outcome, fast.outcome)
        np.testing.assert_array_equal(ref.reason, fast.reason)
        np.testing.assert_array_equal(ref.lifted_object, fast.lifted_object)
        held = ref.success
        np.testing.assert_allclose(fast.lifted_height[held], ref.lifted_height[held], atol=0.005)


def test_fast_levers_are_deterministic_batched_threaded_and_looped():
    cfg = TrialConfig.fast()
    tm = TrialModel(SCENE, LIB, cfg)
    a = run_trials(tm, GRASPS, None, MUS)
    single = run_trials(tm.with_execution(threads=1, batch_size=1), GRASPS, None, MUS)
    loop = run_trials(tm, GRASPS, None, MUS, backend="loop")
    rev = np.arange(len(GRASPS))[::-1]
    reordered = run_trials(tm, GRASPS[rev], None, MUS[rev])[rev]
    assert a.equals(single) and a.equals(loop) and a.equals(reordered)


def test_resting_objects_start_asleep_and_islands_are_whole():
    tm = TrialModel(SCENE, LIB, dataclasses.replace(CFG, sleep=True, sleep_carry=True))
    assert tm.resting_objects(50).all()  # boxes on a table are at rest
    label = tm.rest_islands()  # MuJoCo's sleeping islands at the rest poses, labelled by smallest member
    assert np.all(label <= np.arange(tm.n_objects)) and np.array_equal(label[label], label)
    assert label[2] == 2 and label[3] == 3  # lone boxes are islands of their own
    assert tm.resting_objects(0).all()


def test_post_close_crop_follows_the_contact_graph():
    tm = TrialModel(SCENE, LIB, CFG)
    g = tm.n_objects
    touch = np.zeros((g + 1, g + 1), dtype=bool)
    for a, b in ((g, 0), (0, 1), (1, 2)):  # gripper - target - neighbour - its neighbour
        touch[a, b] = touch[b, a] = True
    assert post_close_disabled(tm, touch, 0, frozenset()) == {3}
    assert post_close_disabled(tm, np.zeros_like(touch), 3, frozenset()) == {0, 1, 2}  # on air: only the target
    assert post_close_disabled(tm, touch, 0, frozenset({3})) == {3}  # disabled before stays disabled


def test_crop_keeps_what_the_gripper_reaches_and_its_neighbours():
    cfg = dataclasses.replace(CFG, crop=True)
    tm = TrialModel(SCENE, LIB, cfg)
    s = crop_sets(tm, trial_poses(GRASPS[[0]], cfg), np.array([0]), cfg)[0]
    assert 0 in s.reached and 1 in s.reached  # the target and the neighbour beside it
    assert s.disabled == {2, 3}  # the far boxes
    assert s.reached | s.ring | s.disabled == set(range(4)) and not (s.reached & s.disabled)


def test_sleep_carry_needs_sleep():
    with pytest.raises(ConfigError, match="approach_tolerance"):
        TrialConfig(approach_tolerance=0.0)
    with pytest.raises(ConfigError, match="sleep_carry"):
        TrialConfig(sleep_carry=True)
    with pytest.raises(ConfigError, match="sleep_settle_steps"):
        TrialConfig(sleep=True, sleep_carry=True, sleep_settle_steps=-1)


@pytest.mark.parametrize("base", [TrialConfig(), dataclasses.replace(TrialConfig.fast(), sensors_at_segment_ends=False),
                                  TrialConfig(sleep=True, sleep_carry=True)])
@pytest.mark.parametrize("backend", ["rollout", "loop"])
def test_sensors_at_segment_ends_are_bit_identical(base, backend):
    """Contact sensors off inside the rollouts and evaluated once at each segment's last step: every
    result array (outcomes, contact counts, poses, steps) bit-identical to sensors on every step."""
    on = dataclasses.replace(base, sensors_at_segment_ends=True)
    a = run_trials(TrialModel(SCENE, LIB, base), GRASPS, None, MUS, backend=backend)
    b = run_trials(TrialModel(SCENE, LIB, on), GRASPS, None, MUS, backend=backend)
    assert a.equals(b)
    assert (a.contacts_left > 0).any() and (a.contacts_end > 0).any()  # the sensors are read and matter


def test_the_former_fast_sleep_lever_is_not_in_fast():
    """fast() is crop after closing + early exit + sensors at segment ends: no island sleep, which with crop
    after closing held a pile box that the reference drops on every 1 um replica (docs/benchmarks.md)."""
    f = TrialConfig.fast()
    assert (f.crop_after_close, f.early_exit, f.sensors_at_segment_ends) == (True, True, True)
    assert not f.sleep and not f.sleep_carry and not f.crop
