"""MuJoCo models into a Rerun recording: visual geoms once (in their body frames), body poses per time.

Every body with a visible geom becomes an entity `ROOT/<body>` whose `Transform3D` is its world pose;
its geoms are children `ROOT/<body>/g<k>` with their fixed pose in the body and their geometry (a mesh
from the model's own vertex and face buffers, or a box, sphere, capsule, cylinder, ellipsoid primitive),
in the model's colours. What is drawn is what MuJoCo simulates and renders (groups 0-2: the collision
hulls of mesh objects, group 3, stay hidden unless asked for).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

_GT = mujoco.mjtGeom


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(q_wxyz, dtype=np.float64)
    return np.array([q[1], q[2], q[3], q[0]])


def _body_name(model: mujoco.MjModel, b: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
    return name if name else f"body_{b}"


def visible_geoms(model: mujoco.MjModel, groups: tuple[int, ...] = (0, 1, 2)) -> np.ndarray:
    """Ids of the geoms drawn: in `groups`, not fully transparent, not planes."""
    g = np.arange(model.ngeom)
    keep = np.isin(model.geom_group, groups) & (model.geom_rgba[:, 3] > 0) & (model.geom_type != _GT.mjGEOM_PLANE)
    return g[keep]


def _geom_archetype(rr: Any, model: mujoco.MjModel, g: int) -> Any | None:
    """The Rerun archetype of geom `g` in its own frame (None: a type not drawn)."""
    t, size = int(model.geom_type[g]), model.geom_size[g]
    rgba = (np.clip(model.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
    if t == _GT.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
        return rr.Mesh3D(vertex_positions=model.mesh_vert[v0:v0 + nv], triangle_indices=model.mesh_face[f0:f0 + nf],
                         albedo_factor=rgba)
    if t == _GT.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
    if t == _GT.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(radii=[[size[0]] * 3], colors=[rgba], fill_mode="solid")
    if t == _GT.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
    if t == _GT.mjGEOM_CAPSULE:  # MuJoCo: centred, half-length size[1] along z; Rerun: from 0 to +length
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]], colors=[rgba])
    if t == _GT.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba], fill_mode="solid")
    return None


def log_model(rec: Any, model: mujoco.MjModel, data: mujoco.MjData, root: str,
              groups: tuple[int, ...] = (0, 1, 2)) -> list[int]:
    """Log the visible geoms of `model` (static) and its bodies at `data`'s poses; returns the bodies drawn."""
    import rerun as rr

    bodies: list[int] = []
    for g in visible_geoms(model, groups):
        arch = _geom_archetype(rr, model, int(g))
        if arch is None:
            continue
        b = int(model.geom_bodyid[g])
        if b not in bodies:
            bodies.append(b)
        path = f"{root}/{_body_name(model, b)}/g{int(g)}"
        rec.log(path, rr.Transform3D(translation=model.geom_pos[g], quaternion=_xyzw(model.geom_quat[g])), static=True)
        rec.log(path, arch, static=True)
    log_body_poses(rec, model, data, root, bodies, static=True)
    return bodies


def log_body_poses(rec: Any, model: mujoco.MjModel, data: mujoco.MjData, root: str, bodies: list[int],
                   static: bool = False) -> None:
    """World pose of each body (after mj_kinematics/mj_forward on `data`) as its entity's Transform3D."""
    import rerun as rr

    for b in bodies:
        rec.log(f"{root}/{_body_name(model, b)}",
                rr.Transform3D(translation=data.xpos[b], quaternion=_xyzw(data.xquat[b])), static=static)
