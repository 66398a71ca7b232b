"""Ray queries on an object's surface: the tessellated collision mesh, or the exact MuJoCo primitive.

Both answer one question for the contact search (`simgrasp.candidates.contacts`): where does a ray first
meet the surface, and what is the outward normal there. `MeshSurface` asks trimesh's ray engine and
returns the hit triangle's normal; `PrimitiveSurface` intersects the ray with the primitive MuJoCo
simulates (sphere, ellipsoid, cylinder, capsule, box; object frame, centred at the origin, cylinders
and capsules along z, MuJoCo's `size` convention) and returns its exact normal.

Why the primitive: a tessellated cylinder's facet normals are off by up to half the facet angle (5.6°
at 32 sections), and the force-closure test compares angles with atan(mu) steps of 6–11°, so labels
on the mesh come out one mu step worse than the true shape on a measurable share of candidates while
MuJoCo simulates the true shape (docs/benchmarks.md, "exact primitives"). Surface samples (collision,
emptiness) stay on the mesh: there the tessellation error is the sagitta, a fraction of a millimetre.

A primitive is convex, so a ray's inside part is one interval [s_in, s_out]; the first hit at s >= 0
is s_in from outside, or s_out when the ray starts inside (the hit then leaves the surface, which the
contact search reads as "the object spans the opening").
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import trimesh

from simgrasp.core.errors import InputError

PRIMITIVE_TYPES = ("sphere", "ellipsoid", "cylinder", "capsule", "box")


class RaySurface(Protocol):
    """A closed surface that answers first-hit ray queries (object frame)."""

    def first_hits(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(distance (N,), outward unit normal (N, 3)) of each unit ray's first hit at s >= 0;
        distance inf and normal 0 where the ray misses."""
        ...


class MeshSurface:
    """A triangle mesh through trimesh's ray engine; normals are the hit faces' normals."""

    def __init__(self, mesh: trimesh.Trimesh, engine: str = "auto", chunk: int = 500_000):
        from simgrasp.candidates.contacts import ray_engine_name, ray_intersector

        self.mesh = mesh
        self.engine = ray_engine_name(engine)
        self.intersector = ray_intersector(mesh, self.engine)
        self.chunk = chunk
        self._normals = np.asarray(mesh.face_normals, dtype=np.float64)

    def first_hits(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from simgrasp.candidates.contacts import first_hits

        dist, face = first_hits(self.intersector, self.mesh, origins, directions, self.chunk)
        normal = np.where((face >= 0)[:, None], self._normals[np.maximum(face, 0)], 0.0)
        return dist, normal


def _ellipsoid_interval(o: np.ndarray, d: np.ndarray, radii: np.ndarray, centre: np.ndarray | None = None):
    """Inside interval and normals of rays against the ellipsoid x^2/a^2 + ... <= 1 (at `centre`)."""
    oc = o if centre is None else o - centre
    r = np.asarray(radii, dtype=np.float64)
    o_, d_ = oc / r, d / r
    a = np.einsum("ij,ij->i", d_, d_)
    b = 2.0 * np.einsum("ij,ij->i", o_, d_)
    c = np.einsum("ij,ij->i", o_, o_) - 1.0
    disc = b * b - 4.0 * a * c
    ok = disc >= 0.0
    sq = np.sqrt(np.where(ok, disc, 0.0))
    s_in = np.where(ok, (-b - sq) / (2.0 * a), np.inf)
    s_out = np.where(ok, (-b + sq) / (2.0 * a), -np.inf)

    def normal(s: np.ndarray) -> np.ndarray:
        p = oc + np.where(np.isfinite(s), s, 0.0)[:, None] * d
        g = p / (r * r)
        return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-300)

    return s_in, s_out, normal(s_in), normal(s_out)


def _slab(o: np.ndarray, d: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Interval of s with lo <= o + s d <= hi along one axis (all s or none when d = 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo - o) / d, (hi - o) / d
    par = np.abs(d) < 1e-15
    inside = (o >= lo) & (o <= hi)
    s0 = np.where(par, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1))
    s1 = np.where(par, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1))
    return s0, s1


def _box_interval(o: np.ndarray, d: np.ndarray, half: np.ndarray):
    """Inside interval and normals of rays against the box |x_i| <= half_i (slab method)."""
    n = len(o)
    slabs = [_slab(o[:, k], d[:, k], -half[k], half[k]) for k in range(3)]
    s0 = np.stack([a for a, _ in slabs], axis=1)
    s1 = np.stack([b for _, b in slabs], axis=1)
    k_in, k_out = np.argmax(s0, axis=1), np.argmin(s1, axis=1)
    rows = np.arange(n)
    s_in, s_out = s0[rows, k_in], s1[rows, k_out]
    n_in, n_out = np.zeros((n, 3)), np.zeros((n, 3))
    n_in[rows, k_in] = -np.sign(d[rows, k_in])  # entering a slab against the direction of travel
    n_out[rows, k_out] = np.sign(d[rows, k_out])
    return s_in, s_out, n_in, n_out


def _cylinder_interval(o: np.ndarray, d: np.ndarray, radius: float, half_height: float, caps: bool = True):
    """Inside interval and normals against the z-axis cylinder x^2 + y^2 <= r^2, |z| <= h.

    With caps=False the flat ends still bound the interval but carry no normal of their own (the
    capsule's ends are its spheres, which win the union at the ends).
    """
    n = len(o)
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2.0 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
    c = o[:, 0] ** 2 + o[:, 1] ** 2 - radius * radius
    par = a < 1e-24  # parallel to the axis: inside the side for every s, or never
    disc = b * b - 4.0 * a * c
    ok = (disc >= 0.0) & ~par
    sq = np.sqrt(np.where(ok, disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        l0 = np.where(ok, (-b - sq) / (2.0 * a), np.inf)
        l1 = np.where(ok, (-b + sq) / (2.0 * a), -np.inf)
    l0 = np.where(par, np.where(c <= 0, -np.inf, np.inf), l0)
    l1 = np.where(par, np.where(c <= 0, np.inf, -np.inf), l1)
    z0, z1 = _slab(o[:, 2], d[:, 2], -half_height, half_height)
    s_in, s_out = np.maximum(l0, z0), np.minimum(l1, z1)
    side_in, side_out = l0 >= z0, l1 <= z1

    def side_normal(s: np.ndarray) -> np.ndarray:
        p = o + np.where(np.isfinite(s), s, 0.0)[:, None] * d
        q = np.stack([p[:, 0], p[:, 1], np.zeros(n)], axis=1)
        return q / np.maximum(np.linalg.norm(q, axis=1, keepdims=True), 1e-300)

    cap = np.zeros((n, 3))
    cap[:, 2] = 1.0
    n_in = np.where(side_in[:, None], side_normal(s_in), -np.sign(d[:, 2])[:, None] * cap * caps)
    n_out = np.where(side_out[:, None], side_normal(s_out), np.sign(d[:, 2])[:, None] * cap * caps)
    return s_in, s_out, n_in, n_out


def _union(parts):
    """Interval of a convex union of convex parts whose intervals overlap: [min s_in, max s_out].

    On a tie the earlier part's normal wins (the capsule lists its spheres before its side)."""
    s_in = np.stack([p[0] for p in parts], axis=1)
    s_out = np.stack([p[1] for p in parts], axis=1)
    empty = s_in > s_out  # an empty part takes no part in the union
    s_in, s_out = np.where(empty, np.inf, s_in), np.where(empty, -np.inf, s_out)
    rows = np.arange(len(s_in))
    k_in, k_out = np.argmin(s_in, axis=1), np.argmax(s_out, axis=1)
    n_in = np.stack([p[2] for p in parts], axis=1)[rows, k_in]
    n_out = np.stack([p[3] for p in parts], axis=1)[rows, k_out]
    return s_in[rows, k_in], s_out[rows, k_out], n_in, n_out


class PrimitiveSurface:
    """A MuJoCo primitive ({"type", "size"}, object frame) with exact ray hits and normals."""

    def __init__(self, primitive: dict[str, Any]):
        kind = primitive.get("type")
        size = np.asarray(primitive.get("size", ()), dtype=np.float64).reshape(-1)
        need = {"sphere": 1, "ellipsoid": 3, "cylinder": 2, "capsule": 2, "box": 3}
        if kind not in need or len(size) < need[kind] or not np.all(size[: need[kind]] > 0):
            raise InputError(f"primitive {primitive!r}: use one of {PRIMITIVE_TYPES} with positive MuJoCo sizes")
        self.kind, self.size = kind, size[: need[kind]]

    def interval(self, o: np.ndarray, d: np.ndarray):
        """(s_in, s_out, normal at s_in, normal at s_out) of each ray's inside interval (empty: s_in > s_out)."""
        s = self.size
        if self.kind == "sphere":
            return _ellipsoid_interval(o, d, np.full(3, s[0]))
        if self.kind == "ellipsoid":
            return _ellipsoid_interval(o, d, s)
        if self.kind == "box":
            return _box_interval(o, d, s)
        if self.kind == "cylinder":
            return _cylinder_interval(o, d, s[0], s[1])
        r, h = s
        ball = np.full(3, r)
        return _union([_ellipsoid_interval(o, d, ball, np.array([0.0, 0.0, h])),
                       _ellipsoid_interval(o, d, ball, np.array([0.0, 0.0, -h])),
                       _cylinder_interval(o, d, r, h, caps=False)])

    def first_hits(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        if not len(o):
            return np.zeros(0), np.zeros((0, 3))
        s_in, s_out, n_in, n_out = self.interval(o, d)
        hit = (s_in <= s_out) & (s_out >= 0.0)
        from_out = hit & (s_in >= 0.0)
        dist = np.where(from_out, s_in, np.where(hit, s_out, np.inf))
        normal = np.where(from_out[:, None], n_in, np.where(hit[:, None], n_out, 0.0))
        return dist, normal


def object_surface(mesh: trimesh.Trimesh, primitive: dict[str, Any] | None, exact_primitives: bool = True,
                   engine: str = "auto") -> RaySurface:
    """The surface the contact search uses for one object: its exact primitive when it has one (and
    `exact_primitives`), else its collision mesh."""
    if exact_primitives and primitive:
        return PrimitiveSurface(primitive)
    return MeshSurface(mesh, engine)
