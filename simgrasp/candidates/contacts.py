"""Contacts on the grasp line: width, too-wide and force closure from exact geometry.

For a grasp (origin t, axes x, y) at depth d, the grasp line is the line through t + d*x parallel to y
(graspnetAPI's force-closure line, docs/design.md §3). Each finger starts at the opening W/2 on its side
and closes inward, so its contact is the *outermost* surface crossing on that side: one first-hit ray
per finger, from +-W/2 towards the other finger. The surface is the object's exact primitive when it
has one, else its collision mesh (`simgrasp.candidates.surfaces`).

Contact rules (`CONTACT_RULES`):

* "crossing" (default): each finger's ray may run on past the grasp centre, up to the whole opening.
  When the object lies wholly on one side of the centre, the near finger meets it first and, the fingers
  being coupled, pushes it towards the centre until the far finger touches it too: the contacts are the
  two surfaces the rays meet. Measured in MuJoCo (docs/benchmarks.md, "Which contact rule physics
  follows"), such one-sided grasps hold as often as the others, and this rule predicts their outcome
  better than graspnetAPI's.
* "graspnetapi": graspnetAPI's rule - each finger's ray stops at the grasp centre, so each finger only
  finds a contact on its own half of the line. An object wholly on one side of the centre gives one
  finger no contact: no contact, no force closure.

Then:

* too wide: a ray starts inside the object (its first hit leaves the surface) - the object spans more
  than the opening along the grasp line;
* no contact: a ray meets no surface where its rule lets it look (the fingers close on air);
* width: the fingers close symmetrically about the grasp centre, so the opening that clears both
  contacts is 2*max(s+, -s-) + margin (= contact distance + margin for a centred grasp), clipped to W;
* force closure at mu: at both contacts the angle between the inward surface normal and the
  contact-to-contact line is <= atan(mu). The analytic score is the smallest mu of the list that passes
  (GraspNet's semantics); NaN where none does or there is no contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from simgrasp.candidates.config import CONTACT_RULES
from simgrasp.core.errors import ConfigError


def ray_engine_name(requested: str) -> str:
    """Resolve "auto" to "embree" when embreex is importable, else "triangle" (rtree-based)."""
    from trimesh.ray import has_embree

    if requested == "auto":
        return "embree" if has_embree else "triangle"
    if requested == "embree" and not has_embree:
        raise ConfigError(
            'CandidateConfig.ray_engine = "embree" but embreex is not importable; `pip install embreex` '
            'or use ray_engine="auto"'
        )
    return requested


def ray_intersector(mesh: trimesh.Trimesh, engine: str):
    """A trimesh ray intersector for `mesh` with the resolved `engine`."""
    if engine == "embree":
        from trimesh.ray.ray_pyembree import RayMeshIntersector

        return RayMeshIntersector(mesh)
    from trimesh.ray.ray_triangle import RayMeshIntersector  # type: ignore[assignment]  # embree's intersector, else trimesh's: one name for both classes

    return RayMeshIntersector(mesh)


def first_hits(intersector, mesh: trimesh.Trimesh, origins: np.ndarray, directions: np.ndarray,
               chunk: int = 500_000) -> tuple[np.ndarray, np.ndarray]:
    """(distance (N,), face (N,)) of each ray's first hit; distance inf and face -1 where it misses."""
    n = len(origins)
    dist = np.full(n, np.inf)
    face = np.full(n, -1, dtype=np.int64)
    for s in range(0, n, chunk):
        o, d = origins[s:s + chunk], directions[s:s + chunk]
        tri, ray, loc = intersector.intersects_id(o, d, multiple_hits=False, return_locations=True)
        if len(tri):
            dist[s + ray] = np.einsum("ij,ij->i", loc - o[ray], d[ray])
            face[s + ray] = tri
    return dist, face


@dataclass(frozen=True)
class LineContacts:
    """Per grasp: contacts on the grasp line (NaN where there is none)."""

    width: np.ndarray  # (N,) finger opening for the label, m (max width when too wide or no contact)
    contact_width: np.ndarray  # (N,) distance between the two contacts, m; NaN: no contact / too wide
    too_wide: np.ndarray  # (N,) bool
    fc_score: np.ndarray  # (N,) smallest mu with force closure; NaN: none


def grasp_line_contacts(surface, centers: np.ndarray, closing: np.ndarray, max_width: float | np.ndarray,
                        margin: float, friction: tuple[float, ...], rule: str = "crossing") -> LineContacts:
    """Contacts for grasp lines through `centers` (N, 3) along unit `closing` (N, 3), object frame.

    `surface` is a `simgrasp.candidates.surfaces.RaySurface` (exact primitive or mesh). The fingers start
    at +-max_width/2 (a scalar, or one opening per grasp as in graspnetAPI's evaluation, where they start
    at the predicted width); `rule` is "crossing" or "graspnetapi" (module docstring).
    """
    if rule not in CONTACT_RULES:
        raise ConfigError(f"contact rule {rule!r}: use one of {CONTACT_RULES}")
    centers = np.asarray(centers, dtype=np.float64)
    y = np.asarray(closing, dtype=np.float64)
    max_width = np.broadcast_to(np.asarray(max_width, dtype=np.float64), (len(centers),))
    half = 0.5 * max_width
    o_plus, o_minus = centers + half[:, None] * y, centers - half[:, None] * y
    d_p, n_p = surface.first_hits(o_plus, -y)
    d_m, n_m = surface.first_hits(o_minus, y)
    reach = half if rule == "graspnetapi" else max_width  # how far each finger's ray may look
    found_p, found_m = np.isfinite(d_p), np.isfinite(d_m)
    hit_p = found_p & (d_p <= reach)
    hit_m = found_m & (d_m <= reach)
    # n_plus . y > 0 at an entry from the + side; a first hit leaving the surface means the ray began inside.
    cos_p = np.where(found_p, np.einsum("ij,ij->i", n_p, y), 0.0)
    cos_m = np.where(found_m, -np.einsum("ij,ij->i", n_m, y), 0.0)
    too_wide = (found_p & (cos_p < 0)) | (found_m & (cos_m < 0))
    contact = hit_p & hit_m & ~too_wide
    s_p = half - d_p  # contact coordinates along y, relative to the grasp centre
    s_m = d_m - half
    contact &= s_p >= s_m  # both fingers reach the same solid (guards float noise at grazing lines)
    contact_width = np.where(contact, s_p - s_m, np.nan)
    opening = 2.0 * np.maximum(np.abs(s_p), np.abs(s_m)) + margin
    width = np.where(contact, np.minimum(opening, max_width), max_width)
    # Angle between inward normal and contact line at each contact: cos = n_plus.y and -n_minus.y.
    worst_cos = np.minimum(cos_p, cos_m)
    theta = np.arccos(np.clip(worst_cos, -1.0, 1.0))
    fc = np.full(len(centers), np.nan)
    for mu in sorted(friction, reverse=True):  # descending: the last passing mu is the smallest
        fc = np.where(contact & (theta <= np.arctan(mu) + 1e-12), mu, fc)
    return LineContacts(width, contact_width, too_wide, fc)
