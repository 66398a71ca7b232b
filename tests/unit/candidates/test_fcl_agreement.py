"""The labels' collision flags are the one collision rule's verdict (exact python-fcl) on random grasps,
and the vectorised sample-based tests that speed them up only ever find certain collisions."""

import numpy as np
import trimesh
from cand_helpers import make_spec

from simgrasp.assets.objects import load_mesh
from simgrasp.candidates.boxes import box_hits, table_hits
from simgrasp.candidates.fcl_check import fcl_gripper_collision
from simgrasp.candidates.objects import object_candidates
from simgrasp.candidates.scene import label_grasps_analytic
from simgrasp.core.grasp import GraspSet
from simgrasp.gripper.geometry import GripperGeometry


def random_grasps(spec, library, n: int, rng: np.random.Generator) -> GraspSet:
    """Grasps near the objects' surfaces, mostly approaching from outside (approach within about 45
    degrees of the inward normal), random in-plane angle, width and GraspNet depth."""
    pts, nrm, ids = [], [], []
    for i, o in enumerate(spec.objects):
        m = load_mesh(library.root, library.get(o.name).collision_mesh).copy()
        m.apply_transform(o.T_world_object)
        p, f = trimesh.sample.sample_surface(m, n // len(spec.objects) + 1, seed=rng)
        pts.append(p)
        nrm.append(m.face_normals[f])
        ids.append(np.full(len(p), i))
    pts, nrm, ids = np.concatenate(pts)[:n], np.concatenate(nrm)[:n], np.concatenate(ids)[:n]
    x = -nrm + rng.normal(scale=0.6, size=(n, 3))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(x, rng.normal(size=(n, 3)))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    R = np.stack([x, y, np.cross(x, y)], axis=2)
    t = pts + nrm * rng.uniform(-0.005, 0.02, (n, 1))
    return GraspSet(
        score=np.zeros(n), width=rng.uniform(0.05, 0.1, n), height=np.full(n, 0.02),
        depth=rng.choice([0.01, 0.02, 0.03, 0.04], n), rotation=R, translation=t, object_id=ids,
    )


def test_labels_are_the_rule_and_sampled_hits_are_certain(box_library, small_config):
    # Objects held 12 cm above the table, a few cm apart, so that the table, the object itself and
    # its neighbours all take part without colliding with nearly everything (the hand is 0.2 m wide).
    spec = make_spec([("cube_5cm", (0.0, 0.0, 0.145)), ("cyl", (0.09, 0.0, 0.15)),
                      ("long_box", (0.0, 0.1, 0.145))], box_library)
    g = random_grasps(spec, box_library, 400, np.random.default_rng(3))
    lab = label_grasps_analytic(g, spec, box_library, small_config, use_grasp_width=True)
    ref_c, ref_p = fcl_gripper_collision(g, spec, box_library, approach_distance=small_config.approach_distance)
    assert 0.1 < ref_c.mean() < 0.9 and ref_p.mean() < 0.95  # a mix of outcomes
    # The labels' flags are the one rule's verdict, cell for cell.
    np.testing.assert_array_equal(lab.collides, ref_c)
    np.testing.assert_array_equal(lab.collides_path, ref_p)
    # The sampled tests alone (every object's fine and coarse samples in the world frame): a sample inside
    # a shrunk box is a surface point inside it, so a sampled hit is never a false alarm; they find most
    # collisions, the exact rule the rest.
    fine, coarse = [], []
    for o in spec.objects:
        oc = object_candidates(box_library.get(o.name), box_library, small_config)
        T = o.T_world_object
        fine.append(oc.samples_fine @ T[:3, :3].T + T[:3, 3])
        coarse.append(oc.samples_coarse @ T[:3, :3].T + T[:3, 3])
    hits = box_hits(g.rotation, g.translation, g.width[:, None], g.depth[:, None], GripperGeometry(),
                    small_config.approach_distance, np.concatenate(fine), np.concatenate(coarse))
    tab_c, tab_p = table_hits(g.rotation, g.translation, g.width[:, None], g.depth[:, None], GripperGeometry(),
                              small_config.approach_distance)
    sampled_c = hits.collides[:, 0] | tab_c[:, 0]
    sampled_p = hits.collides_path[:, 0] | tab_p[:, 0] | sampled_c
    assert not (sampled_c & ~ref_c).any() and not (sampled_p & ~ref_p).any()
    assert sampled_c[ref_c].mean() > 0.8
