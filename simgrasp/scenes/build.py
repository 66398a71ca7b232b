"""Compiling a SceneSpec to MuJoCo: the one scene compiler every stage uses (settling, rendering, trials).

Owns the MuJoCo model of a scene and its naming contract (see `simgrasp.scenes.spec`):

* options from docs/design.md §6: elliptic cones, impratio 10, timestep 2 ms, implicitfast;
* the table: box geom `table` whose top is the plane z = 0;
* object `i`: body `obj_{i}` with free joint `obj_{i}_free`, explicit inertial (mass of the instance,
  library inertia scaled by the mass ratio), collision geoms `obj_{i}_g{k}` (the exact primitive when the
  library record has one, else one mesh geom per convex hull file), friction of the instance;
* mesh objects also get a non-colliding render geom `obj_{i}_visual` (the watertight collision mesh, geom
  group 2) while their hulls sit in group 3, so depth images show the true surface;
* static walls listed in `spec.extra["walls"]` (bin walls) as geoms `wall_{k}`, and, only on request, the
  temporary drop box of a pile (`spec.extra["drop_box"]`) as geoms `drop_wall_{k}`.

Mesh assets are named by the content hash of their file (`m_<sha256[:16]>`), so a hull used by several
objects is loaded once and an exported MJCF references each mesh file once.
`scene_mjcf_xml` / `write_scene_mjcf` write an MJCF file that opens with `python -m mujoco.viewer`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import mujoco  # simgrasp.scenes.__init__ has chosen the headless GL backend before this import
import numpy as np

from simgrasp.assets.library import Library, ObjectRecord
from simgrasp.core.errors import InputError, SimulationError
from simgrasp.io.atomic import atomic_write_bytes, atomic_write_text
from simgrasp.io.hashing import sha256_file
from simgrasp.scenes.spec import SceneSpec

# docs/design.md §6: settings measured to hold grasps without creep.
TIMESTEP = 0.002
IMPRATIO = 10.0
OBJECT_SOLREF = (0.004, 1.0)  # stiff contacts; 0.004 = 2 x timestep, the smallest MuJoCo keeps unchanged
OBJECT_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
OBJECT_CONDIM = 4  # sliding + torsional friction: resists spinning about the contact normal
TORSIONAL_FRICTION = 0.005  # m; torsional coefficient (MuJoCo's second friction entry)
ROLLING_FRICTION = 0.0001
# The table alone has condim 6 with rolling friction (MuJoCo takes the larger condim and coefficients of
# a contact pair): otherwise a cylinder on its side rolls forever (condim 4 has no rolling resistance)
# and never comes to rest; gripper-object contacts keep condim 4.
TABLE_CONDIM = 6
TABLE_ROLLING_FRICTION = 0.001  # m (rolling resistance torque = this x normal force)
WALL_RGBA = (0.55, 0.6, 0.7, 1.0)
TABLE_RGBA = (0.78, 0.74, 0.68, 1.0)
# Geom groups: 0 = table, walls, primitive objects (collide and render); 2 = mesh objects' render geoms
# (never collide); 3 = mesh objects' convex hulls (collide; hidden in renders, toggle 3 in the viewer).
VISUAL_GROUP = 2
COLLISION_GROUP = 3

# Distinct, colour-blind-friendly object colours (Okabe-Ito + extras), cycled by object index.
_PALETTE = (
    (0.90, 0.62, 0.00), (0.34, 0.71, 0.91), (0.00, 0.62, 0.45), (0.94, 0.89, 0.26),
    (0.00, 0.45, 0.70), (0.84, 0.37, 0.00), (0.80, 0.47, 0.65), (0.60, 0.60, 0.60),
    (0.55, 0.27, 0.07), (0.40, 0.76, 0.65), (0.99, 0.55, 0.38), (0.55, 0.63, 0.80),
    (0.91, 0.54, 0.76), (0.65, 0.85, 0.33), (1.00, 0.85, 0.18), (0.90, 0.77, 0.58),
)

_PRIMITIVES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
}


def object_rgba(i: int) -> tuple[float, float, float, float]:
    """Display colour of object `i` (also used for coloured point clouds)."""
    r, g, b = _PALETTE[i % len(_PALETTE)]
    return (r, g, b, 1.0)


def visual_geom_name(i: int) -> str:
    """The non-colliding render geom of a mesh object (primitives render their collision geom)."""
    return f"obj_{i}_visual"


def body_name(i: int) -> str:
    return f"obj_{i}"


def joint_name(i: int) -> str:
    return f"obj_{i}_free"


def geom_name(i: int, k: int) -> str:
    return f"obj_{i}_g{k}"


def mesh_file_hash(library: Library, relpath: str) -> str:
    """sha256 of a library mesh file (from the manifest when listed there, else hashed now)."""
    digest = library.files.get(relpath)
    if digest is None:
        digest = _hash_path(str(library.path(relpath)))
    return digest


@lru_cache(maxsize=4096)
def _hash_path(path: str) -> str:
    return sha256_file(Path(path))


def mesh_asset_name(digest: str) -> str:
    return f"m_{digest[:16]}"


def _walls(spec: SceneSpec, key: str) -> list[dict[str, Any]]:
    walls = spec.extra.get(key, []) or []
    for k, w in enumerate(walls):
        for f in ("pos", "size"):
            if f not in w or len(w[f]) != 3:
                raise InputError(
                    f"scene {spec.scene_id}: extra[{key!r}][{k}] needs {f!r} (3 floats: centre / half extents, m)"
                )
    return walls


def _empty_mjspec(spec: SceneSpec, offscreen: tuple[int, int]) -> mujoco.MjSpec:
    """A model with the scene's name, solver options, visual settings and key light, and nothing else."""
    ms = mujoco.MjSpec()
    ms.modelname = f"simgrasp_{spec.family}_{spec.scene_id:05d}"
    ms.compiler.degree = False
    ms.compiler.autolimits = True
    opt = ms.option
    opt.timestep = TIMESTEP
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = IMPRATIO
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    ms.visual.global_.offwidth = int(offscreen[0])
    ms.visual.global_.offheight = int(offscreen[1])
    ms.visual.headlight.ambient = [0.35, 0.35, 0.35]
    ms.visual.headlight.diffuse = [0.55, 0.55, 0.55]
    ms.visual.quality.shadowsize = 0  # no shadow maps: faster offscreen renders, depth unaffected
    ms.worldbody.add_light(name="key_light", pos=[0.3, -0.3, 1.2], dir=[-0.25, 0.25, -1.0], castshadow=False)
    return ms


def _add_table(wb: Any, spec: SceneSpec) -> None:
    t = spec.table
    wb.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[t.size_xy[0] / 2, t.size_xy[1] / 2, t.thickness / 2],
        pos=[0.0, 0.0, -t.thickness / 2],
        friction=[t.friction, TORSIONAL_FRICTION, TABLE_ROLLING_FRICTION],
        condim=TABLE_CONDIM,
        solref=list(OBJECT_SOLREF),
        rgba=list(TABLE_RGBA),
    )


def _add_walls(wb: Any, spec: SceneSpec, key: str, prefix: str) -> None:
    """The box walls of `spec.extra[key]` (a bin's "walls", a pile's temporary "drop_box")."""
    for k, w in enumerate(_walls(spec, key)):
        wb.add_geom(
            name=f"{prefix}_{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[float(x) for x in w["size"]],
            pos=[float(x) for x in w["pos"]],
            quat=[float(x) for x in w.get("quat", (1.0, 0.0, 0.0, 0.0))],
            friction=[float(w.get("friction", 0.5)), TORSIONAL_FRICTION, ROLLING_FRICTION],
            condim=OBJECT_CONDIM,
            solref=list(OBJECT_SOLREF),
            rgba=list(WALL_RGBA) if key == "walls" else [0.6, 0.6, 0.9, 0.25],
        )


def _add_object(ms: mujoco.MjSpec, spec: SceneSpec, i: int, library: Library, mesh_files: str,
                meshes_added: set[str]) -> None:
    """Object `i` of `spec` as a free body: its primitive, or its hulls (collision) and surface (cameras)."""
    obj = spec.objects[i]
    rec = library.get(obj.name)
    body = ms.worldbody.add_body(name=body_name(i), pos=list(obj.pos), quat=list(obj.quat))
    body.add_freejoint(name=joint_name(i))
    _set_inertial(body, rec, obj.mass_kg, spec.scene_id, i)
    geom_kw = {
        "friction": [float(obj.friction), TORSIONAL_FRICTION, ROLLING_FRICTION],
        "condim": OBJECT_CONDIM,
        "solref": list(OBJECT_SOLREF),
        "solimp": list(OBJECT_SOLIMP),
        "rgba": list(object_rgba(i)),
        # Mass comes from the explicit inertial; geoms carry none (keeps CoACD inflation out of mass).
        "mass": 0.0,
    }
    if rec.primitive:
        ptype = rec.primitive.get("type")
        if ptype not in _PRIMITIVES:
            raise InputError(
                f"library object {rec.name}: primitive type {ptype!r} is not one of {sorted(_PRIMITIVES)}"
            )
        body.add_geom(name=geom_name(i, 0), type=_PRIMITIVES[ptype], size=_pad3(rec.primitive["size"]), **geom_kw)
        return
    if not rec.hulls:
        raise InputError(f"library object {rec.name}: no hull files and no primitive; rebuild the library")

    def mesh(rel: str) -> str:
        digest = mesh_file_hash(library, rel)
        mname = mesh_asset_name(digest)
        if mname not in meshes_added:
            f = str(library.path(rel)) if mesh_files == "library" else f"{digest}.obj"
            ms.add_mesh(name=mname, file=f, inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX)
            meshes_added.add(mname)
        return mname

    for k, rel in enumerate(rec.hulls):
        body.add_geom(
            name=geom_name(i, k), type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh(rel),
            group=COLLISION_GROUP, **geom_kw,
        )
    # Cameras see the true surface (the collision mesh the analytic labels use), not the CoACD hulls,
    # which inflate thin walls; this geom never collides.
    body.add_geom(
        name=visual_geom_name(i), type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh(rec.collision_mesh),
        group=VISUAL_GROUP, contype=0, conaffinity=0, mass=0.0, rgba=list(object_rgba(i)),
    )


def scene_mjspec(
    spec: SceneSpec,
    library: Library,
    *,
    include_table: bool = True,
    include_walls: bool = True,
    include_drop_box: bool = False,
    mesh_files: str = "library",
    offscreen: tuple[int, int] = (1280, 1024),
) -> mujoco.MjSpec:
    """The MuJoCo model of `spec` as an editable MjSpec (compile with `.compile()`).

    `mesh_files="library"` points mesh assets at the library files (for in-memory use);
    `mesh_files="hashed"` names them `<sha256>.obj` relative to `spec.meshdir` (for exported MJCF, see
    `scene_mjcf_xml`). `include_drop_box` adds the temporary drop walls of a pile (settling only).
    Callers (e.g. the physics trials) may add bodies to the returned MjSpec before compiling.
    """
    if mesh_files not in ("library", "hashed"):
        raise InputError(f"mesh_files={mesh_files!r}: use 'library' or 'hashed'")
    ms = _empty_mjspec(spec, offscreen)
    if include_table:
        _add_table(ms.worldbody, spec)
    if include_walls:
        _add_walls(ms.worldbody, spec, "walls", "wall")
    if include_drop_box:
        _add_walls(ms.worldbody, spec, "drop_box", "drop_wall")
    meshes_added: set[str] = set()
    for i in range(len(spec.objects)):
        _add_object(ms, spec, i, library, mesh_files, meshes_added)
    return ms


def _pad3(size: Sequence[float]) -> list[float]:
    s = [float(x) for x in size]
    return s + [0.0] * (3 - len(s))


def _set_inertial(body: Any, rec: ObjectRecord, mass: float, scene_id: int, i: int) -> None:
    if not (mass > 0 and np.isfinite(mass)):
        raise InputError(f"scene {scene_id}: object {i} ({rec.name}) has mass {mass}; masses must be positive")
    ratio = mass / rec.mass_kg if rec.mass_kg > 0 else 1.0
    I = np.asarray(rec.inertia_kg_m2, dtype=np.float64) * ratio
    body.explicitinertial = True
    body.mass = float(mass)
    body.ipos = [0.0, 0.0, 0.0]  # the object frame is its COM frame
    body.fullinertia = [float(x) for x in I]  # ixx iyy izz ixy ixz iyz: MuJoCo's fullinertia order


def compile_scene(spec: SceneSpec, library: Library, **kwargs: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile `spec` (keyword arguments as `scene_mjspec`) and return (model, data) after mj_forward."""
    ms = scene_mjspec(spec, library, **kwargs)
    try:
        model = ms.compile()
    except Exception as exc:  # MuJoCo raises ValueError with its compiler message
        raise SimulationError(
            f"scene {spec.scene_id} ({spec.family}) does not compile in MuJoCo: {exc}; check the library "
            f"objects {sorted({o.name for o in spec.objects})}"
        ) from exc
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


# --- exported MJCF ---------------------------------------------------------------------------------


def scene_mesh_files(spec: SceneSpec, library: Library) -> dict[str, Path]:
    """{'<sha256>.obj': library file} for every mesh (hulls and render meshes) the scene uses."""
    out: dict[str, Path] = {}
    for obj in spec.objects:
        rec = library.get(obj.name)
        if rec.primitive:
            continue
        for rel in (*rec.hulls, rec.collision_mesh):
            out[f"{mesh_file_hash(library, rel)}.obj"] = library.path(rel)
    return dict(sorted(out.items()))


def export_meshes(spec: SceneSpec, library: Library, mesh_dir: Path) -> list[str]:
    """Copy each hull mesh the scene uses once into `mesh_dir` as `<sha256>.obj` (atomic; existing kept)."""
    mesh_dir = Path(mesh_dir)
    mesh_dir.mkdir(parents=True, exist_ok=True)
    names = []
    for name, src in scene_mesh_files(spec, library).items():
        dst = mesh_dir / name
        if not dst.is_file():
            # Content-addressed: an existing file with this name already holds these bytes.
            atomic_write_bytes(dst, src.read_bytes())
        names.append(name)
    return names


def scene_mjcf_xml(
    spec: SceneSpec, library: Library, mesh_dir_rel: str = "../../meshes", model_dir: Path | None = None
) -> str:
    """MJCF text of `spec` referencing meshes as `<mesh_dir_rel>/<sha256>.obj` (relative to the XML file).

    MuJoCo resolves the meshes while writing, so they must already exist at `model_dir / mesh_dir_rel`
    (`export_meshes` puts them there); `model_dir` is the directory the XML will live in (any directory
    at the same relative position works, e.g. the temporary twin of a shard being written).
    """
    ms = scene_mjspec(spec, library, mesh_files="hashed")
    ms.meshdir = mesh_dir_rel
    if model_dir is None:
        # Without meshes no directory is needed; with meshes we need a place to resolve them.
        if scene_mesh_files(spec, library):
            raise InputError("scene_mjcf_xml: pass model_dir (where the XML goes) when the scene has mesh hulls")
        model_dir = Path(os.getcwd())
    ms.modelfiledir = str(Path(model_dir).resolve()) + os.sep
    try:
        return ms.to_xml()
    except Exception as exc:
        raise SimulationError(
            f"scene {spec.scene_id}: writing MJCF failed ({exc}); are the meshes in {Path(model_dir) / mesh_dir_rel}?"
        ) from exc


def write_scene_mjcf(spec: SceneSpec, library: Library, xml_path: Path, mesh_dir: Path) -> Path:
    """Copy the scene's meshes into `mesh_dir` and write `xml_path` referencing them by relative path."""
    xml_path = Path(xml_path)
    xml_path.parent.mkdir(parents=True, exist_ok=True)
    export_meshes(spec, library, mesh_dir)
    rel = os.path.relpath(Path(mesh_dir).resolve(), xml_path.parent.resolve())
    atomic_write_text(xml_path, scene_mjcf_xml(spec, library, rel, model_dir=xml_path.parent))
    return xml_path


# --- poses and id maps -----------------------------------------------------------------------------


def object_count(model: mujoco.MjModel) -> int:
    """Number of scene objects (bodies named obj_0, obj_1, ... without gaps)."""
    n = 0
    while mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name(n)) >= 0:
        n += 1
    return n


def object_qpos_adr(model: mujoco.MjModel, n: int | None = None) -> np.ndarray:
    """(n,) qpos addresses of the objects' free joints (7 entries each: pos, quat wxyz)."""
    n = object_count(model) if n is None else n
    adr = []
    for i in range(n):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint_name(i))
        if j < 0:
            raise SimulationError(f"model has no joint {joint_name(i)}; was it built by scene_mjspec?")
        adr.append(model.jnt_qposadr[j])
    return np.asarray(adr, dtype=np.int64)


def object_dof_adr(model: mujoco.MjModel, n: int | None = None) -> np.ndarray:
    """(n,) qvel addresses of the objects' free joints (6 entries each: linear world, angular local)."""
    n = object_count(model) if n is None else n
    return np.asarray(
        [model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint_name(i))] for i in range(n)],
        dtype=np.int64,
    )


def object_poses(model: mujoco.MjModel, data: mujoco.MjData) -> list[tuple[np.ndarray, np.ndarray]]:
    """World (pos, quat wxyz) of every object, read from the free joints (quats normalised, w >= 0)."""
    out = []
    for a in object_qpos_adr(model):
        q = np.array(data.qpos[a + 3 : a + 7], dtype=np.float64)
        q /= np.linalg.norm(q)
        if q[0] < 0:
            q = -q
        out.append((np.array(data.qpos[a : a + 3], dtype=np.float64), q))
    return out


def set_object_poses(model: mujoco.MjModel, data: mujoco.MjData, poses: Sequence[tuple[Any, Any]]) -> None:
    """Write (pos, quat wxyz) into the objects' free joints and zero their velocities."""
    for a, d, (p, q) in zip(object_qpos_adr(model), object_dof_adr(model), poses):
        data.qpos[a : a + 3] = p
        data.qpos[a + 3 : a + 7] = q
        data.qvel[d : d + 6] = 0.0


def object_speeds(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """(linear m/s, angular rad/s) speed of every object, each (n,)."""
    dof = object_dof_adr(model)
    v = np.stack([data.qvel[d : d + 6] for d in dof]) if len(dof) else np.zeros((0, 6))
    return np.linalg.norm(v[:, :3], axis=1), np.linalg.norm(v[:, 3:], axis=1)


def geom_object_ids(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom,) int: scene object index of each geom, -1 for table, walls and anything else.

    Found through the geom's body name (`obj_{i}`), so geoms that callers add to an object body count too
    and gripper geoms (other bodies) map to -1.
    """
    out = np.full(model.ngeom, -1, dtype=np.int64)
    body_obj = np.full(model.nbody, -1, dtype=np.int64)
    for b in range(model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or ""
        if name.startswith("obj_") and name[4:].isdigit():
            body_obj[b] = int(name[4:])
    out[:] = body_obj[model.geom_bodyid]
    return out
