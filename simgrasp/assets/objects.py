"""One library object on disk: meshes in the COM frame, mass properties, collision hulls.

`write_object` is the single path by which both the procedural builder and the mesh importer turn a
watertight mesh into a library object, so every object is made the same way:
the collision mesh is recentred at its centre of mass; mass and inertia come from its true volume and
the density (CoACD inflates thin walls, so the hulls are never used for mass); the hulls are the
exact primitive or the mesh's own convex hull when the shape is convex, CoACD pieces otherwise.

Same bytes on every machine. Floating-point results differ in the last bits between CPUs and BLAS
builds (a centre of mass, an inertia sum), so nothing is written straight from a float computation:
vertices are quantised to the OBJ grid (`OBJ_DECIMALS` = 7 decimals, 0.1 micrometre) *before* the mass
properties, hulls and CoACD input are derived from them, and every derived number in a record is
rounded to `DERIVED_DIGITS` = 10 significant digits, with inertia products below `INERTIA_SNAP` of the
largest moment set to exactly 0 (a symmetric body's products are 0 up to rounding noise of either
sign). Two machines then agree byte for byte unless a value lies within its last bit of a rounding
boundary (about one value in 10^6, see docs/dataset-format.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from simgrasp.assets.decompose import DecompositionConfig, convex_decomposition, decompose_with_fallback
from simgrasp.assets.library import ObjectRecord
from simgrasp.core.errors import MeshError
from simgrasp.io.atomic import atomic_write_text
from simgrasp.io.paths import inside

# A shape whose volume is within this fraction of its convex hull's volume is treated as convex.
CONVEX_VOLUME_TOLERANCE = 0.005
OBJ_DECIMALS = 7  # vertex coordinates written and used, in metres (0.1 micrometre grid)
DERIVED_DIGITS = 10  # significant digits of volume, mass, inertia and extents in a record
INERTIA_SNAP = 1e-9  # inertia entries below this fraction of the largest moment are written as 0


def round_sig(x: float, digits: int = DERIVED_DIGITS) -> float:
    """`x` rounded to `digits` significant digits (correctly rounded through its decimal text); -0 -> 0."""
    return float(f"{float(x):.{digits}g}") + 0.0


def quantize(mesh: trimesh.Trimesh, decimals: int = OBJ_DECIMALS) -> trimesh.Trimesh:
    """A copy of `mesh` whose vertices are exactly the values its OBJ text holds (read back bit for bit)."""
    v = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1)
    q = np.array([float(f"{x + 0.0:.{decimals}f}") for x in v.tolist()], dtype=np.float64).reshape(-1, 3)
    return trimesh.Trimesh(q + 0.0, np.asarray(mesh.faces, dtype=np.int64), process=False)


def rounded_inertia(I: np.ndarray) -> tuple[float, float, float, float, float, float]:
    """(ixx, iyy, izz, ixy, ixz, iyz) with noise-level products snapped to 0 and 10 significant digits."""
    I = np.asarray(I, dtype=np.float64)
    scale = float(np.abs(np.diag(I)).max())
    vals = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    return tuple(0.0 if abs(x) < INERTIA_SNAP * scale else round_sig(x) for x in vals)  # type: ignore[return-value]


def mesh_to_obj_text(mesh: trimesh.Trimesh, digits: int = OBJ_DECIMALS) -> str:
    """Deterministic Wavefront OBJ text (vertices and faces only)."""
    fmt = f"{{:.{digits}f}}"
    lines = ["# simgrasp mesh (metres, object frame)"]
    for v in np.asarray(mesh.vertices, dtype=np.float64):
        lines.append("v " + " ".join(fmt.format(x + 0.0) for x in v))
    for f in np.asarray(mesh.faces, dtype=np.int64) + 1:
        lines.append(f"f {f[0]} {f[1]} {f[2]}")
    return "\n".join(lines) + "\n"


def check_watertight(mesh: trimesh.Trimesh, what: str) -> None:
    """Raise MeshError naming `what` unless the mesh is a closed, consistently wound, positive volume."""
    if len(mesh.faces) == 0:
        raise MeshError(f"{what}: mesh is empty")
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshError(f"{what}: mesh has NaN or infinite vertices")
    if not mesh.is_watertight:
        raise MeshError(f"{what}: mesh is not watertight (holes or non-manifold edges remain after repair)")
    if not mesh.is_winding_consistent:
        raise MeshError(f"{what}: mesh winding is inconsistent")
    if mesh.volume <= 0:
        raise MeshError(f"{what}: mesh has zero or negative volume ({mesh.volume:.3g} m^3)")


def is_convex(mesh: trimesh.Trimesh) -> bool:
    hull = mesh.convex_hull
    return bool(hull.volume > 0 and (hull.volume - mesh.volume) / hull.volume < CONVEX_VOLUME_TOLERANCE)


def write_object(
    root: Path,
    name: str,
    family: str,
    split: str,
    params: dict[str, Any],
    seed: int,
    collision: trimesh.Trimesh,
    density_kg_m3: float,
    friction: float,
    visual: trimesh.Trimesh | None = None,
    primitive: dict[str, Any] | None = None,
    decomposition: DecompositionConfig = DecompositionConfig(),  # noqa: B008 - frozen, a shared default is safe
    cache_dir: Path | None = None,
    source: str | None = None,
    extra: dict[str, Any] | None = None,
    stats: dict[str, float] | None = None,
    pieces: list[trimesh.Trimesh] | None = None,
    time_limit_s: float | None = None,
    report_hulls: bool = False,
) -> ObjectRecord:
    """Write `root/name/{visual,collision,hull_*}.obj` and return the object's record.

    `collision` must be watertight, in metres. Both meshes are shifted so the collision mesh's
    centre of mass is the origin; a `primitive` must already be centred there (its MuJoCo size is
    kept as given). The caller writes the manifest (`library.write_manifest`) once all objects exist.
    `stats`, if given, collects the decomposition's timing (see `decompose.convex_decomposition`).
    `pieces`: convex pieces the input already has (a URDF's or multi-part file's collision parts, in
    the same frame as `collision`), used as the hulls instead of CoACD. `time_limit_s`: CoACD's limit
    per attempt, with the fallback of `decompose.decompose_with_fallback`. `report_hulls`: record how
    the hulls were made in `extra["hulls"]` (imports do; the built-in library's records stay lean).
    """
    check_watertight(collision, f"object {name}")
    com = np.asarray(collision.center_mass, dtype=np.float64)
    if primitive is not None and np.linalg.norm(com) > 1e-6:
        raise MeshError(f"object {name}: a primitive object must be centred at its COM (offset {com})")
    # Everything below is derived from the quantised meshes, i.e. from exactly what the OBJ files hold.
    shifted = collision.copy()
    shifted.apply_translation(-com)
    collision = quantize(shifted)
    if visual is None:
        visual = collision
    else:
        visual = visual.copy()
        visual.apply_translation(-com)
        visual = quantize(visual)

    volume = round_sig(collision.volume)
    mass = round_sig(volume * density_kg_m3)
    I = np.asarray(collision.moment_inertia, dtype=np.float64) * density_kg_m3  # trimesh: unit density, about COM

    hulls, how = _hulls(collision, com, primitive, pieces, decomposition, cache_dir, stats, time_limit_s)
    if not hulls:
        raise MeshError(f"object {name}: convex decomposition returned no hulls")
    if report_hulls:
        extra = {**(extra or {}), "hulls": how}

    hull_paths = _write_meshes(Path(root), name, visual, collision, hulls)
    ext = [float(f"{x:.{OBJ_DECIMALS}f}") for x in collision.extents]
    return ObjectRecord(
        name=name,
        family=family,
        split=split,
        params=dict(params),
        seed=int(seed),
        extents_m=(float(ext[0]), float(ext[1]), float(ext[2])),
        volume_m3=volume,
        density_kg_m3=float(density_kg_m3),
        mass_kg=mass,
        inertia_kg_m2=rounded_inertia(I),
        friction=float(friction),
        visual_mesh=f"{name}/visual.obj",
        collision_mesh=f"{name}/collision.obj",
        hulls=tuple(hull_paths),
        primitive=primitive,
        source=source,
        extra=dict(extra or {}),
    )


def _write_meshes(root: Path, name: str, visual: trimesh.Trimesh, collision: trimesh.Trimesh,
                  hulls: list[trimesh.Trimesh]) -> list[str]:
    """Write the object's OBJ files; returns the hulls' paths relative to `root`."""
    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    for stale in folder.glob("hull_*.obj"):
        stale.unlink()
    atomic_write_text(folder / "visual.obj", mesh_to_obj_text(visual))
    atomic_write_text(folder / "collision.obj", mesh_to_obj_text(collision))
    hull_paths = []
    for k, h in enumerate(hulls):
        rel = f"{name}/hull_{k:03d}.obj"
        atomic_write_text(root / rel, mesh_to_obj_text(h))
        hull_paths.append(rel)
    return hull_paths


def _hulls(collision: trimesh.Trimesh, com: np.ndarray, primitive: dict[str, Any] | None,
           pieces: list[trimesh.Trimesh] | None, decomposition: DecompositionConfig, cache_dir: Path | None,
           stats: dict[str, float] | None, time_limit_s: float | None) -> tuple[list[trimesh.Trimesh], dict[str, Any]]:
    """The convex pieces MuJoCo collides, and how they were made (for the manifest)."""
    if primitive is not None or is_convex(collision):
        return [collision.convex_hull], {"used": "primitive" if primitive is not None else "convex"}
    if pieces:
        shifted = []
        for p in pieces:
            q = p.copy()
            q.apply_translation(-com)
            shifted.append(quantize(q).convex_hull)
        shifted.sort(key=lambda m: tuple(np.round(m.vertices.mean(axis=0), 9)))
        return shifted, {"used": "given-convex-pieces", "pieces": len(shifted)}
    if time_limit_s is None:
        return convex_decomposition(collision, decomposition, cache_dir=cache_dir, stats=stats), {"used": "coacd"}
    return decompose_with_fallback(collision, decomposition, cache_dir=cache_dir, stats=stats,
                                   time_limit_s=time_limit_s)


def load_mesh(library_root: Path, relpath: str) -> trimesh.Trimesh:
    """Load a library mesh file exactly as written (no merging or reordering)."""
    path = inside(library_root, relpath, f"library {library_root}")
    return trimesh.load(path, force="mesh", process=False)  # type: ignore[return-value]  # force='mesh' makes trimesh.load return a Trimesh
