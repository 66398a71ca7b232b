"""The built-in procedural object families (docs/design.md §4).

This module owns the geometry of every built-in object: each family is a pure function
`(params, rng) -> Shape` that turns a parameter dict (lengths in metres) and an explicit
`numpy.random.Generator` into a watertight collision mesh, an optional visual mesh and, when the shape
is exactly a MuJoCo primitive, that primitive. An object is fully determined by (family, params, seed):
`make_shape(family, params, seed)` seeds the generator with `seed` itself.

Families: box, sphere, ellipsoid, capsule, cylinder, superquadric, convex_blob, nonconvex_blob,
bottle, cup, bowl, mug (revolved profiles with real wall thickness; the mug's handle is a clipped
torus unioned with manifold3d), torus, and extruded polygons l_prism, t_prism, u_prism, star_prism.
Primitive shapes are centred at their centre of mass, with MuJoCo's size conventions (half-sizes, radii,
half-lengths). Sizes are chosen by the catalogue in `simgrasp.assets.build`, not here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import trimesh
from shapely.geometry import Polygon
from shapely.geometry import box as shapely_box
from shapely.ops import unary_union
from trimesh import creation

from simgrasp.core.errors import InputError, MeshError

# Tessellation: enough for smooth contacts and exact-enough volumes (<1 % off the ideal solid) while
# keeping each mesh at a few hundred to ~2k faces, so the shipped library stays small and physics fast.
ROUND_SECTIONS = 40  # around the axis of revolved shapes and cylinders
SPHERE_SUBDIVISIONS = 3  # icosphere: 1280 faces
LOBE_SUBDIVISIONS = 2  # icosphere per lobe of a non-convex blob: 320 faces


class Shape(NamedTuple):
    """What a family function returns: (collision mesh, visual mesh or None, MuJoCo primitive or None)."""

    collision: trimesh.Trimesh
    visual: trimesh.Trimesh | None = None
    primitive: dict[str, Any] | None = None


FamilyFn = Callable[[dict[str, Any], np.random.Generator], Shape]


# ----------------------------------------------------------------------------------------------- helpers


def _get(params: dict[str, Any], family: str, name: str, positive: bool = True) -> float:
    """Parameter `name` of `family` as a float, with an error naming it when missing or invalid."""
    if name not in params:
        raise InputError(f"family {family!r}: parameter {name!r} is missing; give it in metres (or as a ratio)")
    value = float(params[name])
    if not np.isfinite(value) or (positive and value <= 0):
        raise InputError(f"family {family!r}: parameter {name}={params[name]!r} must be a positive finite number")
    return value


def _require(cond: bool, family: str, message: str) -> None:
    if not cond:
        raise InputError(f"family {family!r}: {message}")


def _finish(mesh: trimesh.Trimesh, family: str) -> trimesh.Trimesh:
    """Merge duplicate vertices, orient outward, and check the result is one closed solid."""
    mesh = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces), process=True)
    mesh.merge_vertices()
    mesh.remove_unreferenced_vertices()
    if mesh.is_watertight and mesh.volume < 0:
        mesh.invert()
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
        raise MeshError(f"family {family!r}: generated mesh is not a closed solid; check the parameters' ratios")
    if mesh.body_count != 1:
        raise MeshError(
            f"family {family!r}: generated mesh has {mesh.body_count} separate pieces; parts must overlap"
        )
    return mesh


def _revolve(profile: list[tuple[float, float]], family: str) -> trimesh.Trimesh:
    """Solid of revolution about z of a closed (r, z) profile that starts and ends on the axis."""
    pts = np.asarray(profile, dtype=np.float64)
    _require(pts[0, 0] == 0 and pts[-1, 0] == 0, family, "profile must start and end on the axis (r = 0)")
    _require(bool(np.all(pts[:, 0] >= 0)), family, "profile radii must be non-negative")
    return _finish(creation.revolve(pts, sections=ROUND_SECTIONS), family)


def _spow(x: np.ndarray, e: float) -> np.ndarray:
    """Signed power, the building block of superquadrics."""
    return np.sign(x) * np.abs(x) ** e


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random 4x4 rotation (unit quaternion from four normals)."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return trimesh.transformations.quaternion_matrix(q)  # trimesh quaternions are wxyz too


def _extrude(poly: Polygon, height: float, family: str) -> trimesh.Trimesh:
    _require(poly.is_valid and poly.geom_type == "Polygon", family, "the outline must be one simple polygon")
    return _finish(creation.extrude_polygon(poly, height), family)


def _union(meshes: list[trimesh.Trimesh], family: str) -> trimesh.Trimesh:
    return _finish(trimesh.boolean.union(meshes, engine="manifold"), family)


# ----------------------------------------------------------------------------------------------- primitives


def box(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Box with full edge lengths x, y, z."""
    x, y, z = (_get(params, "box", k) for k in ("x", "y", "z"))
    mesh = _finish(creation.box(extents=(x, y, z)), "box")
    return Shape(mesh, None, {"type": "box", "size": [x / 2, y / 2, z / 2]})


def sphere(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Sphere of the given radius."""
    r = _get(params, "sphere", "radius")
    mesh = _finish(creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=r), "sphere")
    return Shape(mesh, None, {"type": "sphere", "size": [r]})


def ellipsoid(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Ellipsoid with semi-axes a, b, c along x, y, z."""
    a, b, c = (_get(params, "ellipsoid", k) for k in ("a", "b", "c"))
    mesh = creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=1.0)
    mesh.apply_scale((a, b, c))
    return Shape(_finish(mesh, "ellipsoid"), None, {"type": "ellipsoid", "size": [a, b, c]})


def capsule(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Capsule along z: `radius`, `length` = distance between the two hemisphere centres."""
    r, length = _get(params, "capsule", "radius"), _get(params, "capsule", "length")
    mesh = _finish(creation.capsule(height=length, radius=r, count=[24, 16]), "capsule")
    return Shape(mesh, None, {"type": "capsule", "size": [r, length / 2]})


def cylinder(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Cylinder along z with `radius` and full `height`."""
    r, h = _get(params, "cylinder", "radius"), _get(params, "cylinder", "height")
    mesh = _finish(creation.cylinder(radius=r, height=h, sections=ROUND_SECTIONS), "cylinder")
    return Shape(mesh, None, {"type": "cylinder", "size": [r, h / 2]})


# ----------------------------------------------------------------------------------------------- convex


def superquadric(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Superquadric with semi-axes a, b, c and exponents e1 (north-south), e2 (east-west).

    e < 1 is boxy, e = 1 an ellipsoid, 1 < e < 2 pinched; all e <= 2 are convex. An icosphere is mapped
    onto the surface through the spherical-product parametrisation, which keeps it closed.
    """
    f = "superquadric"
    a, b, c, e1, e2 = (_get(params, f, k) for k in ("a", "b", "c", "e1", "e2"))
    _require(e1 <= 2 and e2 <= 2, f, f"exponents e1={e1}, e2={e2} must be <= 2 (larger ones are not convex)")
    sphere_mesh = creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=1.0)
    u = np.asarray(sphere_mesh.vertices)
    eta = np.arcsin(np.clip(u[:, 2], -1.0, 1.0))
    omega = np.arctan2(u[:, 1], u[:, 0])
    ce = _spow(np.cos(eta), e1)
    v = np.stack(
        [a * ce * _spow(np.cos(omega), e2), b * ce * _spow(np.sin(omega), e2), c * _spow(np.sin(eta), e1)], axis=1
    )
    return Shape(_finish(trimesh.Trimesh(v, sphere_mesh.faces, process=False), f))


def convex_blob(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Convex hull of `n_points` random points near an ellipsoid (semi-axes a, b, c), radii shrunk by up to `jitter`."""
    f = "convex_blob"
    a, b, c = (_get(params, f, k) for k in ("a", "b", "c"))
    jitter = _get(params, f, "jitter", positive=False)
    n = int(_get(params, f, "n_points"))
    _require(n >= 5, f, f"n_points={n} must be >= 5 for a solid hull")
    _require(0 <= jitter < 1, f, f"jitter={jitter} must be in [0, 1)")
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = d * np.array([a, b, c]) * (1.0 - jitter * rng.random((n, 1)))
    # A few random points can be nearly coplanar; the ellipsoid's six poles guarantee a solid hull.
    poles = np.array([[a, 0, 0], [-a, 0, 0], [0, b, 0], [0, -b, 0], [0, 0, c], [0, 0, -c]]) * (1 - jitter / 2)
    hull = trimesh.convex.convex_hull(np.vstack([pts, poles]))
    return Shape(_finish(hull, f))


# ----------------------------------------------------------------------------------------------- non-convex


def nonconvex_blob(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Union of `n_lobes` randomly rotated ellipsoids of size ~`radius`, each overlapping an earlier one."""
    f = "nonconvex_blob"
    radius = _get(params, f, "radius")
    spread = _get(params, f, "spread")
    n = int(_get(params, f, "n_lobes"))
    _require(2 <= n <= 6, f, f"n_lobes={n} must be between 2 and 6")
    # Centres closer than the sum of the lobes' smallest semi-axes keep the union one piece.
    _require(0.3 <= spread <= 1.8, f, f"spread={spread} must be in [0.3, 1.8] (x radius; larger splits the lobes)")
    lobes: list[Any] = []
    centres: list[np.ndarray] = []
    radii: list[float] = []
    for k in range(n):
        axes = radius * rng.uniform(0.55, 1.0, size=3)
        if k == 0:
            centre = np.zeros(3)
        else:
            # Place the new lobe at `spread` x radius from an earlier lobe's centre, so they always overlap.
            j = int(rng.integers(0, k))
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            centre = centres[j] + d * spread * min(radii[j], float(axes.min()))
        lobe = creation.icosphere(subdivisions=LOBE_SUBDIVISIONS, radius=1.0)
        lobe.apply_scale(axes)
        T = _random_rotation(rng)
        T[:3, 3] = centre
        lobe.apply_transform(T)
        lobes.append(lobe)
        centres.append(centre)
        radii.append(float(axes.min()))
    return Shape(_union(lobes, f))


def bottle(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Solid bottle: body `radius` x `body_height`, a rounded shoulder of `shoulder_height`, a neck of
    `neck_ratio` x radius and `neck_height`, a chamfered base."""
    f = "bottle"
    r, hb, hs, nr, hn = (_get(params, f, k)
                         for k in ("radius", "body_height", "shoulder_height", "neck_ratio", "neck_height"))
    _require(nr < 0.9, f, f"neck_ratio={nr} must be < 0.9 so the neck is narrower than the body")
    rn = nr * r
    ch = min(0.1 * r, 0.003)  # base chamfer
    prof = [(0.0, 0.0), (r - ch, 0.0), (r, ch), (r, hb)]
    for t in np.linspace(0, 1, 8)[1:]:
        # Cosine shoulder: tangent to the body and to the neck.
        prof.append((rn + (r - rn) * 0.5 * (1 + np.cos(np.pi * t)), hb + hs * t))
    top = hb + hs + hn
    lip = min(0.15 * rn, 0.002)
    prof += [(rn, top - lip), (rn - lip, top), (0.0, top)]
    return Shape(_revolve(prof, f))


def cup(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Open tapered cup with real walls: `radius_top` (outer rim), `taper` (bottom/top radius ratio),
    `height`, `wall` thickness and `base` thickness."""
    f = "cup"
    rt, taper, h, wall, base = (_get(params, f, k) for k in ("radius_top", "taper", "height", "wall", "base"))
    _require(taper <= 1.2, f, f"taper={taper} must be <= 1.2")
    rb = taper * rt
    _require(wall < 0.5 * min(rt, rb) and base < 0.5 * h, f, "wall and base must be thinner than half the cup")
    r_in_base = rb + (rt - rb) * base / h - wall
    prof = [(0.0, 0.0), (rb, 0.0), (rt, h), (rt - wall, h), (r_in_base, base), (0.0, base)]
    return Shape(_revolve(prof, f))


def bowl(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Bowl with real walls: rim `radius`, `height`, foot radius `foot_ratio` x radius, `wall` thickness."""
    f = "bowl"
    r, h, fr, wall = (_get(params, f, k) for k in ("radius", "height", "foot_ratio", "wall"))
    _require(fr < 0.9, f, f"foot_ratio={fr} must be < 0.9")
    _require(wall < 0.3 * h and wall < 0.5 * fr * r, f, f"wall={wall} must be < 0.3 x height and < 0.5 x foot radius")
    foot = fr * r
    base = 1.3 * wall
    th = np.linspace(0, np.pi / 2, 10)
    outer = [(foot + (r - foot) * np.sin(t), h * (1 - np.cos(t))) for t in th]
    foot_in = foot - wall
    inner = [(foot_in + (r - wall - foot_in) * np.sin(t), base + (h - base) * (1 - np.cos(t))) for t in th[::-1]]
    prof = [(0.0, 0.0), *outer, *inner, (0.0, base)]
    return Shape(_revolve(prof, f))


def mug(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Straight mug (`radius`, `height`, `wall`, `base`) with a D-shaped handle: a torus of major radius
    `handle_radius` and tube radius `handle_thickness`, clipped inside the wall and unioned with the body."""
    f = "mug"
    r, h, wall, base, hr, ht = (
        _get(params, f, k) for k in ("radius", "height", "wall", "base", "handle_radius", "handle_thickness")
    )
    _require(wall < 0.4 * r and base < 0.4 * h, f, "wall and base must be thinner than the mug")
    _require(hr + ht < 0.5 * h - 0.003, f, f"handle_radius + handle_thickness must be < height/2 - 3 mm (height={h})")
    _require(ht < 0.6 * hr, f, "handle_thickness must be < 0.6 x handle_radius")
    body = _revolve([(0.0, 0.0), (r, 0.0), (r, h), (r - wall, h), (r - wall, base), (0.0, base)], f)
    ring = creation.torus(hr, ht, major_sections=32, minor_sections=12)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))  # ring in the xz plane
    ring.apply_translation([r - 0.3 * hr, 0.0, 0.5 * h])
    # Keep only the part outside the mid-wall, so no handle pokes into the cavity; the cut face lies inside
    # the wall and disappears in the union.
    x0 = r - 0.5 * wall
    span = 2 * (hr + ht) + r
    clip = creation.box(extents=(span, 4 * ht, h), transform=trimesh.transformations.translation_matrix(
        [x0 + span / 2, 0.0, 0.5 * h]))
    handle = trimesh.boolean.intersection([ring, clip], engine="manifold")
    return Shape(_union([body, handle], f))


def torus(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Ring lying in the xy plane: `major_radius` (centre of the tube) and `minor_radius` (tube)."""
    f = "torus"
    R, rr = _get(params, f, "major_radius"), _get(params, f, "minor_radius")
    _require(rr < 0.8 * R, f, f"minor_radius={rr} must be < 0.8 x major_radius={R} (the hole must stay open)")
    return Shape(_finish(creation.torus(R, rr, major_sections=32, minor_sections=12), f))


def l_prism(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """L-shaped prism: arms `length_a` (x) and `length_b` (y), both `bar` wide, extruded `height` along z."""
    f = "l_prism"
    la, lb, bar, h = (_get(params, f, k) for k in ("length_a", "length_b", "bar", "height"))
    _require(bar < 0.8 * min(la, lb), f, f"bar={bar} must be < 0.8 x the shorter arm")
    poly = unary_union([shapely_box(0, 0, la, bar), shapely_box(0, 0, bar, lb)])
    return Shape(_extrude(poly, h, f))


def t_prism(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """T-shaped prism: top bar `length_a` long, stem `length_b` long, both `bar` wide, extruded `height`."""
    f = "t_prism"
    la, lb, bar, h = (_get(params, f, k) for k in ("length_a", "length_b", "bar", "height"))
    _require(bar < 0.8 * min(la, lb), f, f"bar={bar} must be < 0.8 x the shorter arm")
    poly = unary_union([shapely_box(-la / 2, lb - bar, la / 2, lb), shapely_box(-bar / 2, 0, bar / 2, lb)])
    return Shape(_extrude(poly, h, f))


def u_prism(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """U-shaped prism: `width` across, arms `length` long, all `bar` wide, extruded `height`."""
    f = "u_prism"
    w, length, bar, h = (_get(params, f, k) for k in ("width", "length", "bar", "height"))
    _require(2.5 * bar < w and bar < 0.8 * length, f, f"bar={bar} must be < width/2.5 and < 0.8 x length")
    poly = unary_union(
        [shapely_box(0, 0, w, bar), shapely_box(0, 0, bar, length), shapely_box(w - bar, 0, w, length)]
    )
    return Shape(_extrude(poly, h, f))


def star_prism(params: dict[str, Any], rng: np.random.Generator) -> Shape:
    """Star prism: `n_points` tips at `radius`, valleys at `inner_ratio` x radius, each vertex radius jittered
    by up to `irregularity` (the seed's part of the shape), extruded `height`."""
    f = "star_prism"
    r, ir, h = (_get(params, f, k) for k in ("radius", "inner_ratio", "height"))
    irr = _get(params, f, "irregularity", positive=False)
    n = int(_get(params, f, "n_points"))
    _require(3 <= n <= 12, f, f"n_points={n} must be between 3 and 12")
    _require(0.2 <= ir < 0.9 and 0 <= irr < 0.3, f, "inner_ratio must be in [0.2, 0.9) and irregularity in [0, 0.3)")
    ang = np.arange(2 * n) * np.pi / n
    rad = np.where(np.arange(2 * n) % 2 == 0, r, ir * r) * (1 - irr * rng.random(2 * n))
    poly = Polygon(np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1))
    return Shape(_extrude(poly, h, f))


# ----------------------------------------------------------------------------------------------- registry

FAMILIES: dict[str, FamilyFn] = {
    "box": box,
    "sphere": sphere,
    "ellipsoid": ellipsoid,
    "capsule": capsule,
    "cylinder": cylinder,
    "superquadric": superquadric,
    "convex_blob": convex_blob,
    "nonconvex_blob": nonconvex_blob,
    "bottle": bottle,
    "cup": cup,
    "bowl": bowl,
    "mug": mug,
    "torus": torus,
    "l_prism": l_prism,
    "t_prism": t_prism,
    "u_prism": u_prism,
    "star_prism": star_prism,
}


def make_shape(family: str, params: dict[str, Any], seed: int) -> Shape:
    """The shape of `family` with `params`, its random parts drawn from a generator seeded with `seed`."""
    try:
        fn = FAMILIES[family]
    except KeyError:
        raise InputError(f"unknown object family {family!r}; choose one of {', '.join(FAMILIES)}") from None
    return fn(dict(params), np.random.default_rng(int(seed)))
