"""Repair of an imported surface into a watertight, outward-wound solid (metres), and its decimation.

The ladder (`repair_surface`), each rung reported in the object's `repairs` list:

1. simple repair (trimesh): merge duplicate vertices (ignoring UV seams and normals), drop degenerate
   and duplicate faces, close holes whose patch is small against the surface, make winding and
   normals consistent and outward, unite overlapping closed bodies;
2. `repair="auto"` only, for what simple repair cannot close (non-manifold edges, large openings,
   a non-orientable surface): MeshFix (pymeshfix), kept only if it preserves the shape (bounding box
   within 2 %, surface area within 10 %), since MeshFix drops whatever it cannot mend;
3. then a watertight voxel remesh: the surface is voxelised at `remesh_resolution` (64) voxels along its
   largest extent, enclosed space is filled, and marching cubes gives the new surface. An open cup
   stays open (its cavity is connected to the outside, so it is not filled) with walls about one
   voxel thick; a closed-but-leaky mesh becomes solid. Mass comes from this volume: the surface lies
   within one voxel (about 1.6 % of the object's size) of the original, so for thin walls the
   volume is an estimate, said in the repair note;
4. `convex_hull_fallback`: the convex hull, when everything above failed.

Zero-volume (flat) and NaN inputs are rejected whatever the mode: there is no solid to recover.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from collections.abc import Iterator

import numpy as np
import trimesh

from simgrasp.assets.import_config import ImportConfig
from simgrasp.core.errors import MeshError

log = logging.getLogger(__name__)

# MeshFix's result is kept only if it keeps the shape: it deletes what it cannot mend.
MESHFIX_MAX_EXTENT_CHANGE = 0.02
MESHFIX_MAX_AREA_CHANGE = 0.10
_OPEN_SURFACE_WORDS = ("non-manifold", "not watertight")


def check_finite(mesh: trimesh.Trimesh, what: str) -> None:
    """MeshError ("NaN vertices") if any vertex is NaN or infinite."""
    bad = ~np.isfinite(np.asarray(mesh.vertices)).all(axis=1)
    if bad.any():
        raise MeshError(f"NaN vertices: {what} has {int(bad.sum())} vertex(es) with NaN or infinite coordinates; "
                        "fix the export")


def _check_flat(mesh: trimesh.Trimesh, what: str, cfg: ImportConfig) -> None:
    v = np.asarray(mesh.vertices, dtype=np.float64)
    v = v - v.mean(axis=0)
    sv = np.linalg.svd(v, compute_uv=False) if len(v) >= 3 else np.zeros(3)
    if len(sv) < 3 or sv[0] <= 0 or sv[2] / sv[0] < cfg.flat_ratio:
        raise MeshError(f"zero volume: {what} is flat (all vertices on a plane or a line); a graspable "
                        "object needs a closed solid")


def _boundary_loop_areas(mesh: trimesh.Trimesh) -> list[tuple[int, float]]:
    """(edge count, fan-patch area) of each open boundary loop of a manifold mesh."""
    out = []
    for ent in mesh.outline().entities:
        pts = np.asarray(mesh.vertices)[ent.points]
        c = pts.mean(axis=0)
        area = 0.5 * np.linalg.norm(np.cross(pts[:-1] - c, pts[1:] - c), axis=1).sum()
        out.append((len(ent.points) - 1, float(area)))
    return out


def clean(mesh: trimesh.Trimesh, what: str, cfg: ImportConfig, notes: list[str]) -> trimesh.Trimesh:
    """Merged vertices, no degenerate or duplicate faces; MeshError for empty, NaN or flat input."""
    if len(mesh.faces) == 0:
        raise MeshError(f"empty: {what} has no faces")
    check_finite(mesh, what)
    m = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64),
                        process=False)
    nv = len(m.vertices)
    # UV seams and per-face normals split vertices in OBJ/GLB files; geometry only matters here.
    m.merge_vertices(merge_tex=True, merge_norm=True)
    if len(m.vertices) < nv:
        notes.append(f"merged {nv - len(m.vertices)} vertices")
    nf = len(m.faces)
    m.update_faces(m.nondegenerate_faces())
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    if len(m.faces) < nf:
        notes.append(f"removed {nf - len(m.faces)} degenerate/duplicate faces")
    if len(m.faces) == 0:
        raise MeshError(f"zero volume: {what} has only degenerate faces")
    _check_flat(m, what, cfg)
    return m


def _close(m: trimesh.Trimesh, what: str, cfg: ImportConfig, notes: list[str]) -> None:
    """Fill small holes in place; MeshError for non-manifold edges or large openings."""
    _, counts = np.unique(m.edges_sorted, axis=0, return_counts=True)
    n_nonmanifold = int((counts > 2).sum())
    if n_nonmanifold:
        raise MeshError(f"non-manifold: {what} has {n_nonmanifold} edge(s) shared by more than two faces")
    loops = _boundary_loop_areas(m)
    total = float(m.area)
    too_big = [(n, a) for n, a in loops if a > cfg.max_hole_area_fraction * total]
    if too_big:
        n, a = max(too_big, key=lambda t: t[1])
        raise MeshError(f"not watertight: {what} has an opening of {n} edges covering {100 * a / total:.0f}% of its "
                        f"surface (limit {100 * cfg.max_hole_area_fraction:.0f}%)")
    trimesh.repair.fill_holes(m)
    notes.append(f"filled {len(loops)} holes")
    if not m.is_watertight:
        raise MeshError(f"not watertight: {what} still has open edges after filling holes")


def _orient(m: trimesh.Trimesh, what: str, notes: list[str]) -> trimesh.Trimesh:
    """Consistent, outward winding; overlapping closed bodies united."""
    if not m.is_winding_consistent:
        trimesh.repair.fix_winding(m)
        notes.append("fixed winding")
    bodies = m.body_count
    vol_before = m.volume
    trimesh.repair.fix_normals(m, multibody=bodies > 1)
    if np.sign(m.volume) != np.sign(vol_before):
        notes.append("flipped inside-out faces")
    if not m.is_winding_consistent:
        raise MeshError(f"not watertight: {what} cannot be wound consistently (a non-orientable surface)")
    if bodies > 1:
        try:
            union = trimesh.boolean.union(m.split(only_watertight=False), engine="manifold")
            if union.is_watertight and 0 < union.volume < m.volume * (1 - 1e-6):
                notes.append(f"united {bodies} overlapping bodies")
                m = union
        except Exception as exc:  # noqa: BLE001 - keep the bodies as they are; their volumes then add up
            log.debug("%s: union of %d bodies failed: %s", what, bodies, exc)
    return m


def _check_volume(m: trimesh.Trimesh, what: str, cfg: ImportConfig) -> None:
    if m.volume <= cfg.flat_ratio * float(np.prod(m.extents)):
        raise MeshError(f"zero volume: {what} encloses {m.volume:.3g} m^3; a graspable object needs a solid")


def repair(mesh: trimesh.Trimesh, what: str, cfg: ImportConfig) -> tuple[trimesh.Trimesh, list[str]]:
    """Simple repair (rung 1): a watertight, outward-wound copy of `mesh` and the repairs, or MeshError.

    The reason words of MeshError ("empty", "NaN vertices", "zero volume", "non-manifold",
    "not watertight") start the message, so batch reports can be grouped by them.
    """
    notes: list[str] = []
    m = clean(mesh, what, cfg, notes)
    if not m.is_watertight:
        _close(m, what, cfg, notes)
    m = _orient(m, what, notes)
    _check_volume(m, what, cfg)
    return m, notes


@contextlib.contextmanager
def _quiet_stdio() -> Iterator[None]:
    """Silence what C++ code writes to file descriptors 1 and 2 (Python's own streams are flushed first)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def meshfix(mesh: trimesh.Trimesh) -> trimesh.Trimesh | None:
    """MeshFix's watertight version of `mesh` if it keeps the shape, else None (rung 2)."""
    import pymeshfix

    with _quiet_stdio():  # MeshFix prints "could not fix everything" on stdout for every hard mesh
        v, f = pymeshfix.clean_from_arrays(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces))
    if len(f) == 0:
        return None
    out = trimesh.Trimesh(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64), process=False)
    if not out.is_watertight or out.volume <= 0:
        return None
    ext_change = np.abs(out.extents / np.maximum(mesh.extents, 1e-12) - 1.0).max()
    area_change = abs(out.area / max(mesh.area, 1e-12) - 1.0)
    if ext_change > MESHFIX_MAX_EXTENT_CHANGE or area_change > MESHFIX_MAX_AREA_CHANGE:
        return None
    return out


def voxel_remesh(mesh: trimesh.Trimesh, resolution: int) -> trimesh.Trimesh:
    """A watertight surface of the space `mesh` encloses, `resolution` voxels along its largest extent."""
    import open3d as o3d
    from scipy import ndimage
    from skimage.measure import marching_cubes

    pitch = float(mesh.extents.max()) / resolution
    lo, hi = mesh.bounds[0] - 2 * pitch, mesh.bounds[1] + 2 * pitch
    om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices, dtype=np.float64)),
                                   o3d.utility.Vector3iVector(np.asarray(mesh.faces, dtype=np.int32)))
    grid = o3d.geometry.VoxelGrid.create_from_triangle_mesh_within_bounds(om, pitch, lo, hi)
    idx = np.array([v.grid_index for v in grid.get_voxels()], dtype=np.int64)
    occupied = np.zeros(idx.max(axis=0) + 3, dtype=bool)
    occupied[tuple(idx.T)] = True
    solid = np.pad(ndimage.binary_fill_holes(occupied), 1)
    v, f, _, _ = marching_cubes(solid.astype(np.float32), 0.5)
    # Voxel (i, j, k) covers origin + [i, i+1) * pitch; the pad shifted indices by one.
    v = (v - 1 + 0.5) * pitch + np.asarray(grid.origin, dtype=np.float64)
    out = trimesh.Trimesh(v, np.asarray(f, dtype=np.int64), process=False)
    out.merge_vertices()
    if out.volume < 0:
        out.invert()
    return out


def _robust(mesh: trimesh.Trimesh, what: str, cfg: ImportConfig, why: str) -> tuple[trimesh.Trimesh, list[str]]:
    """Rungs 2 and 3 for a surface simple repair could not close (`why`: its reason)."""
    notes: list[str] = []
    m = clean(mesh, what, cfg, notes)
    fixed = meshfix(m)
    if fixed is not None:
        out, note = fixed, f"{why}: closed by MeshFix"
    else:
        out = voxel_remesh(m, cfg.remesh_resolution)
        note = (f"{why}: voxel remesh at {cfg.remesh_resolution} voxels across (mass from the remeshed volume, "
                f"surface within {1000 * float(m.extents.max()) / cfg.remesh_resolution:.2g} mm)")
        out, simp = simplify(out, what, cfg)
        if simp:
            note += f"; {simp}"
    out = _orient(out, what, [])
    if not out.is_watertight:
        raise MeshError(f"not watertight: {what} stays open after MeshFix and a voxel remesh")
    _check_volume(out, what, cfg)
    return out, notes + [note]


def repair_surface(mesh: trimesh.Trimesh, what: str, cfg: ImportConfig) -> tuple[trimesh.Trimesh, list[str]]:
    """The repair ladder of the module docstring, then decimation to the face budget."""
    try:
        m, notes = repair(mesh, what, cfg)
    except MeshError as exc:
        text = str(exc)
        if not text.startswith(_OPEN_SURFACE_WORDS):
            raise
        why = text.split(":")[0]
        m, notes = None, []
        if cfg.repair == "auto":
            try:
                m, notes = _robust(mesh, what, cfg, why)
            except MeshError as robust_exc:
                text = str(robust_exc)
        if m is None:
            hull = mesh.convex_hull
            if not cfg.convex_hull_fallback or not hull.is_watertight or hull.volume <= 0:
                hint = "" if cfg.repair == "auto" else "; pass --repair auto (MeshFix, voxel remesh)"
                raise MeshError(f"{text}{hint}, or --convex-hull-fallback") from None
            return hull, [f"replaced by its convex hull ({why}; convex_hull_fallback)"]
        return m, notes
    m, note = simplify(m, what, cfg)  # type: ignore[arg-type]  # m is a mesh on this path (None returns earlier)
    return m, notes + ([note] if note else [])


def simplify(mesh: trimesh.Trimesh, what: str, cfg: ImportConfig) -> tuple[trimesh.Trimesh, str | None]:
    """Decimate a collision mesh above the face budget; keep it when decimation breaks it."""
    if len(mesh.faces) <= cfg.max_collision_faces:
        return mesh, None
    try:
        s = mesh.simplify_quadric_decimation(face_count=cfg.max_collision_faces)
    except ImportError:  # fast-simplification missing: correct, only slower downstream
        return mesh, f"not simplified ({len(mesh.faces)} faces; install fast-simplification)"
    except Exception as exc:  # noqa: BLE001 - decimation is an optimisation; the full mesh is correct
        return mesh, f"not simplified ({type(exc).__name__}: {exc})"
    how = ""
    try:
        s, _ = repair(s, what, cfg)
    except MeshError as exc:
        # Quadric decimation can pinch a few edges together; MeshFix mends that without moving the shape.
        fixed = meshfix(s) if cfg.repair == "auto" else None
        if fixed is None:
            return mesh, f"kept {len(mesh.faces)} faces (decimation broke the mesh: {exc})"
        s, how = fixed, ", mended by MeshFix"
    change = abs(s.volume - mesh.volume) / mesh.volume
    if change > cfg.max_simplify_volume_change:
        return mesh, f"kept {len(mesh.faces)} faces (decimation changed volume by {100 * change:.1f}%)"
    return s, f"collision simplified {len(mesh.faces)} -> {len(s.faces)} faces{how}"
