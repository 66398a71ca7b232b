"""One collision rule: labels, the AP evaluator and the trial's pre-grasp check give the same verdict.

Hand cases on a 5 cm cube resting at the origin (faces at x, y = +-0.025, top at z = 0.05), grasped
top-down (approach -z) across y with depth 0.02, so the fingers span z in [0.03, 0.09] and x in
[-0.01, 0.01]; a finger's inner face lies at y = +-width/2 and its outer face 1 cm further out.
"""

import numpy as np
import pytest
from cand_helpers import grasp_rotation, make_spec

from simgrasp.candidates.scene import label_grasps_analytic, label_scene_analytic
from simgrasp.core.grasp import GraspSet
from simgrasp.evaluate.ap import SceneGeometry
from simgrasp.gripper.collision import GRAZE
from simgrasp.scenes.spec import SceneSpec

DOWN = grasp_rotation((0, 0, -1), (0, 1, 0))


def topdown(widths, depth=0.02) -> GraspSet:
    n = len(widths)
    return GraspSet(score=np.ones(n), width=np.asarray(widths, dtype=float), height=np.full(n, 0.02),
                    depth=np.full(n, depth), rotation=np.repeat(DOWN[None], n, axis=0),
                    translation=np.tile([0.0, 0.0, 0.05], (n, 1)), object_id=np.zeros(n, dtype=np.int64))


def with_wall(spec: SceneSpec, inner_y: float) -> SceneSpec:
    """The spec plus one static wall (a bin's) whose inner face is the plane y = inner_y."""
    wall = {"pos": [0.0, inner_y + 0.005, 0.0425], "size": [0.15, 0.005, 0.0425]}  # top below the palm
    return SceneSpec(spec.scene_id, spec.seed, "bin", spec.split, spec.library_hash, spec.objects,
                     extra={"walls": [wall]})


def verdicts(g: GraspSet, spec: SceneSpec, library, config) -> tuple[np.ndarray, np.ndarray]:
    """(labels' collides, evaluator's collides) of grasps at their own widths."""
    lab = label_grasps_analytic(g, spec, library, config, use_grasp_width=True)
    return lab.collides, SceneGeometry(spec, library).collides(g)


def test_the_graze_is_one_millimetre():
    assert GRAZE == 0.001


def test_finger_2mm_inside_a_bin_wall_is_invalid_in_labels_and_evaluator(box_library, small_config):
    # Width 0.06: the right finger's outer face at y = 0.04. Wall faces at 0.038 (2 mm in) and 0.0405 (free).
    cube = make_spec([("cube_5cm", (0.0, 0.0, 0.025))], box_library)
    g = topdown([0.06])
    for inner_y, expect in ((0.038, True), (0.0405, False)):
        labels, evaluator = verdicts(g, with_wall(cube, inner_y), box_library, small_config)
        assert labels.tolist() == [expect] and evaluator.tolist() == [expect], inner_y
    # Without the wall the same grasp is free: the wall is what collides.
    labels, evaluator = verdicts(g, cube, box_library, small_config)
    assert not labels[0] and not evaluator[0]


def test_a_graze_of_the_own_object_below_the_tolerance_is_free_in_both(box_library, small_config):
    # Inner faces at +-width/2: width 0.049 reaches 0.5 mm into the cube (a graze), 0.047 1.5 mm (a collision).
    cube = make_spec([("cube_5cm", (0.0, 0.0, 0.025))], box_library)
    labels, evaluator = verdicts(topdown([0.049, 0.047]), cube, box_library, small_config)
    assert labels.tolist() == [False, True]
    assert evaluator.tolist() == [False, True]


def test_pregrasp_check_sees_the_wall(box_library):
    # The wall reaches z = 0.085: at the pre-grasp (5 cm up) the finger still reaches 5 mm down into it.
    from simgrasp.physics.config import TrialConfig
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.trials import run_trials

    cube = make_spec([("cube_5cm", (0.0, 0.0, 0.025))], box_library)
    for inner_y, blocked in ((0.038, True), (0.0405, False)):
        r = run_trials(TrialModel(with_wall(cube, inner_y), box_library, TrialConfig()), topdown([0.06]))
        assert (r.reason_names == ["collision_at_pregrasp"]) == blocked, (inner_y, r.reason_names)


@pytest.mark.parametrize("family", ["pile", "bin"])
def test_valid_labels_never_collide_in_the_evaluator(box_library, small_config, family):
    """Invariant: every valid label cell is collision-free by the evaluator's test (one rule)."""
    spec = make_spec([("cube_5cm", (0.0, 0.0, 0.025)), ("long_box", (0.0, 0.065, 0.025)),
                      ("cyl", (0.07, -0.01, 0.03))], box_library)
    if family == "bin":
        spec = with_wall(spec, 0.1)
    al = label_scene_analytic(spec, box_library, small_config)
    valid = al.valid
    assert valid.sum() > 50
    g = al.to_graspset("graspnet", mask=valid)
    assert not SceneGeometry(spec, box_library).collides(g).any()
