"""The one gripper-vs-scene collision rule: every judge of a grasp (labels, AP evaluator, trial checks,
oracle) calls it.

The rule: the gripper (its three boxes, `GripperGeometry.finger_boxes`, at the grasp's own width and
depth) collides with the scene when any box, shrunk by `GRAZE` on every side, intersects a scene solid:
an object's collision mesh (posed), the table (the half-space below the top z = 0) or a static box a
family adds (`SceneSpec.extra["walls"]`, the bin's walls). So a graze of less than `GRAZE` (1 mm,
measured into the box; about the contact penetration of a gripper resting on a surface) is allowed, and
anything deeper is a collision. The approach sweep (`collides_path`) is the same boxes extended back
`approach_distance` along -x, shrunk the same way; the pre-grasp pose is the boxes moved back by the
pre-grasp offset. Exact (python-fcl for meshes and walls, closed-form for the plane): the sampled tests
of `simgrasp.candidates.boxes` only find certain collisions faster (a surface sample inside a shrunk
box is a surface point inside it) and leave everything else to `SceneSolids`.

Primitive objects are judged on their exact primitive (the shape MuJoCo simulates); the library's
tessellation of a primitive lies inside it, so a surface sample of it inside a box is still a certain
collision. Other objects are judged on their collision mesh.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.io.labels import LABEL_SEMANTICS
from simgrasp.scenes.spec import SceneSpec

# m: how far a gripper box may reach into a solid without colliding (part of the labels' semantics).
GRAZE = float(LABEL_SEMANTICS["collision_graze_m"])
_MIN_HALF = 1e-5  # m: a box is never shrunk to nothing


def gripper_boxes(geometry: GripperGeometry, width: float, depth: float, approach_distance: float = 0.0,
                  path: bool = False, back: float = 0.0, graze: float = GRAZE) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(centre, half extents)] in the grasp frame of the rule's boxes: fingers and palm at the grasp
    pose moved `back` along -x, or (path=True) their sweep over the `approach_distance` before it; each
    shrunk by `graze` on every side."""
    a = float(approach_distance) if path else 0.0
    out = []
    for c, h in geometry.finger_boxes(width, depth):
        c = c - np.array([float(back) + a / 2, 0.0, 0.0])
        h = np.maximum(h + np.array([a / 2, 0.0, 0.0]) - graze, _MIN_HALF)
        out.append((c, h))
    return out


def plane_hits(R: np.ndarray, t: np.ndarray, centres: np.ndarray, halves: np.ndarray, z: float = 0.0) -> np.ndarray:
    """(...) bool: boxes (grasp-frame centres/half extents, broadcast) at T_world_grasp (R, t) reach below
    the plane z = `z` (exact for boxes against a half-space)."""
    r = R[..., 2, :]  # world z of the grasp axes
    low = t[..., 2] + np.sum(r * centres, axis=-1) - np.sum(np.abs(r) * halves, axis=-1)
    return low < z


def wall_boxes(spec: SceneSpec) -> list[dict[str, Any]]:
    """The scene's static boxes (`extra["walls"]`: centre `pos`, half extents `size`, optional wxyz `quat`)."""
    walls = list(spec.extra.get("walls") or [])
    for k, w in enumerate(walls):
        for f in ("pos", "size"):
            if f not in w or len(w[f]) != 3:
                raise InputError(f"scene {spec.scene_id}: extra['walls'][{k}] needs {f!r} (3 floats, m); "
                                 "regenerate the scene with `simgrasp scenes`")
    return walls


def object_shape(library: Any, name: str, mesh: Any = None) -> Any:
    """What the rule judges of library object `name`: its primitive, else its collision mesh (`mesh`
    when the caller has it loaded)."""
    rec = library.get(name)
    if rec.primitive:
        return dict(rec.primitive)
    if mesh is not None:
        return mesh
    from simgrasp.assets.objects import load_mesh

    return load_mesh(library.root, rec.collision_mesh)


def _fcl_shape(shape: Any, name: str) -> Any:
    import fcl

    if isinstance(shape, dict):
        kind, size = shape.get("type"), [float(x) for x in shape.get("size", ())]
        if kind == "box" and len(size) == 3:
            return fcl.Box(*(2.0 * np.asarray(size)))
        if kind == "sphere" and len(size) >= 1:
            return fcl.Sphere(size[0])
        if kind == "cylinder" and len(size) >= 2:
            return fcl.Cylinder(size[0], 2.0 * size[1])
        if kind == "capsule" and len(size) >= 2:
            return fcl.Capsule(size[0], 2.0 * size[1])
        if kind == "ellipsoid" and len(size) == 3:
            return fcl.Ellipsoid(*size)
        raise InputError(f"library object {name}: primitive {shape!r} is not a box, sphere, cylinder, capsule or "
                         "ellipsoid with MuJoCo's sizes; rebuild the library object")
    bvh = fcl.BVHModel()
    bvh.beginModel(len(shape.vertices), len(shape.faces))
    bvh.addSubModel(np.asarray(shape.vertices, dtype=np.float64), np.asarray(shape.faces, dtype=np.int32))
    bvh.endModel()
    return bvh


class SceneSolids:
    """The scene's solids as the rule tests them: objects' collision meshes and walls in a python-fcl
    broad phase, the table as the plane z = 0. Build once per scene; `collide` is the rule."""

    def __init__(self, spec: SceneSpec, shapes: list[Any], geometry: GripperGeometry | None = None,
                 graze: float = GRAZE):
        """`shapes[i]`: object i's MuJoCo primitive (the library record's dict) or its collision mesh
        (trimesh), in the object frame."""
        import fcl

        from simgrasp.core.transforms import quat_to_mat

        if len(shapes) != len(spec.objects):
            raise InputError(f"SceneSolids: {len(shapes)} shapes for {len(spec.objects)} objects")
        self.spec, self.geometry, self.graze = spec, geometry or GripperGeometry(), float(graze)
        objs = []
        for o, shape in zip(spec.objects, shapes):
            T = o.T_world_object
            objs.append(fcl.CollisionObject(_fcl_shape(shape, o.name),
                                            fcl.Transform(T[:3, :3].copy(), T[:3, 3].copy())))
        for w in wall_boxes(spec):
            R = quat_to_mat(np.asarray(w.get("quat", (1.0, 0.0, 0.0, 0.0)), dtype=np.float64))
            objs.append(fcl.CollisionObject(fcl.Box(*(2.0 * np.asarray(w["size"], dtype=np.float64))),
                                            fcl.Transform(R, np.asarray(w["pos"], dtype=np.float64))))
        self._objects = objs
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        self._manager.registerObjects(objs)
        self._manager.setup()
        self._boxes: dict[tuple[float, float, float], Any] = {}

    @staticmethod
    def from_library(spec: SceneSpec, library: Any, geometry: GripperGeometry | None = None,
                     graze: float = GRAZE) -> SceneSolids:
        """The solids of `spec` with its objects' shapes from `library` (a `Library`)."""
        return SceneSolids(spec, [object_shape(library, o.name) for o in spec.objects], geometry, graze)

    def _box(self, half: np.ndarray) -> Any:
        import fcl

        key = tuple(np.round(half, 12).tolist())
        if key not in self._boxes:
            self._boxes[key] = fcl.CollisionObject(fcl.Box(*(2.0 * half)), fcl.Transform())  # type: ignore[arg-type]
        return self._boxes[key]

    def _hits_solid(self, R: np.ndarray, t: np.ndarray, boxes) -> bool:
        import fcl

        for c, h in boxes:
            obj = self._box(h)
            obj.setTransform(fcl.Transform(R, R @ c + t))
            data = fcl.CollisionData(request=fcl.CollisionRequest())
            self._manager.collide(obj, data, fcl.defaultCollisionCallback)
            if data.result.is_collision:
                return True
        return False

    def collide(self, rotation: np.ndarray, translation: np.ndarray, width: np.ndarray, depth: np.ndarray,
                approach_distance: float, back: float = 0.0, rows: np.ndarray | None = None,
                path: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(collides, collides_path) per grasp (T_world_grasp = rotation (N, 3, 3), translation (N, 3);
        width, depth (N,)) by the rule; `back` moves the grasp pose back along -x (the pre-grasp pose).

        `rows` limits the work to those grasps (the others stay False); `path=False` skips the sweep.
        collides implies collides_path.
        """
        g = self.geometry
        n = len(translation)
        c = np.zeros(n, dtype=bool)
        p = np.zeros(n, dtype=bool)
        idx = np.arange(n) if rows is None else np.asarray(rows, dtype=np.int64)
        for k in idx:
            R = np.ascontiguousarray(rotation[k], dtype=np.float64)
            t = np.asarray(translation[k], dtype=np.float64)
            w, d = float(width[k]), float(depth[k])
            if path:
                sweep = gripper_boxes(g, w, d, approach_distance, True, back, self.graze)
                if not self._table(R, t, sweep) and not self._hits_solid(R, t, sweep):
                    continue  # the pose's boxes lie inside the sweep's
                p[k] = True
            pose = gripper_boxes(g, w, d, 0.0, False, back, self.graze)
            c[k] = self._table(R, t, pose) or self._hits_solid(R, t, pose)
        p |= c
        return c, p

    def table_collides(self, rotation: np.ndarray, translation: np.ndarray, width: np.ndarray,
                       depth: np.ndarray, back: float = 0.0) -> np.ndarray:
        """(N,) the grasp pose's boxes reach into the table by the rule (the table part of `collide`)."""
        out = np.zeros(len(translation), dtype=bool)
        for k in range(len(translation)):
            pose = gripper_boxes(self.geometry, float(width[k]), float(depth[k]), 0.0, False, back, self.graze)
            out[k] = self._table(np.asarray(rotation[k]), np.asarray(translation[k]), pose)
        return out

    @staticmethod
    def _table(R: np.ndarray, t: np.ndarray, boxes) -> bool:
        cs = np.stack([b[0] for b in boxes])
        hs = np.stack([b[1] for b in boxes])
        return bool(plane_hits(R[None], t[None], cs, hs).any())
