"""The built-in grasp planners and `make_planner`, behind `simgrasp.core.planner.Planner`.

A planner is anything with `name` and `plan(observation) -> GraspSet` (world-frame grasps in the
GraspGroup layout, higher score = better); the `Observation` holds one view's sensor data only
(cloud, camera pose, the view's identity). Built in:

* `simgrasp.train.planner.NetworkPlanner`: a trained checkpoint (torch is imported only when one is built);
* `AnalyticPlanner`: antipodal sampling on the OBSERVED cloud, no training (normals from open3d,
  pairs of points with opposing normals within the maximum opening, scored by the antipodal angle,
  an approach chosen whose gripper holds no observed point);
* `RandomPlanner`: random grasps centred on random cloud points (a floor);
* `simgrasp.evaluate.oracle.OraclePlanner`: the scene's ground-truth labels, which it holds itself (the
  evaluation hands them to it, never to the others) - a ceiling and a sanity check;
* `CallablePlanner`: a user's Python callable `f(observation) -> GraspSet | (N, 17) array`;
* `FolderPlanner`: a folder of GraspGroup `.npy` files, one per scene view.

Every planner but the oracle gets the same collision filter on the observed cloud before it is judged
(`simgrasp.evaluate.cloud_filter`). `make_planner("analytic" | "random" | "oracle" | "grasps:FOLDER" |
RUN_DIR | CHECKPOINT)` builds one from the command line's --planner string.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.core.planner import Observation, Planner
from simgrasp.core.rng import derive_seed
from simgrasp.core.vocabulary import scene_dir_name, scene_file_name
from simgrasp.evaluate.cloud_filter import CollisionFilterConfig, FilteredGrasps, filter_planned
from simgrasp.evaluate.oracle import GroundTruthPlanner, OraclePlanner, SceneTruth
from simgrasp.gripper.cloud_check import APPROACH_BACK, CLOUD_VOXEL, points_in_gripper, voxel_mean
from simgrasp.gripper.geometry import GripperGeometry

__all__ = [
    "AnalyticPlanner", "CallablePlanner", "FolderPlanner", "GroundTruthPlanner", "Observation", "OraclePlanner",
    "Planner", "RandomPlanner", "SceneTruth", "describe", "make_planner", "plan_view",
]


def plan_view(planner: Planner, observation: Observation, truth: SceneTruth | None,
              collision_filter: CollisionFilterConfig | None = None) -> FilteredGrasps:
    """A planner's grasps for one view as the evaluation judges them.

    An oracle (`GroundTruthPlanner`) is first told the scene (`truth`) and its grasps are taken as they
    are; every other planner sees the observation only and its grasps pass the cloud collision filter
    (`collision_filter`, default graspnet-baseline's check; `enabled=False` turns it off)."""
    cf = CollisionFilterConfig() if collision_filter is None else collision_filter
    oracle = isinstance(planner, GroundTruthPlanner)
    if oracle:
        if truth is None:
            raise InputError(f"planner {planner.name} reads the ground truth: pass the scene's SceneTruth")
        planner.set_truth(truth)  # type: ignore[attr-defined]  # only an oracle has set_truth (checked above)
    where = f"planner {getattr(planner, 'name', planner)} (scene {observation.scene_id}, view {observation.view})"
    grasps = planner.plan(observation).check(where)  # proper rotations, widths >= 0
    return filter_planned(grasps, observation, cf, exempt=oracle)


def describe(planner: Planner) -> dict[str, Any]:
    """A JSON-ready description of a planner for the results file (its `describe()`, else its name)."""
    d = getattr(planner, "describe", None)
    return d() if callable(d) else {"name": getattr(planner, "name", type(planner).__name__)}


def _item_seed(seed: int, obs: Observation) -> int:
    """Per (scene, view) seed: a planner's output does not depend on the order items are planned in."""
    return derive_seed(int(seed), int(obs.scene_id or 0), int(obs.view or 0))


def _rotations_from_axes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(N, 3, 3) grasp rotations with columns x (approach), y (closing), z = x cross y."""
    return np.stack([x, y, np.cross(x, y)], axis=2)


# --- random -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RandomPlanner:
    """Random grasps at random cloud points: uniform rotation, width and depth (a floor for any metric)."""

    n_grasps: int = 200
    seed: int = 0
    table_z: float = 0.005  # points below this height are the table: not grasp centres
    geometry: GripperGeometry = field(default_factory=GripperGeometry)
    name: str = "random"

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "kind": "random", "n_grasps": self.n_grasps, "seed": self.seed}

    def plan(self, observation: Observation) -> GraspSet:
        from scipy.spatial.transform import Rotation

        rng = np.random.default_rng(_item_seed(self.seed, observation))
        pts = observation.points_world
        pts = pts[pts[:, 2] > self.table_z]
        if len(pts) == 0:
            return GraspSet.empty()
        n = self.n_grasps
        t = pts[rng.integers(0, len(pts), n)]
        R = Rotation.random(n, random_state=rng).as_matrix()
        return GraspSet(rng.uniform(0, 1, n), rng.uniform(0.02, self.geometry.max_width, n),
                        np.full(n, self.geometry.finger_height),
                        rng.choice([0.01, 0.02, 0.03, 0.04], n), R, t, np.full(n, -1))


# --- analytic antipodal baseline --------------------------------------------------------------------


@dataclass(frozen=True)
class AnalyticPlanner:
    """Antipodal grasps on the observed cloud (no training, no ground truth).

    Cloud voxel-downsampled; normals by open3d (`estimate_normals`, oriented towards the camera);
    `n_anchors` random anchor points off the table; for each, partner points within the maximum opening
    whose normals oppose along the contact line. The antipodal angle (the larger of the two angles
    between an inward normal and the contact line) is the analytic quality: a pair passes when it is at
    most `max_angle`, and its score is cos(angle). Each pair gets the grasp line through both contacts;
    approaches perpendicular to it are tried from the most top-down one outwards, and the first whose
    fingers, palm and approach sweep hold no observed point (table included) is kept.
    """

    n_anchors: int = 400
    max_grasps: int = 300
    voxel: float = CLOUD_VOXEL  # m
    normal_radius: float = 0.012  # m, open3d normal estimation radius
    max_angle: float = float(np.arctan(0.8))  # rad: pairs beyond this are not antipodal
    min_width: float = 0.006  # m, contacts closer than this are one surface
    width_margin: float = 0.01  # m added to the contact distance
    depth: float = 0.02  # m, grasp depth (fingertips past the contact line)
    approach_tilts: tuple[float, ...] = (0.0, 0.5, -0.5, 1.0, -1.0)  # rad about the closing axis
    approach_back: float = APPROACH_BACK  # m, approach sweep checked behind the grasp pose
    collision_tolerance: int = 0  # observed points allowed inside the gripper boxes
    table_z: float = 0.005  # m: points below are the table (collision obstacles, not contacts)
    seed: int = 0
    geometry: GripperGeometry = field(default_factory=GripperGeometry)
    name: str = "analytic"

    def describe(self) -> dict[str, Any]:
        from simgrasp.io.meta import config_to_dict

        return {"kind": "analytic-antipodal", **config_to_dict(self)}

    def _normals(self, pts: np.ndarray, camera: np.ndarray) -> np.ndarray:
        import open3d as o3d

        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=self.normal_radius, max_nn=30))
        pcd.orient_normals_towards_camera_location(camera)
        return np.asarray(pcd.normals)

    def plan(self, observation: Observation) -> GraspSet:
        from scipy.spatial import cKDTree

        rng = np.random.default_rng(_item_seed(self.seed, observation))
        cloud = observation.points_world
        if len(cloud) == 0:
            return GraspSet.empty()
        cloud = voxel_mean(cloud, self.voxel)
        normals = self._normals(cloud, observation.camera_position)
        obj = np.nonzero(cloud[:, 2] > self.table_z)[0]
        if len(obj) < 2:
            return GraspSet.empty()
        tree_obj = cKDTree(cloud[obj])
        tree_all = cKDTree(cloud)
        g = self.geometry
        max_w = g.max_width - self.width_margin
        cos_max = np.cos(self.max_angle)
        anchors = obj[rng.permutation(len(obj))[: self.n_anchors]]
        pairs = []
        for a in anchors:
            nb = obj[np.asarray(tree_obj.query_ball_point(cloud[a], max_w), dtype=np.int64)]
            if not len(nb):
                continue
            d = cloud[nb] - cloud[a]
            dist = np.linalg.norm(d, axis=1)
            ok = dist > self.min_width
            nb, d, dist = nb[ok], d[ok], dist[ok]
            u = d / dist[:, None]
            cos_a = -(u @ normals[a])  # the finger at the anchor pushes along +u: inward normal = -n
            cos_b = np.einsum("ij,ij->i", normals[nb], u)  # the other pushes along -u
            worst = np.minimum(cos_a, cos_b)
            good = worst >= cos_max
            if good.any():
                k = np.argmax(np.where(good, worst, -2.0))  # the best partner of this anchor
                pairs.append((a, nb[k], worst[k]))
        if not pairs:
            return GraspSet.empty()
        pairs.sort(key=lambda p: -p[2])
        out_R, out_t, out_w, out_s = [], [], [], []
        for a, b, c in pairs[: self.max_grasps]:
            pa, pb = cloud[a], cloud[b]
            y = (pb - pa) / np.linalg.norm(pb - pa)
            centre = 0.5 * (pa + pb)
            width = min(g.max_width, float(np.linalg.norm(pb - pa)) + self.width_margin)
            R = self._collision_free_rotation(y, centre, width, cloud, tree_all)
            if R is None:
                continue
            out_R.append(R)
            out_t.append(centre - self.depth * R[:, 0])  # the grasp line (t + depth x) through the contacts
            out_w.append(width)
            out_s.append(float(c))
        n = len(out_R)
        if n == 0:
            return GraspSet.empty()
        return GraspSet(np.array(out_s), np.array(out_w), np.full(n, g.finger_height), np.full(n, self.depth),
                        np.array(out_R), np.array(out_t), np.full(n, -1))

    def _collision_free_rotation(self, y: np.ndarray, centre: np.ndarray, width: float, cloud: np.ndarray,
                                 tree) -> np.ndarray | None:
        """The first approach (most top-down first) perpendicular to `y` whose gripper holds no point."""
        down = np.array([0.0, 0.0, -1.0])
        x0 = down - (down @ y) * y
        if np.linalg.norm(x0) < 1e-6:  # closing vertically: approach horizontally
            x0 = np.cross(y, np.array([1.0, 0.0, 0.0]))
            if np.linalg.norm(x0) < 1e-6:
                x0 = np.cross(y, np.array([0.0, 1.0, 0.0]))
        x0 /= np.linalg.norm(x0)
        z0 = np.cross(x0, y)
        g = self.geometry
        reach = g.finger_length + g.palm_depth + self.approach_back + self.depth + 0.5 * g.palm_width
        near = cloud[np.asarray(tree.query_ball_point(centre, reach), dtype=np.int64)]
        for tilt in self.approach_tilts:
            x = np.cos(tilt) * x0 + np.sin(tilt) * z0
            R = _rotations_from_axes(x[None], y[None])[0]
            t = centre - self.depth * x
            q = (near - t) @ R  # grasp-frame coordinates
            if int(points_in_gripper(q, width, self.depth, g, self.approach_back)) <= self.collision_tolerance:
                return R
        return None


# --- user planners ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class CallablePlanner:
    """A user's function `f(observation) -> GraspSet | (N, 17) GraspGroup array` as a planner."""

    fn: Callable[[Observation], Any]
    name: str = "callable"

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "kind": "callable", "callable": getattr(self.fn, "__qualname__", repr(self.fn))}

    def plan(self, observation: Observation) -> GraspSet:
        out = self.fn(observation)
        if isinstance(out, GraspSet):
            return out
        return GraspSet.from_graspgroup_array(np.asarray(out), source=f"planner {self.name}")


@dataclass(frozen=True)
class FolderPlanner:
    """Precomputed grasps: `FOLDER/scene_XXXXX/VVVV.npy` (graspnetAPI's dump layout) or
    `FOLDER/scene_XXXXX_VVVV.npy`, one GraspGroup array per scene view, world frame."""

    folder: Path
    name: str = "grasps"

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "kind": "folder", "folder": str(self.folder)}

    def path_for(self, scene_id: int, view: int) -> Path:
        a = Path(self.folder) / scene_dir_name(scene_id) / f"{view:04d}.npy"
        b = Path(self.folder) / scene_file_name(scene_id, f"_{view:04d}.npy")
        return a if a.is_file() or not b.is_file() else b

    def plan(self, observation: Observation) -> GraspSet:
        from simgrasp.io.grasps import load_graspgroup

        if observation.scene_id is None or observation.view is None:
            raise InputError("the grasps:FOLDER planner needs observations with scene_id and view")
        p = self.path_for(int(observation.scene_id), int(observation.view))
        if not p.is_file():
            raise InputError(
                f"grasps folder {self.folder}: no file for scene {observation.scene_id} view {observation.view}; "
                f"write {p}"
            )
        return load_graspgroup(p)


def make_planner(spec: str, seed: int = 0, name: str | None = None,
                 network: dict[str, Any] | None = None) -> Planner:
    """A planner from its command-line string: analytic | random | oracle | grasps:FOLDER | RUN_DIR.

    network: `NetworkPlanner` keyword arguments (decoding options) for a RUN_DIR; the others ignore it."""
    s = str(spec)
    if s == "analytic":
        return AnalyticPlanner(seed=seed, name=name or "analytic")
    if s == "random":
        return RandomPlanner(seed=seed, name=name or "random")
    if s == "oracle":
        return OraclePlanner(name=name or "oracle")
    if s.startswith("grasps:"):
        folder = Path(s[len("grasps:"):])
        if not folder.is_dir():
            raise InputError(f"--planner {s}: {folder} is not a directory of GraspGroup .npy files")
        return FolderPlanner(folder, name=name or f"grasps:{folder.name}")
    if not Path(s).exists():
        raise InputError(f"--planner {s}: no such run directory or checkpoint; pass a RUN_DIR written by "
                         "`simgrasp train`, or analytic|random|oracle|grasps:FOLDER")
    from simgrasp.train.planner import NetworkPlanner  # torch: only for a network

    return NetworkPlanner(s, name=name, **(network or {}))
