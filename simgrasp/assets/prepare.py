"""From one import source to the meshes an object is written from: units, size check, convex pieces,
repair (`prepare_source`).

Unit rule (when `ImportConfig.scale` is None). Let L be the largest bounding-box extent in file units.
Objects for a 10 cm gripper are 1-50 cm, and each band of L below has exactly one unit that gives a
size a gripper can meet:

    L < 1            metres       (x1)     -> up to 1 m
    1 <= L < 10      centimetres  (x0.01)  -> 1-10 cm (as metres 1-10 m, as mm 1-10 mm: both absurd)
    L >= 10          millimetres  (x0.001) -> 1 cm and more (CAD and many scans export mm)

So a 10-50 cm object written in centimetres (L = 10..50) is read as millimetres (1-5 cm): that case
cannot be told from a 1-5 cm object in mm, and needs `--scale 0.01`. URDF files are metres by their
specification (their `<mesh scale>` does the conversion), so auto detection is not applied to them.
After scaling, an object whose largest extent lies outside [min_extent_m, max_extent_m] is rejected
as "absurd size".

Convex pieces: a URDF's collision geometry or a file made of several closed parts (V-HACD output,
pybullet's duck / teddy / random objects) is often already a set of convex pieces. When every part
is closed and convex (volume within `PIECE_CONVEX_TOLERANCE` of its hull), the parts are the hulls
MuJoCo collides and their union (manifold3d) is the collision mesh: no CoACD run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import trimesh

from simgrasp.assets.import_config import ImportConfig
from simgrasp.assets.meshio import load_mesh_file
from simgrasp.assets.repair import check_finite, repair_surface
from simgrasp.assets.sources import Source
from simgrasp.assets.urdf import geometry_meshes, parse_urdf
from simgrasp.core.errors import MeshError

PIECE_CONVEX_TOLERANCE = 0.02  # a part whose volume is within 2 % of its hull's is taken as convex
MAX_PIECES = 64  # more parts than this are decomposed again (MuJoCo cost per hull)


@dataclass
class Prepared:
    """What `objects.write_object` needs for one source, in metres, not yet recentred."""

    collision: trimesh.Trimesh
    visual: trimesh.Trimesh
    params: dict[str, Any]
    notes: list[str]
    pieces: list[trimesh.Trimesh] | None = None
    timings: dict[str, float] = field(default_factory=dict)


def detect_scale(largest_extent: float) -> tuple[float, str]:
    """(metres per file unit, unit name) for a mesh whose largest extent is `largest_extent` file units."""
    if largest_extent < 1.0:
        return 1.0, "m"
    if largest_extent < 10.0:
        return 0.01, "cm"
    return 0.001, "mm"


def check_size(mesh: trimesh.Trimesh, what: str, cfg: ImportConfig, scale: float, units: str) -> None:
    """MeshError ("absurd size") unless the largest extent lies within the configured bounds."""
    largest = float(mesh.extents.max()) if len(mesh.vertices) else 0.0
    if largest > cfg.max_extent_m or largest < cfg.min_extent_m:
        raise MeshError(
            f"absurd size: {what} is {largest:.4g} m across after scaling x{scale:g} ({units}); objects must be "
            f"{cfg.min_extent_m:g}-{cfg.max_extent_m:g} m: pass --scale (metres per file unit) or fix the file"
        )


def convex_pieces(parts: list[trimesh.Trimesh]) -> list[trimesh.Trimesh] | None:
    """The closed convex parts of `parts` (each split by connectivity), or None unless all of them are."""
    bodies = [b for p in parts for b in p.split(only_watertight=False)]
    if len(bodies) < 2 or len(bodies) > MAX_PIECES:
        return None
    out = []
    for b in bodies:
        b = b.copy()
        b.merge_vertices(merge_tex=True, merge_norm=True)
        if not b.is_watertight:
            return None
        hull = b.convex_hull
        vol = abs(float(b.volume))
        if hull.volume <= 0 or (hull.volume - vol) / hull.volume > PIECE_CONVEX_TOLERANCE:
            return None
        out.append(hull)
    return out


def _with_pieces(raw_parts: list[trimesh.Trimesh], raw: trimesh.Trimesh, what: str,
                 cfg: ImportConfig) -> tuple[trimesh.Trimesh, list[str], list[trimesh.Trimesh] | None]:
    """Collision mesh, repairs and reused convex pieces (None when the parts are not convex pieces)."""
    pieces = convex_pieces(raw_parts) if not cfg.no_reuse_pieces else None
    if pieces is not None:
        try:
            union = trimesh.boolean.union(pieces, engine="manifold")
        except Exception:  # noqa: BLE001 - no union: repair the raw surface like any other mesh
            union = None
        if union is not None and union.is_watertight and union.volume > 0:
            return union, [f"collision = union of its {len(pieces)} convex pieces (reused as hulls)"], pieces
    collision, notes = repair_surface(raw, what, cfg)
    return collision, notes, None


def _prepare_urdf(src: Source, cfg: ImportConfig, timings: dict[str, float]) -> Prepared:
    t0 = time.perf_counter()
    obj = parse_urdf(src.path)
    sets = [(k, g) for k, g in (("collision", obj.collision), ("visual", obj.visual)) if g]
    if not sets:
        raise MeshError(f"empty: URDF {src.path.name} has no <collision> or <visual> geometry")
    given = cfg.metres_per_unit
    scale = given if given is not None else 1.0  # URDF is metres by specification
    params: dict[str, Any] = {"format": "urdf", "scale": scale, "units": "m (URDF)" if given is None else "given"}
    loaded = [(k, geometry_meshes(src.path, g)) for k, g in sets]
    timings["load"] = time.perf_counter() - t0
    visual_parts = loaded[-1][1]
    visual = trimesh.util.concatenate(visual_parts) if len(visual_parts) > 1 else visual_parts[0]
    visual = visual.copy()
    visual.apply_scale(scale)
    first_error: MeshError | None = None
    for kind, parts in loaded:
        what = f"URDF {src.path.name} ({kind} geometry)"
        try:
            parts = [p.copy() for p in parts]
            for p in parts:
                check_finite(p, what)
                p.apply_scale(scale)
            raw = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
            check_size(raw, what, cfg, scale, params["units"])  # type: ignore[arg-type]  # a mesh file loads as a Trimesh (force='mesh')
            t1 = time.perf_counter()
            collision, notes, pieces = _with_pieces(parts, raw, what, cfg)  # type: ignore[arg-type]  # a mesh file loads as a Trimesh (force='mesh')
            timings["repair"] = time.perf_counter() - t1
            if first_error is not None:
                notes.insert(0, f"collision geometry unusable ({first_error}); used visual")
            params["urdf_geometry"] = kind
            return Prepared(collision, visual, params, notes, pieces, timings)
        except MeshError as exc:
            first_error = first_error or exc
    assert first_error is not None
    raise first_error


def prepare_source(src: Source, cfg: ImportConfig, timings: dict[str, float]) -> Prepared:
    """Load, scale, check and repair one mesh or URDF source; MeshError says why it cannot be imported."""
    if src.kind == "urdf":
        return _prepare_urdf(src, cfg, timings)
    t0 = time.perf_counter()
    raw = load_mesh_file(src.path)
    timings["load"] = time.perf_counter() - t0
    what = src.path.name
    if len(raw.faces) == 0:
        raise MeshError(f"empty: {what} has no faces")
    check_finite(raw, what)
    if cfg.metres_per_unit is not None:
        scale, units = cfg.metres_per_unit, "given"
    else:
        scale, units = detect_scale(float(raw.extents.max()))
    params: dict[str, Any] = {"format": src.path.suffix.lower().lstrip("."), "scale": scale, "units": units}
    raw = raw.copy()
    raw.apply_scale(scale)
    check_size(raw, what, cfg, scale, units)
    t1 = time.perf_counter()
    collision, notes, pieces = _with_pieces([raw], raw, what, cfg)
    timings["repair"] = time.perf_counter() - t1
    return Prepared(collision, raw, params, notes, pieces, timings)
