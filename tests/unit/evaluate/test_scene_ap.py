"""AP on a hand-placed scene: assignment, collision and emptiness count -1, force closure gives mu."""

from __future__ import annotations

import numpy as np
import pytest
from eval_helpers import topdown

from simgrasp.candidates.config import GRASPNET_FRICTION
from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.evaluate.ap import SceneGeometry, ap_summary, evaluate_view_ap
from simgrasp.evaluate.config import APConfig


@pytest.fixture(scope="module")
def geom(two_box_scene, eval_library):
    return SceneGeometry(two_box_scene, eval_library, APConfig())


def test_quality_of_good_colliding_and_empty_grasps(geom):
    # 1: top-down on box_a (4 cm wide along x), grasp line 2 cm below its top (z = 0.05): force closure at 0.2.
    good = topdown([[-0.06, 0.0, 0.05]], closing=(1, 0, 0), width=0.06, score=[0.9])
    # 2: too narrow: the fingers (width 0.03) start inside box_a -> collision.
    hit = topdown([[-0.06, 0.03, 0.05]], closing=(1, 0, 0), width=0.03, score=[0.8])
    # 3: over empty table far from both boxes, above it: empty.
    air = topdown([[0.0, 0.12, 0.08]], closing=(1, 0, 0), width=0.06, score=[0.7])
    va = evaluate_view_ap(GraspSet.concatenate([good, hit, air]), geom)
    assert va.grasps.object_id.tolist() == [0, 0, 0] or va.grasps.object_id[0] == 0
    q = dict(zip(np.round(va.grasps.score, 2).tolist(), va.quality.tolist()))
    assert q[0.9] == pytest.approx(0.2)
    assert q[0.8] == -1.0 and va.collides[list(np.round(va.grasps.score, 2)).index(0.8)]
    assert q[0.7] == -1.0 and va.empty[list(np.round(va.grasps.score, 2)).index(0.7)]
    # precision@k: hits at k = 1 only; divided by k up to 50.
    k = np.arange(1, 51)
    np.testing.assert_allclose(va.precision[:, 0], 1.0 / k)
    assert ap_summary(va.precision[None], GRASPNET_FRICTION)["AP"] == pytest.approx(100 * np.mean(1.0 / k))


def test_table_collision(geom):
    # Grasp line 2 cm below the top of box_b but fingers reaching 5 cm down from z = 0.03: into the table.
    g = topdown([[0.06, 0.0, 0.03]], closing=(0, 1, 0), width=0.06, depth=0.04)
    va = evaluate_view_ap(g, geom)
    assert va.collides[0] and va.quality[0] == -1.0


def test_assignment_ignores_planner_object_id(geom):
    g = topdown([[0.06, 0.0, 0.06]], closing=(0, 1, 0), width=0.06)
    g = GraspSet(g.score, g.width, g.height, g.depth, g.rotation, g.translation, np.array([0]))
    va = evaluate_view_ap(g, geom)
    assert va.grasps.object_id.tolist() == [1]
    assert va.quality[0] == pytest.approx(0.2)


def test_a_config_that_judges_otherwise_than_the_geometry_is_refused(geom):
    # Force closure, collision and the closing region are built into the geometry with its APConfig; a
    # config with another contact rule or friction list passed beside it would apply only in part.
    grasp = topdown([[-0.06, 0.0, 0.05]], closing=(1, 0, 0), width=0.06, score=[0.9])
    with pytest.raises(InputError, match="contact_rule"):
        evaluate_view_ap(grasp, geom, APConfig(contact_rule="graspnetapi"))
    with pytest.raises(InputError, match="friction"):
        evaluate_view_ap(grasp, geom, APConfig(friction=(0.4, 0.8)))
    # The same settings with another selection (top-k) are the caller's to choose.
    assert len(evaluate_view_ap(grasp, geom, APConfig(top_k=10)).precision) == 10
