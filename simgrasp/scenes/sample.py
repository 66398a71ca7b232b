"""Sampling scenes of a family as plain data (SceneSpec), before any simulation.

* pile: objects at random orientations stacked above a drop box (walls around the workspace, inset by
  `drop_margin`) recorded in `extra["drop_box"]`; settling drops them, removes the box and settles again
  (VGN's pile procedure).
* bin: the same drop, into a bin whose walls (`extra["walls"]`) stay part of the scene; its inner region
  is `extra["bin_inner_xy"]` (the workspace).
* packed: objects upright in their tallest stable resting pose (trimesh's compute_stable_poses on the
  collision mesh), random yaw, placed where their 2-D footprints (convex hull of the projected mesh,
  grown by `packed_gap`) do not overlap and lie inside the workspace.

Everything random comes from one Generator seeded with the given seed, so `sample_scene(config,
library, scene_id, spec.seed)` reproduces a spec exactly.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.assets.library import Library, ObjectRecord
from simgrasp.assets.objects import load_mesh
from simgrasp.core.errors import InputError
from simgrasp.core.transforms import axis_angle_to_quat, mat_to_quat, quat_mul, quat_to_mat
from simgrasp.scenes.config import SceneConfig
from simgrasp.scenes.spec import SceneObject, SceneSpec, TableSpec


@lru_cache(maxsize=1024)
def _vertices(root: str, relpath: str) -> np.ndarray:
    return np.asarray(load_mesh(Path(root), relpath).vertices, dtype=np.float64)


def object_vertices(library: Library, rec: ObjectRecord) -> np.ndarray:
    """Collision-mesh vertices in the object (COM) frame, cached per process."""
    return _vertices(str(library.root), rec.collision_mesh)


def bounding_radius(library: Library, rec: ObjectRecord) -> float:
    """Radius of the smallest COM-centred sphere holding the object."""
    return float(np.linalg.norm(object_vertices(library, rec), axis=1).max())


@lru_cache(maxsize=1024)
def _upright_rotation(root: str, relpath: str, min_probability: float) -> tuple[tuple[float, ...], ...]:
    import trimesh  # noqa: F401 (loaded already by load_mesh; stable poses live on Trimesh)

    mesh = load_mesh(Path(root), relpath)
    transforms, probs = mesh.compute_stable_poses(center_mass=np.zeros(3), sigma=0.0, n_samples=1)
    if len(transforms) == 0:
        return tuple(map(tuple, np.eye(3)))
    v = np.asarray(mesh.vertices)
    best, best_key = None, None
    for T, p in zip(transforms, probs):
        if p < min_probability and best is not None:
            continue
        z = v @ np.asarray(T)[:3, :3].T
        height = float(z[:, 2].max() - z[:, 2].min())
        # Tallest pose wins ("upright"); ties within 1 mm go to the more probable pose.
        key = (round(height * 1000.0), float(p))
        if best_key is None or key > best_key:
            best, best_key = np.asarray(T)[:3, :3], key
    return tuple(map(tuple, best))  # type: ignore[arg-type]  # best is set in the first iteration (best is None)


def upright_rotation(library: Library, rec: ObjectRecord, min_probability: float) -> np.ndarray:
    """Rotation (3x3, world-from-object) of the object's tallest stable resting pose (cached)."""
    return np.array(_upright_rotation(str(library.root), rec.collision_mesh, float(min_probability)))


def random_quat(rng: np.random.Generator) -> np.ndarray:
    """Uniformly random unit quaternion wxyz (normalised Gaussian 4-vector), w >= 0."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def _choose_objects(config: SceneConfig, library: Library, rng: np.random.Generator) -> list[ObjectRecord]:
    pool = sorted(library.by_split(config.split), key=lambda o: o.name)
    if not pool:
        raise InputError(
            f"library {library.root} has no objects in split {config.split!r} (it has {library.splits}); "
            "set `split` in the scene config"
        )
    n = int(rng.integers(config.n_objects[0], config.n_objects[1] + 1))
    replace = not (config.unique_objects and len(pool) >= n)
    idx = rng.choice(len(pool), size=n, replace=replace)
    return [pool[int(i)] for i in idx]


def _material(config: SceneConfig, rec: ObjectRecord, rng: np.random.Generator) -> tuple[float, float]:
    friction = float(rng.uniform(*config.friction)) if config.friction is not None else float(rec.friction)
    mass = float(rec.volume_m3 * rng.uniform(*config.density)) if config.density is not None else float(rec.mass_kg)
    return friction, mass


def box_walls(inner_xy: tuple[float, float, float, float], height: float, thickness: float) -> list[dict[str, Any]]:
    """Four static boxes (centre `pos`, half extents `size`) enclosing `inner_xy` from z = 0 to `height`."""
    x0, x1, y0, y1 = inner_xy
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    hx, hy, ht, hz = (x1 - x0) / 2, (y1 - y0) / 2, thickness / 2, height / 2
    return [
        {"pos": [x0 - ht, cy, hz], "size": [ht, hy + 2 * ht, hz]},
        {"pos": [x1 + ht, cy, hz], "size": [ht, hy + 2 * ht, hz]},
        {"pos": [cx, y0 - ht, hz], "size": [hx, ht, hz]},
        {"pos": [cx, y1 + ht, hz], "size": [hx, ht, hz]},
    ]


def _drop(config: SceneConfig, library: Library, recs: list[ObjectRecord], inner: tuple[float, ...],
          rng: np.random.Generator) -> list[SceneObject]:
    """Objects at random orientations and xy inside `inner`, each at the lowest height where its bounding
    sphere clears the spheres placed before it (plus a random gap): a compact stack, so objects fall
    little, bounce little and settle fast, and no two start in contact."""
    objs = []
    base = float(rng.uniform(*config.drop_height))
    placed: list[tuple[float, float, float, float]] = []  # x, y, z, r
    for rec in recs:
        r = bounding_radius(library, rec)
        xy = []
        for lo, hi in ((inner[0], inner[1]), (inner[2], inner[3])):
            a, b = lo + r, hi - r
            xy.append(float(rng.uniform(a, b)) if a < b else (lo + hi) / 2)
        gap = float(rng.uniform(*config.drop_gap))
        z = base + r
        for (px, py, pz, pr) in placed:
            reach = r + pr + gap
            d2 = (xy[0] - px) ** 2 + (xy[1] - py) ** 2
            if d2 < reach * reach:
                z = max(z, pz + float(np.sqrt(reach * reach - d2)))
        placed.append((xy[0], xy[1], z, r))
        q = random_quat(rng)
        friction, mass = _material(config, rec, rng)
        objs.append(SceneObject(rec.name, (xy[0], xy[1], z), tuple(float(x) for x in q), friction, mass))  # type: ignore[arg-type]  # tuple() of a quaternion: mypy cannot see its length
    return objs


def _packed(config: SceneConfig, library: Library, recs: list[ObjectRecord], rng: np.random.Generator
            ) -> tuple[list[SceneObject], list[str]]:
    from shapely.affinity import translate
    from shapely.geometry import MultiPoint, box

    ws = config.workspace_xy
    region = box(ws[0], ws[2], ws[1], ws[3])
    placed: list[Any] = []
    objs: list[SceneObject] = []
    skipped: list[str] = []
    for rec in recs:
        R_up = upright_rotation(library, rec, config.packed_min_probability)
        yaw = float(rng.uniform(0.0, 2 * np.pi))
        q = quat_mul(axis_angle_to_quat(np.array([0.0, 0.0, 1.0]), yaw), mat_to_quat(R_up))
        R = quat_to_mat(q)
        v = object_vertices(library, rec) @ R.T
        z = float(-v[:, 2].min()) + 0.001  # 1 mm above the table: no initial penetration
        hull = MultiPoint([tuple(p) for p in v[:, :2]]).convex_hull
        friction, mass = _material(config, rec, rng)
        ok = False
        minx, miny, maxx, maxy = hull.bounds
        for _ in range(config.packed_tries):
            lo_x, hi_x = ws[0] - minx, ws[1] - maxx
            lo_y, hi_y = ws[2] - miny, ws[3] - maxy
            if lo_x > hi_x or lo_y > hi_y:
                break  # footprint larger than the workspace
            x, y = float(rng.uniform(lo_x, hi_x)), float(rng.uniform(lo_y, hi_y))
            fp = translate(hull, x, y)
            grown = fp.buffer(config.packed_gap)
            if region.contains(fp) and not any(grown.intersects(p) for p in placed):
                placed.append(fp)
                objs.append(SceneObject(rec.name, (x, y, z), tuple(float(c) for c in q), friction, mass))  # type: ignore[arg-type]  # tuple() of a quaternion: mypy cannot see its length
                ok = True
                break
        if not ok:
            skipped.append(rec.name)
    return objs, skipped


def sample_scene(config: SceneConfig, library: Library, scene_id: int, seed: int) -> SceneSpec:
    """A scene of `config.family` as plain data (unsettled); deterministic in (config, library, seed)."""
    rng = np.random.default_rng(int(seed))
    recs = _choose_objects(config, library, rng)
    ws = config.workspace_xy
    extra: dict[str, Any] = {}
    if config.family == "pile":
        m = config.drop_margin
        inner = (ws[0] + m, ws[1] - m, ws[2] + m, ws[3] - m)
        extra["drop_box"] = box_walls(inner, config.wall_height, config.wall_thickness)
        objs = _drop(config, library, recs, inner, rng)
    elif config.family == "bin":
        extra["walls"] = box_walls(tuple(ws), config.wall_height, config.wall_thickness)  # type: ignore[arg-type]  # tuple() of a 4-tuple config field loses its length
        extra["bin_inner_xy"] = [float(x) for x in ws]
        objs = _drop(config, library, recs, tuple(ws), rng)
    elif config.family == "packed":
        objs, skipped = _packed(config, library, recs, rng)
        if skipped:
            extra["packed_skipped"] = skipped  # no room left for these; recorded, not silent
        if not objs:
            raise InputError(
                f"scene {scene_id}: no object fits the workspace {list(ws)} upright; enlarge workspace_xy"
            )
    else:  # validated in SceneConfig
        raise InputError(f"unknown scene family {config.family!r}")
    table = TableSpec(tuple(config.table_size_xy), config.table_thickness, config.table_friction)  # type: ignore[arg-type]  # tuple() of a 2-tuple config field loses its length
    return SceneSpec(
        scene_id=int(scene_id), seed=int(seed), family=config.family, split=config.split,
        library_hash=library.hash, objects=tuple(objs), table=table, workspace_xy=tuple(ws),  # type: ignore[arg-type]  # tuple() of a 4-tuple config field loses its length
        settled=False, extra=extra,
    )
