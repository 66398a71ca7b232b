"""Analytic AP exactly as graspnetAPI computes it (docs/design.md §10), on simgrasp's exact geometry.

Per scene view, given a planner's grasps (GraspGroup rows, world frame):

1. widths clipped to [0, max_width];
2. grasp NMS: in descending score order a grasp suppresses every later one that is closer than
   `nms_translation` AND rotated less than `nms_rotation` from it;
3. each grasp is assigned to the object whose surface lies nearest its translation (graspnetAPI's
   closest model point), whatever object id the planner wrote;
4. the best `top_per_object` (10) of each object are kept, then only those scoring at least the
   50th best score of that pool (ties can keep a few more, as graspnetAPI does);
5. quality: -1 if the gripper (fingers and palm at the grasp pose, with the grasp's own width and
   depth) collides with the scene by the one collision rule the labels and the trial checks use
   (`simgrasp.gripper.collision`: boxes shrunk by a 1 mm graze against the objects' meshes, the walls
   and the table, exact), reaches into the table (the same rule's table part, checked in every
   configuration: a grasp inside the table is never a success) or fewer than 10 scene points
   (object surfaces voxel-sampled at 8 mm)
   lie in its closing region; else the smallest mu of {0.2, ..., 1.2} with force closure (fingers
   closing from the grasp's width on the grasp line, by the labels' contact rule, on the exact
   primitive or mesh: `simgrasp.candidates.contacts`), -1 where none;
6. grasps sorted by score; precision@k(mu) = #{top-k with 0 < quality <= mu} / k for k = 1..50, divided
   by k even when fewer grasps exist (missing grasps count as failures);
7. AP = mean over views, k and mu; AP_mu = mean over views and k at one mu.

Differences from graspnetAPI, on purpose (docs/design.md §3): exact normals and contacts (the object's
primitive, else its mesh) instead of its distance-field stencil, and simgrasp's gripper boxes (fixed
6 cm fingers, a real palm) instead of its hard-coded 2 cm finger base, and the contact rule physics
follows ("crossing": a finger's contact may lie past the grasp centre, where the coupled fingers push a
one-sided object); `APConfig.contact_rule = "graspnetapi"` gives graspnetAPI's own rule (each finger
only on its own half of the line) by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.evaluate.config import APConfig
from simgrasp.gripper.cloud_check import voxel_mean
from simgrasp.scenes.spec import SceneSpec

# --- pure protocol steps (numpy only) -----------------------------------------------------------------


def score_order(score: np.ndarray) -> np.ndarray:
    """Indices sorting scores descending; ties keep input order (stable, so results are reproducible)."""
    return np.argsort(-np.asarray(score, dtype=np.float64), kind="stable")


def rotation_distance(R: np.ndarray, R_others: np.ndarray) -> np.ndarray:
    """Angles (rad) between rotation R (3, 3) and each of R_others (N, 3, 3)."""
    c = (np.einsum("ij,nij->n", R, R_others) - 1.0) / 2.0  # trace(R^T R_n)
    return np.arccos(np.clip(c, -1.0, 1.0))


def grasp_nms(grasps: GraspSet, translation_thresh: float, rotation_thresh: float) -> np.ndarray:
    """Indices of the grasps NMS keeps, in descending score order.

    A kept grasp suppresses every lower-scored grasp within `translation_thresh` (m) AND
    `rotation_thresh` (rad); 0 thresholds keep everything.
    """
    order = score_order(grasps.score)
    if translation_thresh <= 0 or rotation_thresh <= 0 or len(order) <= 1:
        return order
    t = grasps.translation[order]
    R = grasps.rotation[order]
    alive = np.ones(len(order), dtype=bool)
    keep = []
    for i in range(len(order)):
        if not alive[i]:
            continue
        keep.append(i)
        rest = np.nonzero(alive[i + 1:])[0] + i + 1
        if not len(rest):
            break
        near = np.linalg.norm(t[rest] - t[i], axis=1) < translation_thresh
        cand = rest[near]
        if len(cand):
            alive[cand[rotation_distance(R[i], R[cand]) < rotation_thresh]] = False
    return order[np.asarray(keep, dtype=np.int64)]


def select_top(score: np.ndarray, assigned: np.ndarray, top_per_object: int, top_k: int) -> np.ndarray:
    """graspnetAPI's selection: the best `top_per_object` per object, then those scoring at least the
    `top_k`-th best score of that pool; returned in descending score order (stable)."""
    score = np.asarray(score, dtype=np.float64)
    pool = []
    for obj in np.unique(assigned):
        rows = np.nonzero(assigned == obj)[0]
        pool.append(rows[score_order(score[rows])][:top_per_object])
    if not pool:
        return np.zeros(0, dtype=np.int64)
    pool = np.concatenate(pool)  # type: ignore[assignment]  # the list of picks becomes one array
    ranked = pool[score_order(score[pool])]
    min_score = score[ranked[min(top_k, len(ranked)) - 1]]
    keep = ranked[score[ranked] >= min_score]
    return keep


def precision_at_k(quality: np.ndarray, friction: tuple[float, ...], top_k: int) -> np.ndarray:
    """(top_k, M) precision@k(mu) of grasps already sorted by score; quality -1 (or <= 0) is a failure.

    Divided by k even when fewer than k grasps exist (graspnetAPI).
    """
    q = np.asarray(quality, dtype=np.float64)[:top_k]
    k = np.arange(1, top_k + 1)
    out = np.zeros((top_k, len(friction)))
    for m, mu in enumerate(friction):
        good = np.zeros(top_k)
        good[:len(q)] = (q <= mu) & (q > 0)  # grasps missing beyond len(q) count as failures
        out[:, m] = np.cumsum(good) / k
    return out


def ap_summary(precision: np.ndarray, friction: tuple[float, ...]) -> dict[str, float]:
    """AP, AP_0.8 and AP_0.4 (percent, like graspnetAPI's tables) of stacked (..., top_k, M) precisions."""
    p = np.asarray(precision, dtype=np.float64)
    if p.size == 0:
        return {"AP": float("nan"), "AP_0.8": float("nan"), "AP_0.4": float("nan")}
    p = p.reshape(-1, p.shape[-2], p.shape[-1])
    out = {"AP": 100.0 * float(p.mean())}
    for mu in (0.8, 0.4):
        idx = [m for m, f in enumerate(friction) if abs(f - mu) < 1e-9]
        out[f"AP_{mu}"] = 100.0 * float(p[:, :, idx[0]].mean()) if idx else float("nan")
    return out


# --- scene geometry (exact meshes, samples, FCL) ---------------------------------------------------


class SceneGeometry:
    """The posed scene as the AP needs it: per object its exact mesh (object frame), its ray surface
    (exact primitive or mesh), world surface samples (assignment, emptiness), and the collision tests.

    Built once per scene and reused for every view and planner.
    """

    def __init__(self, spec: SceneSpec, library: Library, config: APConfig | None = None):
        config = APConfig() if config is None else config
        from simgrasp.assets.objects import load_mesh
        from simgrasp.candidates.grid import dense_surface_sample
        from simgrasp.candidates.surfaces import object_surface
        from simgrasp.core.rng import make_rng

        self.spec, self.library, self.config = spec, library, config
        self._solids = None
        self.meshes, self.surfaces, self.T_world_object = [], [], []
        assign_pts, assign_ids, empty_pts = [], [], []
        for i, o in enumerate(spec.objects):
            rec = library.get(o.name)
            mesh = load_mesh(library.root, rec.collision_mesh)
            T = o.T_world_object
            self.meshes.append(mesh)
            self.surfaces.append(object_surface(mesh, rec.primitive, config.exact_primitives))
            self.T_world_object.append(T)
            rng = make_rng(config.seed, int(spec.scene_id), i)
            pts, _ = dense_surface_sample(mesh, config.assign_spacing, rng, f"object {o.name}", oversample=2.0)
            pw = pts @ T[:3, :3].T + T[:3, 3]
            assign_pts.append(pw)
            assign_ids.append(np.full(len(pw), i, dtype=np.int64))
            empty_pts.append(voxel_mean(pw, config.empty_spacing))
        from scipy.spatial import cKDTree

        self._tree = cKDTree(np.concatenate(assign_pts))
        self._tree_ids = np.concatenate(assign_ids)
        self.empty_points = np.concatenate(empty_pts)

    def assign(self, translations: np.ndarray) -> np.ndarray:
        """(N,) index of the object nearest each grasp translation (graspnetAPI's assignment)."""
        if len(translations) == 0:
            return np.zeros(0, dtype=np.int64)
        _, idx = self._tree.query(np.asarray(translations, dtype=np.float64))
        return self._tree_ids[idx]

    @property
    def solids(self):
        """The scene as the one collision rule sees it (`simgrasp.gripper.collision.SceneSolids`)."""
        if self._solids is None:
            from simgrasp.gripper.collision import SceneSolids, object_shape

            shapes = [object_shape(self.library, o.name, m) for o, m in zip(self.spec.objects, self.meshes)]
            self._solids = SceneSolids(self.spec, shapes, self.config.geometry)
        return self._solids

    def in_table(self, grasps: GraspSet) -> np.ndarray:
        """(N,) a gripper box at the grasp pose reaches into the table (the rule's table part)."""
        if len(grasps) == 0:
            return np.zeros(0, dtype=bool)
        w = self.config.geometry.clip_width(grasps.width)
        return self.solids.table_collides(grasps.rotation, grasps.translation, w, grasps.depth)

    def collides(self, grasps: GraspSet) -> np.ndarray:
        """(N,) the gripper at the grasp pose collides with the scene by the one rule (with
        `collision="none"` only the table, which no configuration skips)."""
        table = self.in_table(grasps)
        if self.config.collision == "none" or len(grasps) == 0:
            return table
        w = self.config.geometry.clip_width(grasps.width)
        c, _ = self.solids.collide(grasps.rotation, grasps.translation, w, grasps.depth, 0.0, path=False)
        return c | table

    def force_closure(self, grasps: GraspSet, object_ids: np.ndarray) -> np.ndarray:
        """(N,) smallest mu of the friction list with force closure on each grasp's object (NaN: none)."""
        from simgrasp.candidates.contacts import grasp_line_contacts

        n = len(grasps)
        fc = np.full(n, np.nan)
        g = self.config.geometry
        for i in np.unique(object_ids):
            rows = np.nonzero(object_ids == i)[0]
            T = self.T_world_object[int(i)]
            R_wo, t_wo = T[:3, :3], T[:3, 3]
            R_obj = np.einsum("ji,kjl->kil", R_wo, grasps.rotation[rows])  # R_object_grasp
            t_obj = (grasps.translation[rows] - t_wo) @ R_wo
            d = grasps.depth[rows]
            lc = grasp_line_contacts(self.surfaces[int(i)], t_obj + d[:, None] * R_obj[:, :, 0], R_obj[:, :, 1],
                                     g.clip_width(grasps.width[rows]), self.config.width_margin,
                                     self.config.friction, self.config.contact_rule)
            fc[rows] = lc.fc_score
        return fc


@dataclass(eq=False)
class ViewAP:
    """One view's AP evaluation: the selected grasps (score order) and their per-grasp verdicts."""

    grasps: GraspSet  # selected grasps, descending score, object_id = assigned object
    quality: np.ndarray  # (K,) smallest mu with force closure, -1 failure
    collides: np.ndarray  # (K,) bool
    empty: np.ndarray  # (K,) bool
    precision: np.ndarray  # (top_k, M)
    n_input: int  # grasps given to the AP (what the planner returned, less the collision filter's)
    n_after_nms: int

    def to_json(self) -> dict[str, Any]:
        return {
            "n_input": self.n_input,
            "n_after_nms": self.n_after_nms,
            "n_selected": len(self.grasps),
            "n_collision": int(self.collides.sum()),
            "n_empty": int((self.empty & ~self.collides).sum()),
            "n_force_closure": int((self.quality > 0).sum()),
            "quality": [float(q) for q in self.quality],
            "score": [float(s) for s in self.grasps.score],
            "object_id": [int(o) for o in self.grasps.object_id],
        }


def clip_widths(grasps: GraspSet, max_width: float) -> GraspSet:
    """graspnetAPI clips predicted widths to [0, max_width] before anything else."""
    return GraspSet(grasps.score, np.clip(grasps.width, 0.0, max_width), grasps.height, grasps.depth,
                    grasps.rotation, grasps.translation, grasps.object_id)


def _scene_config(scene: SceneGeometry, config: APConfig | None) -> APConfig:
    """`config`, which must judge as the scene's geometry was built: its force closure, collision and empty
    tests read `scene.config`, so a config with another contact rule, friction list or gripper would be
    applied only in part."""
    if config is None:
        return scene.config
    built = scene.config
    for name in ("contact_rule", "friction", "geometry"):
        if getattr(config, name) != getattr(built, name):
            raise InputError(f"APConfig.{name} = {getattr(config, name)!r} differs from the scene geometry's "
                             f"{getattr(built, name)!r}; build the SceneGeometry with this APConfig")
    return config


def evaluate_view_ap(grasps: GraspSet, scene: SceneGeometry, config: APConfig | None = None) -> ViewAP:
    """Steps 1-6 of the module docstring for one view's grasps."""
    config = _scene_config(scene, config)
    n_input = len(grasps)
    g = clip_widths(grasps, config.geometry.max_width)
    g = g[grasp_nms(g, config.nms_translation, config.nms_rotation)]
    n_nms = len(g)
    assigned = scene.assign(g.translation)
    sel = select_top(g.score, assigned, config.top_per_object, config.top_k)
    g = g[sel]
    g = GraspSet(g.score, g.width, g.height, g.depth, g.rotation, g.translation, assigned[sel])
    quality, collides, empty = judge_grasps(g, scene, config)
    return ViewAP(g, quality, collides, empty, precision_at_k(quality, config.friction, config.top_k), n_input, n_nms)


def judge_grasps(grasps: GraspSet, scene: SceneGeometry, config: APConfig | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 5 for grasps whose object ids are their assigned objects: (quality, collides, empty), quality
    the smallest mu with force closure or -1 (the evaluator's verdict; the oracle ranks by it too)."""
    config = _scene_config(scene, config)
    collides = scene.collides(grasps)
    empty = _closing_counts(scene, grasps) < config.empty_min_points
    fc = scene.force_closure(grasps, grasps.object_id) if len(grasps) else np.zeros(0)
    quality = np.where(collides | empty | ~np.isfinite(fc), -1.0, fc)
    return quality, collides, empty


def _closing_counts(scene: SceneGeometry, grasps: GraspSet) -> np.ndarray:
    from simgrasp.candidates.boxes import points_in_closing_region

    return points_in_closing_region(scene.empty_points, grasps, scene.config.geometry)
