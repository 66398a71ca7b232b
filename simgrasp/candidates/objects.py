"""Per-object candidate grids and their scene-independent labels, cached on disk.

`object_candidates` builds one library object's grid in its own (COM) frame: grasp points, views,
rotations, surface samples, and for every (point, view, angle, depth) the grasp-line contacts (width,
too wide, force-closure score; on the exact primitive when the object is one, `simgrasp.candidates.surfaces`)
and the gripper's collision with the object itself (fingers, palm, approach sweep) and emptiness
(target-surface samples in the closing region). None of it depends on the scene, so it is computed once
per (collision mesh, primitive, config, gripper) and stored under `~/.cache/simgrasp/candidates/<key>.npz`
(atomic writes; the key hashes the mesh file, the primitive, the config's object-stage fields (the
analytic version among them), the gripper geometry, the ray engine and the random stream).
"""

from __future__ import annotations

import dataclasses
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from simgrasp.assets.library import Library, ObjectRecord
from simgrasp.assets.objects import load_mesh
from simgrasp.candidates.boxes import box_hits, finger_centres
from simgrasp.candidates.config import CandidateConfig
from simgrasp.candidates.contacts import grasp_line_contacts, ray_engine_name
from simgrasp.candidates.grid import (
    collision_samples,
    dense_surface_sample,
    farthest_point_order,
    view_rotations,
)
from simgrasp.candidates.surfaces import object_surface
from simgrasp.core.errors import DatasetError, MeshError
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.io.atomic import atomic_save_npz_compressed
from simgrasp.io.hashing import sha256_file, sha256_json
from simgrasp.io.meta import config_to_dict

CACHE_VERSION = 3  # the cache file's layout; what the labels mean is CandidateConfig.analytic_version
DEFAULT_CONFIG = CandidateConfig()
DEFAULT_GEOMETRY = GripperGeometry()

@dataclass(frozen=True, eq=False)
class ObjectCandidates:
    """One object's grid in its object frame (p_object) with its scene-independent labels."""

    name: str
    mesh_hash: str  # sha256 of the collision mesh file
    points: np.ndarray  # (P, 3) grasp points on the surface, object frame
    point_normals: np.ndarray  # (P, 3) outward face normals at the points
    views: np.ndarray  # (V, 3) unit view directions (approach = -view)
    angles: np.ndarray  # (A,) in-plane angles, rad
    depths: np.ndarray  # (D,) m
    R_object_grasp: np.ndarray  # (V, A, 3, 3) grasp axes in the object frame
    samples_fine: np.ndarray  # (Nf, 3) surface samples about sample_spacing apart, plus sharp features
    samples_coarse: np.ndarray  # (Nc, 3) the same at coarse_spacing (palm tests)
    width: np.ndarray  # (P, V, A, D) float32, label opening, m
    contact_width: np.ndarray  # (P, V, A, D) float32, contact distance, m; NaN: no contact or too wide
    too_wide: np.ndarray  # (P, V, A, D) bool
    empty: np.ndarray  # (P, V, A, D) bool: < empty_min_points target samples in the closing region
    fc_score: np.ndarray  # (P, V, A, D) float32: smallest mu with force closure, NaN: none
    collides: np.ndarray  # (P, V, A, D) bool: the gripper at the grasp pose meets the object itself
    collides_path: np.ndarray  # (P, V, A, D) bool: the approach sweep (final pose included) meets it
    closing_count: np.ndarray  # (P, V, A, D) int32: target samples in the closing region
    mesh: trimesh.Trimesh | None = field(default=None, repr=False)  # collision mesh (not cached)

    @property
    def grid_shape(self) -> tuple[int, int, int, int]:
        p, v, a, d = self.width.shape
        return p, v, a, d

    @property
    def n_candidates(self) -> int:
        return int(np.prod(self.grid_shape))


def cache_dir(config: CandidateConfig) -> Path:
    if config.cache_dir:
        return Path(config.cache_dir)
    base = os.environ.get("SIMGRASP_CACHE")
    return (Path(base) if base else Path.home() / ".cache" / "simgrasp") / "candidates"


def _rng_tag(rng: np.random.Generator | None) -> str:
    if rng is None:
        return "canonical"
    return sha256_json(config_to_dict(rng.bit_generator.state))  # a given stream: key on its state


def object_rng(mesh_hash: str, config: CandidateConfig) -> np.random.Generator:
    """The canonical per-object generator: from config.seed and the mesh hash, never from a scene."""
    ss = np.random.SeedSequence([int(config.seed), *np.frombuffer(bytes.fromhex(mesh_hash[:32]), dtype=np.uint32)])
    return np.random.default_rng(ss)


def mesh_file_hash(library: Library, record: ObjectRecord) -> str:
    h = library.files.get(record.collision_mesh)
    if h:
        return h
    p = library.path(record.collision_mesh)
    if not p.is_file():
        raise DatasetError(f"library {library.root}: object {record.name} has no collision mesh {p}; rebuild it")
    return sha256_file(p)


def object_candidates(
    record: ObjectRecord,
    library: Library,
    config: CandidateConfig = DEFAULT_CONFIG,
    rng: np.random.Generator | None = None,
    geometry: GripperGeometry = DEFAULT_GEOMETRY,
) -> ObjectCandidates:
    """The object's grid and object-frame labels (from the cache when present).

    `rng=None` (recommended) uses the canonical stream `object_rng(mesh_hash, config)`, so an object's
    grid is the same in every scene and is computed once; a given `rng` is consumed and keys the cache.
    """
    mesh_hash = mesh_file_hash(library, record)
    engine = ray_engine_name(config.ray_engine)
    key = sha256_json({
        "version": CACHE_VERSION,
        "mesh": mesh_hash,
        "primitive": record.primitive if config.exact_primitives else None,
        "config": config_to_dict(config.object_stage_key()),
        "gripper": config_to_dict(geometry),
        "engine": engine,
        "rng": _rng_tag(rng),
    })
    path = cache_dir(config) / f"{key}.npz"
    if config.cache and path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
            return _from_arrays(record.name, mesh_hash, arrays)
        except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile):
            pass  # a corrupt or foreign cache file is recomputed and replaced, never trusted
    mesh = load_mesh(library.root, record.collision_mesh)
    oc = compute_object_candidates(mesh, record.name, mesh_hash, config, rng or object_rng(mesh_hash, config),
                                   geometry, engine, primitive=record.primitive)
    if config.cache:
        arrays = {f.name: getattr(oc, f.name) for f in dataclasses.fields(oc)
                  if isinstance(getattr(oc, f.name), np.ndarray)}
        atomic_save_npz_compressed(path, **arrays)
    return oc


def _from_arrays(name: str, mesh_hash: str, arrays: dict[str, np.ndarray]) -> ObjectCandidates:
    return ObjectCandidates(name=name, mesh_hash=mesh_hash, **arrays)  # type: ignore[arg-type]  # ObjectCandidates(**arrays): one dict for fields of several types


def _grasp_points(mesh: trimesh.Trimesh, config: CandidateConfig, rng: np.random.Generator,
                  what: str) -> tuple[np.ndarray, np.ndarray]:
    """(points, normals) of the grid: a farthest-point subsample of a dense surface sample (even,
    deterministic given rng)."""
    spacing = config.point_spacing or max(1e-3, np.sqrt(mesh.area / max(config.n_points, 1)) / 4)
    dense, dense_n = dense_surface_sample(mesh, spacing, rng, what)
    idx = farthest_point_order(dense, config.n_points, rng, min_spacing=config.point_spacing)
    return dense[idx], dense_n[idx]


def _mark_fingers_inside(mesh: trimesh.Trimesh, R: np.ndarray, points: np.ndarray, width: np.ndarray,
                         depths: np.ndarray, too_wide: np.ndarray, collides: np.ndarray, path: np.ndarray,
                         geometry: GripperGeometry, approach_distance: float) -> None:
    """Mark (in place) `collides` / `collides_path` where a finger lies wholly inside the object.

    Fingers can lie inside with no surface sample in them only where the grasp line starts inside the
    object, i.e. too-wide candidates: their finger centres are tested for containment, at the grasp
    pose (collides and path) and `approach_distance` back (path).
    """
    pi, vi, ai, di = np.nonzero(too_wide & ~collides)
    if not len(pi):
        return
    Rg = R[vi, ai]
    for back, flags in ((0.0, (collides, path)), (approach_distance, (path,))):
        c = finger_centres(Rg, points[pi], width[pi, vi, ai, di], depths[di], geometry, back)
        inside = mesh.contains(c.reshape(-1, 3)).reshape(2, -1).any(axis=0)
        for f in flags:
            f[pi[inside], vi[inside], ai[inside], di[inside]] = True


def compute_object_candidates(
    mesh: trimesh.Trimesh,
    name: str,
    mesh_hash: str,
    config: CandidateConfig,
    rng: np.random.Generator,
    geometry: GripperGeometry = DEFAULT_GEOMETRY,
    engine: str = "auto",
    primitive: dict[str, Any] | None = None,
) -> ObjectCandidates:
    """Build the grid and its object-frame labels for `mesh` (object frame), without the cache.

    `primitive` (the library record's MuJoCo primitive) is the surface of the contact search when
    `config.exact_primitives`; sampling, collision and emptiness use the mesh.
    """
    what = f"object {name}"
    if len(mesh.faces) == 0:
        raise MeshError(f"{what}: collision mesh is empty; rebuild the library object")
    engine = ray_engine_name(engine)
    points, point_normals = _grasp_points(mesh, config, rng, what)
    fine, coarse = collision_samples(mesh, config.sample_spacing, config.coarse_spacing, rng, what)

    angles = config.angles
    depths = np.asarray(config.depths)
    views, R = view_rotations(config.n_views, angles)
    P, V, A, D = len(points), len(views), len(angles), len(depths)

    # Contacts on every grasp line: centre t + d*x, direction y (rays in one batch).
    x = R[..., 0]  # (V, A, 3)
    y = R[..., 1]
    centers = points[:, None, None, None, :] + depths[None, None, None, :, None] * x[None, :, :, None, :]
    closing = np.broadcast_to(y[None, :, :, None, :], centers.shape)
    surface = object_surface(mesh, primitive, config.exact_primitives, engine)
    lc = grasp_line_contacts(surface, centers.reshape(-1, 3), closing.reshape(-1, 3), geometry.max_width,
                             config.width_margin, config.friction, config.contact_rule)
    shape = (P, V, A, D)
    # Stored as float32; the box tests use the stored values so cached and fresh labels agree exactly.
    width32 = lc.width.reshape(shape).astype(np.float32)
    width = width32.astype(np.float64)

    # Self-collision and emptiness of all (point, view, angle) at once, the depths side by side.
    Rk = np.broadcast_to(R[None], (P, V, A, 3, 3)).reshape(-1, 3, 3)
    ok = np.broadcast_to(points[:, None, None, :], (P, V, A, 3)).reshape(-1, 3)
    group = np.broadcast_to(np.arange(V * A).reshape(1, V, A), (P, V, A)).reshape(-1)
    hits = box_hits(Rk, ok, width.reshape(-1, D), depths, geometry, config.approach_distance, fine, coarse,
                    count_closing=True, group=group)
    collides = hits.collides.reshape(shape)
    path = hits.collides_path.reshape(shape)
    count = hits.closing_count.reshape(shape)  # type: ignore[union-attr]  # closing_count is set when counts are requested (here)
    too_wide = lc.too_wide.reshape(shape)
    _mark_fingers_inside(mesh, R, points, width, depths, too_wide, collides, path, geometry,
                         config.approach_distance)
    return ObjectCandidates(
        name=name,
        mesh_hash=mesh_hash,
        points=points,
        point_normals=point_normals,
        views=views,
        angles=angles,
        depths=depths,
        R_object_grasp=R,
        samples_fine=fine,
        samples_coarse=coarse,
        width=width32,
        contact_width=lc.contact_width.reshape(shape).astype(np.float32),
        too_wide=too_wide,
        empty=count < config.empty_min_points,
        fc_score=lc.fc_score.reshape(shape).astype(np.float32),
        collides=collides,
        collides_path=path,
        closing_count=count,
        mesh=mesh,
    )


def describe(oc: ObjectCandidates) -> dict[str, Any]:
    """Counts for logs and benchmarks."""
    free = ~(oc.collides | oc.collides_path)
    return {
        "name": oc.name,
        "candidates": oc.n_candidates,
        "collision_free_self": int(free.sum()),
        "force_closed": int(np.isfinite(oc.fc_score).sum()),
        "too_wide": int(oc.too_wide.sum()),
        "empty": int(oc.empty.sum()),
    }
