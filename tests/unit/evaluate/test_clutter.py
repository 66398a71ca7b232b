"""Clutter removal: rounds run, their counts add up, and each attempt continues from the trial's end state."""

from __future__ import annotations

import numpy as np

from simgrasp.core.grasp import GraspSet
from simgrasp.evaluate.cloud_filter import CollisionFilterConfig
from simgrasp.evaluate.clutter import next_scene, run_round, spec_poses, without_object
from simgrasp.evaluate.config import ClutterConfig, PhysicsEvalConfig
from simgrasp.evaluate.planners import OraclePlanner, RandomPlanner
from simgrasp.scenes.config import SceneConfig

CFG = ClutterConfig(n_objects=2, camera_width=160, camera_height=120)


def _counts_add_up(rec):
    assert rec["n_attempts"] == len(rec["attempts"])
    assert rec["successes"] == sum(a["success"] for a in rec["attempts"]) == rec["removed"]
    assert rec["fell_off"] == sum(len(a["fell_off"]) for a in rec["attempts"])
    assert rec["left_workspace"] == sum(len(a["left_workspace"]) for a in rec["attempts"])
    assert rec["removed"] + rec["fell_off"] + rec["left_workspace"] + rec["remaining"] == rec["n_objects"]
    assert (rec["status"] == "clear") == (rec["remaining"] == 0)


def test_two_object_round_counts(two_box_scene, eval_library):
    rec = run_round(OraclePlanner(), eval_library, CFG, PhysicsEvalConfig(), round_seed=7, round_index=0,
                    spec=two_box_scene)
    assert rec["n_objects"] == 2 and rec["seed"] == 7
    assert rec["n_attempts"] == len(rec["attempts"]) >= 1
    assert rec["successes"] == sum(a["success"] for a in rec["attempts"]) == rec["removed"]
    assert rec["removed"] <= 2
    assert rec["status"] in ("clear", "no_grasp", "consecutive_failures", "max_attempts")
    _counts_add_up(rec)
    # The oracle clears at least one box of two isolated boxes.
    assert rec["removed"] >= 1
    assert rec["attempts"][0]["poses"] == spec_poses(two_box_scene).tolist()  # replayable


def test_random_round_stops_after_two_failures(two_box_scene, eval_library):
    # Unfiltered: random grasps nearly all collide with the cloud, and the filter would leave none.
    rec = run_round(RandomPlanner(n_grasps=5), eval_library, CFG, PhysicsEvalConfig(), 1, 0, spec=two_box_scene,
                    collision_filter=CollisionFilterConfig(enabled=False))
    _counts_add_up(rec)
    if rec["successes"] == 0 and rec["remaining"] > 0:
        assert rec["status"] == "consecutive_failures" and rec["n_attempts"] == 2


class _PushPlanner:
    """First call: a horizontal 'grasp' whose nearly shut fingers ram box_a from -x; then nothing.

    A ground-truth planner (it reads the scene it is told, and no collision filter judges its ram), so
    it records the scene of every attempt and the test sees what the second observation saw."""

    name = "push"

    def __init__(self):
        self.seen = []
        self.truth = None

    def set_truth(self, truth):
        self.truth = truth

    def plan(self, obs):
        self.seen.append(self.truth.spec)
        if len(self.seen) > 1:
            return GraspSet.empty()
        # Grasp frame = world frame: approach +x, closing y, height z; the fingertips end 3.5 cm past
        # box_a's -x face (it slides or tips over).
        return GraspSet(score=np.ones(1), width=np.array([0.01]), height=np.array([0.02]), depth=np.array([0.02]),
                        rotation=np.eye(3)[None], translation=np.array([[-0.065, 0.0, 0.035]]),
                        object_id=np.zeros(1, dtype=np.int64))


def test_failed_grasp_that_knocks_an_object_changes_the_next_scene(two_box_scene, eval_library):
    planner = _PushPlanner()
    rec = run_round(planner, eval_library, CFG, PhysicsEvalConfig(), 3, 0, spec=two_box_scene)
    first = rec["attempts"][0]
    assert not first["success"] and first["removed"] is None and first["target"] == "box_a"
    assert rec["status"] == "no_grasp" and rec["n_attempts"] == 1 and len(planner.seen) == 2
    _counts_add_up(rec)
    assert rec["remaining"] == 2 and rec["removed"] == 0
    before, after = spec_poses(planner.seen[0]), spec_poses(planner.seen[1])
    # The pile was disturbed: box_a was pushed along +x (the second view differs); box_b stayed put.
    assert after[0, 0] - before[0, 0] > 0.005
    assert first["moved_m"] > 0.005
    np.testing.assert_allclose(after[1, :3], before[1, :3], atol=2e-3)
    assert [o.name for o in planner.seen[1].objects] == ["box_a", "box_b"]


def test_next_scene_removes_lifted_and_knocked_off_objects(two_box_scene, eval_library):
    scfg = SceneConfig(family="pile", split="seen", n_objects=(2, 2))
    p = spec_poses(two_box_scene)
    # box_a held up by the gripper (removed as lifted), box_b fallen below the table: nothing is left.
    end = p.copy()
    end[0, 2] += 0.15
    end[1, :3] = (0.06, 0.0, -0.3)
    nxt, info = next_scene(two_box_scene, end, 0, eval_library, scfg)
    assert nxt is None and info["fell_off"] == [1] and info["left_workspace"] == []
    # A failed grasp pushed box_b out of the workspace (still on the table): box_a alone is left, re-settled.
    end = p.copy()
    end[1, :3] = (0.2, 0.0, 0.03)
    nxt, info = next_scene(two_box_scene, end, -1, eval_library, scfg)
    assert info["fell_off"] == [] and info["left_workspace"] == [1]
    assert [o.name for o in nxt.objects] == ["box_a"] and nxt.settled
    np.testing.assert_allclose(spec_poses(nxt)[0, :3], p[0, :3], atol=2e-3)
    # Nothing moved: the same two boxes at the same places.
    nxt, info = next_scene(two_box_scene, p, -1, eval_library, scfg)
    assert info["fell_off"] == info["left_workspace"] == [] and len(nxt.objects) == 2
    np.testing.assert_allclose(spec_poses(nxt)[:, :3], p[:, :3], atol=2e-3)


def test_without_object(two_box_scene):
    s = without_object(two_box_scene, 0)
    assert [o.name for o in s.objects] == ["box_b"] and not s.settled
    assert without_object(s, 0) is None
