"""SceneSpec: a scene as plain data (objects from a library, their poses and materials).

World frame: origin at the centre of the table top, z up; the table top is the plane z = 0.
Object `i` of a spec is, everywhere in simgrasp, object id `i` (GraspGroup column 16, point-cloud
object ids, segmentation); MuJoCo names its body `obj_{i}`, its free joint `obj_{i}_free` and its
geoms `obj_{i}_g{k}`. The table geom is `table`. Point-cloud id -1 means table/background.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from simgrasp.core.errors import InputError


@dataclass(frozen=True)
class SceneObject:
    """One object instance: a library object placed at a pose (object frame = its COM frame)."""

    name: str  # library object name
    pos: tuple[float, float, float]  # world position of the object frame, m
    quat: tuple[float, float, float, float]  # world orientation, wxyz
    friction: float  # sliding friction coefficient of this instance
    mass_kg: float  # mass of this instance (library volume x sampled density)

    @property
    def T_world_object(self) -> np.ndarray:
        from simgrasp.core.transforms import pose_to_T

        return pose_to_T(np.array(self.pos), np.array(self.quat))

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "pos": [float(x) for x in self.pos],
            "quat": [float(x) for x in self.quat],
            "friction": float(self.friction),
            "mass_kg": float(self.mass_kg),
        }

    @staticmethod
    def from_json(d: dict[str, Any]) -> SceneObject:
        return SceneObject(d["name"], tuple(d["pos"]), tuple(d["quat"]), float(d["friction"]), float(d["mass_kg"]))


@dataclass(frozen=True)
class TableSpec:
    size_xy: tuple[float, float] = (0.6, 0.6)  # m, full extents; top surface at z = 0
    thickness: float = 0.05
    friction: float = 0.8


@dataclass(frozen=True)
class SceneSpec:
    """A scene: which objects where. `settled` is True once poses are the rest poses after simulation."""

    scene_id: int
    seed: int
    family: str  # "pile" | "packed" | "bin" | user family
    split: str
    library_hash: str
    objects: tuple[SceneObject, ...]
    table: TableSpec = TableSpec()
    workspace_xy: tuple[float, float, float, float] = (-0.15, 0.15, -0.15, 0.15)  # xmin xmax ymin ymax
    settled: bool = False
    extra: dict[str, Any] = field(default_factory=dict)  # family-specific data (e.g. bin walls)

    def __post_init__(self) -> None:
        if not self.objects:
            raise InputError(f"scene {self.scene_id}: a scene needs at least one object")

    def with_poses(self, poses: list[tuple[np.ndarray, np.ndarray]], settled: bool) -> SceneSpec:
        """A copy with object poses replaced by (pos, quat wxyz) pairs."""
        objs = tuple(
            SceneObject(o.name, tuple(float(x) for x in p), tuple(float(x) for x in q), o.friction, o.mass_kg)  # type: ignore[arg-type]  # tuple() of a 3-/4-vector: mypy cannot see its length
            for o, (p, q) in zip(self.objects, poses)
        )
        return SceneSpec(
            self.scene_id, self.seed, self.family, self.split, self.library_hash, objs, self.table,
            self.workspace_xy, settled, dict(self.extra),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "scene_id": int(self.scene_id),
            "seed": int(self.seed),
            "family": self.family,
            "split": self.split,
            "library_hash": self.library_hash,
            "objects": [o.to_json() for o in self.objects],
            "table": {
                "size_xy": [float(x) for x in self.table.size_xy],
                "thickness": float(self.table.thickness),
                "friction": float(self.table.friction),
            },
            "workspace_xy": [float(x) for x in self.workspace_xy],
            "settled": bool(self.settled),
            "extra": self.extra,
        }

    @staticmethod
    def from_json(d: dict[str, Any]) -> SceneSpec:
        t = d.get("table", {})
        return SceneSpec(
            scene_id=int(d["scene_id"]),
            seed=int(d["seed"]),
            family=d["family"],
            split=d["split"],
            library_hash=d["library_hash"],
            objects=tuple(SceneObject.from_json(o) for o in d["objects"]),
            table=TableSpec(tuple(t.get("size_xy", (0.6, 0.6))), t.get("thickness", 0.05), t.get("friction", 0.8)),
            workspace_xy=tuple(d.get("workspace_xy", (-0.15, 0.15, -0.15, 0.15))),
            settled=bool(d.get("settled", False)),
            extra=d.get("extra", {}),
        )
