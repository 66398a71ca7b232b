"""Exact primitive surfaces and the finger contact rule, on cases with hand-computed answers."""

import numpy as np
import pytest
import trimesh

from simgrasp.candidates.config import GRASPNET_FRICTION
from simgrasp.candidates.contacts import grasp_line_contacts
from simgrasp.candidates.surfaces import MeshSurface, PrimitiveSurface

Y = np.array([[0.0, 1.0, 0.0]])


def _line(surface, centre, width=0.10, rule="crossing"):
    return grasp_line_contacts(surface, np.atleast_2d(centre), Y, width, 0.0, GRASPNET_FRICTION, rule)


def test_cylinder_off_axis_line_exact_normal_and_width():
    """A closing line 20 degrees off a cylinder's axis plane: contacts at y = +-r cos 20, normal 20
    degrees from the line, so mu = 0.4 (atan 0.2 = 11.3 < 20 <= atan 0.4 = 21.8 degrees)."""
    r, h = 0.03, 0.05
    x0 = r * np.sin(np.radians(20.0))
    exact = _line(PrimitiveSurface({"type": "cylinder", "size": [r, h]}), (x0, 0.0, 0.01))
    assert exact.fc_score[0] == pytest.approx(0.4)
    assert exact.contact_width[0] == pytest.approx(2 * r * np.cos(np.radians(20.0)), abs=1e-12)
    # The 16-facet tessellation's facet normal is 11.25 degrees off: one mu step better than the true
    # shape, and its chord is shorter.
    mesh = trimesh.creation.cylinder(radius=r, height=2 * h, sections=16)
    tess = _line(MeshSurface(mesh, "triangle"), (x0, 0.0, 0.01))
    assert tess.fc_score[0] == pytest.approx(0.2)
    assert tess.contact_width[0] < exact.contact_width[0] - 1e-4


@pytest.mark.parametrize("prim, mesh", [
    ({"type": "sphere", "size": [0.03]}, trimesh.creation.icosphere(subdivisions=4, radius=0.03)),
    ({"type": "ellipsoid", "size": [0.04, 0.02, 0.03]},
     trimesh.creation.icosphere(subdivisions=4, radius=1.0).apply_scale([0.04, 0.02, 0.03])),
    ({"type": "cylinder", "size": [0.02, 0.04]}, trimesh.creation.cylinder(0.02, 0.08, sections=128)),
    ({"type": "capsule", "size": [0.015, 0.03]}, trimesh.creation.capsule(height=0.06, radius=0.015, count=[128, 128])),
    ({"type": "box", "size": [0.02, 0.03, 0.04]}, trimesh.creation.box((0.04, 0.06, 0.08))),
])
def test_primitive_hits_match_a_fine_tessellation(prim, mesh):
    """Random rays from outside and inside: same hits as a very fine mesh (distance within its sagitta,
    normals within its facet angle), and a ray from inside leaves through the surface (normal . d > 0)."""
    rng = np.random.default_rng(0)
    o = rng.uniform(-0.06, 0.06, (2000, 3))
    d = rng.uniform(-0.03, 0.03, (2000, 3)) - o  # aimed near the centre: most rays hit
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    de, ne = PrimitiveSurface(prim).first_hits(o, d)
    dm, nm = MeshSurface(mesh).first_hits(o, d)
    both = np.isfinite(de) & np.isfinite(dm)
    assert both.sum() > 500
    # Misses agree except for rays grazing within the sagitta.
    assert np.mean(np.isfinite(de) != np.isfinite(dm)) < 0.01
    gap = np.abs(de[both] - dm[both])
    assert np.median(gap) < 2e-4 and np.percentile(gap, 95) < 1e-3
    cosang = np.einsum("ij,ij->i", ne[both], nm[both])
    assert np.percentile(cosang, 5) > np.cos(np.radians(5.0))
    np.testing.assert_allclose(np.linalg.norm(ne[np.isfinite(de)], axis=1), 1.0, atol=1e-9)
    inside = np.isfinite(de) & (np.einsum("ij,ij->i", ne, d) > 0)
    assert inside.any() and np.all(trimesh.proximity.signed_distance(mesh, o[inside][:50]) > -1e-3)


def test_one_sided_object_has_no_force_closure_under_the_graspnetapi_rule():
    """A 3 cm box wholly on the + side of the grasp centre (y in [0.01, 0.04]): under graspnetAPI's rule
    the - finger finds nothing on its half of the line, so no contact and no force closure; the crossing
    rule calls the two faces the rays meet a closure at the lowest mu."""
    box = trimesh.creation.box((0.03, 0.03, 0.03))
    box.apply_translation((0.0, 0.025, 0.0))
    for surface in (MeshSurface(box, "triangle"), PrimitiveSurface({"type": "box", "size": [0.015] * 3})):
        centre = (0.0, 0.0, 0.0) if isinstance(surface, MeshSurface) else (0.0, -0.025, 0.0)
        fingers = _line(surface, centre, rule="graspnetapi")
        assert np.isnan(fingers.fc_score[0]) and np.isnan(fingers.contact_width[0])
        assert not fingers.too_wide[0]
        crossing = _line(surface, centre, rule="crossing")
        assert crossing.fc_score[0] == pytest.approx(0.2)
        assert crossing.contact_width[0] == pytest.approx(0.03, abs=1e-9)
        # Centred on the box, both rules agree.
        mid = np.asarray(centre) + (0.0, 0.025, 0.0)
        for rule in ("graspnetapi", "crossing"):
            lc = _line(surface, mid, rule=rule)
            assert lc.fc_score[0] == pytest.approx(0.2) and lc.contact_width[0] == pytest.approx(0.03, abs=1e-9)
