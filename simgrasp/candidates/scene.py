"""Analytic labels of a scene: object-frame labels posed in the world plus gripper-vs-scene collision.

`label_scene_analytic` takes each object's cached grid (`object_candidates`), poses it with the
object's `T_world_object`, and adds what depends on the scene: collision of the gripper (fingers and
palm at the grasp pose; the approach sweep from the pre-grasp pose) by the one collision rule
(`simgrasp.gripper.collision`: boxes shrunk by the graze tolerance against the objects' collision
meshes, the table and the family's static walls). Fast tests first, each finding only certain
collisions: the object-frame samples (cached), the table (exact for boxes), the neighbours' surface
samples and finger centres inside their meshes; every cell they leave free (at the pose or on the
path) is then decided by the exact rule (`SceneSolids`, python-fcl), so the flags are the rule's
verdict, the same the AP evaluator and the trial's pre-grasp check reach.

Output: `AnalyticLabels`, one row per candidate (struct of arrays), exportable as a GraspSet.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.assets.objects import load_mesh
from simgrasp.candidates.boxes import box_hits, finger_centres, table_hits
from simgrasp.candidates.config import CandidateConfig
from simgrasp.candidates.contacts import grasp_line_contacts
from simgrasp.candidates.objects import DEFAULT_CONFIG, DEFAULT_GEOMETRY, ObjectCandidates, object_candidates
from simgrasp.candidates.surfaces import object_surface
from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.core.vocabulary import graspnet_label_score
from simgrasp.gripper.collision import SceneSolids
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.scenes.spec import SceneSpec


@dataclass(frozen=True, eq=False)
class AnalyticLabels:
    """Analytic labels, one row per candidate (all arrays share the first dimension N).

    Frames: `rotation`/`translation` are T_world_grasp. `fc_score` is the smallest friction
    coefficient of the config's list with force closure (GraspNet's semantics), NaN where no mu passes
    or the fingertips meet no surface. `collides_path` covers the whole approach from the pre-grasp
    pose, the grasp pose included, so collides implies collides_path.
    """

    object_id: np.ndarray  # (N,) int32, index into SceneSpec.objects
    point_index: np.ndarray  # (N,) int32
    view_index: np.ndarray  # (N,) int32
    angle_index: np.ndarray  # (N,) int32
    depth_index: np.ndarray  # (N,) int32
    rotation: np.ndarray  # (N, 3, 3) float64, R_world_grasp (columns: approach, closing, height)
    translation: np.ndarray  # (N, 3) float64, grasp origin (the grasp point) in the world, m
    depth: np.ndarray  # (N,) float64, m
    width: np.ndarray  # (N,) float32, opening for the label, m
    contact_width: np.ndarray  # (N,) float32, distance between the contacts, m (NaN: none)
    collides: np.ndarray  # (N,) bool, gripper at the grasp pose meets an object or the table
    collides_path: np.ndarray  # (N,) bool, approach sweep (pre-grasp to grasp) meets something
    empty: np.ndarray  # (N,) bool, too few target-surface samples between the fingers
    too_wide: np.ndarray  # (N,) bool, the target spans more than the max opening on the grasp line
    fc_score: np.ndarray  # (N,) float32, smallest mu with force closure, NaN: none
    stats: dict[str, Any] = field(default_factory=dict)  # counts and timings (seconds) of the run

    def __post_init__(self) -> None:
        n = len(self.object_id)
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray) and v.shape[:1] != (n,):
                raise InputError(f"AnalyticLabels.{f.name} has {v.shape[:1]} rows, expected {n}")

    def __len__(self) -> int:
        return len(self.object_id)

    @property
    def collision_free(self) -> np.ndarray:
        return ~(self.collides | self.collides_path)

    @property
    def valid(self) -> np.ndarray:
        """Candidates that are not certain failures: collision-free, not empty, not too wide, in contact."""
        return self.collision_free & ~self.empty & ~self.too_wide & np.isfinite(self.contact_width)

    @property
    def force_closed(self) -> np.ndarray:
        return np.isfinite(self.fc_score)

    def subset(self, index) -> AnalyticLabels:
        kw = {f.name: getattr(self, f.name)[index] for f in fields(self) if f.name != "stats"}
        return AnalyticLabels(**kw, stats=dict(self.stats))

    def to_graspset(self, score: str | np.ndarray = "graspnet", mask: np.ndarray | None = None,
                    height: float = DEFAULT_GEOMETRY.finger_height) -> GraspSet:
        """The rows (or `mask`'s rows) as a GraspSet (GraspGroup layout).

        score: "graspnet" - `graspnet_label_score` (1.1 - mu) of valid force-closed rows, 0 otherwise; "fc" - mu
        with -1 for none (graspnetAPI's evaluation quality); or an (N,) array.
        """
        if isinstance(score, str):
            if score == "graspnet":
                s = graspnet_label_score(np.where(self.valid & self.force_closed, self.fc_score.astype(np.float64),
                                                  np.nan))
            elif score == "fc":
                s = np.where(self.force_closed, self.fc_score.astype(np.float64), -1.0)
            else:
                raise InputError(f'to_graspset: score = {score!r}; use "graspnet", "fc" or an array of {len(self)}')
        else:
            s = np.asarray(score, dtype=np.float64)
            if s.shape != (len(self),):
                raise InputError(f"to_graspset: score array has shape {s.shape}, expected ({len(self)},)")
        idx = slice(None) if mask is None else np.asarray(mask)
        n = len(self.object_id[idx])
        return GraspSet(
            score=s[idx],
            width=self.width[idx].astype(np.float64),
            height=np.full(n, float(height)),
            depth=self.depth[idx],
            rotation=self.rotation[idx],
            translation=self.translation[idx],
            object_id=self.object_id[idx].astype(np.int64),
        )


def gripper_reach(geometry: GripperGeometry, config: CandidateConfig) -> float:
    """Farthest a gripper box (sweep included) reaches from the grasp origin, m."""
    g = geometry
    back = g.finger_length + g.palm_depth + config.approach_distance
    return float(np.sqrt((back + max(config.depths)) ** 2 + (g.palm_width / 2) ** 2 + (g.palm_height / 2) ** 2))


class _Scene:
    """The posed scene as the collision tests need it: per object its grid, pose and mesh (lazy)."""

    def __init__(self, spec: SceneSpec, library: Library, ocs: list[ObjectCandidates], records):
        self.spec, self.library, self.ocs, self.records = spec, library, ocs, records
        self.poses = [o.T_world_object for o in spec.objects]
        self._meshes: dict[int, Any] = {}
        self._solids: SceneSolids | None = None

    def solids(self, geometry: GripperGeometry) -> SceneSolids:
        """The scene as the exact collision rule sees it (built on first use)."""
        if self._solids is None:
            shapes = [r.primitive if r.primitive else self.mesh(j) for j, r in enumerate(self.records)]
            self._solids = SceneSolids(self.spec, shapes, geometry)
        return self._solids

    def mesh(self, j: int):
        if j not in self._meshes:
            oc = self.ocs[j]
            self._meshes[j] = oc.mesh if oc.mesh is not None else load_mesh(self.library.root,
                                                                           self.records[j].collision_mesh)
        return self._meshes[j]

    def neighbour_samples(self, i: int, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """Other objects' (fine, coarse) samples in object i's frame inside the box [lo, hi], and which
        objects have any there."""
        fine, coarse, near = [], [], []
        T_wo = self.poses[i]
        for j, ocj in enumerate(self.ocs):
            if j == i:
                continue
            T_oj = np.linalg.solve(T_wo, self.poses[j])  # T_object_i_object_j
            pf = ocj.samples_fine @ T_oj[:3, :3].T + T_oj[:3, 3]
            pc = ocj.samples_coarse @ T_oj[:3, :3].T + T_oj[:3, 3]
            keep_f = np.all((pf >= lo) & (pf <= hi), axis=1)
            if keep_f.any():
                near.append(j)
            fine.append(pf[keep_f])
            coarse.append(pc[np.all((pc >= lo) & (pc <= hi), axis=1)])
        cat = (lambda xs: np.concatenate(xs) if xs else np.zeros((0, 3)))
        return cat(fine), cat(coarse), near


def _scene_collision(
    scene: _Scene,
    i: int,
    R_obj: np.ndarray,
    t_obj: np.ndarray,
    widths: np.ndarray,
    depths: np.ndarray,
    collides: np.ndarray,
    path: np.ndarray,
    config: CandidateConfig,
    geometry: GripperGeometry,
    reach: float,
    group: np.ndarray | None = None,
) -> int:
    """OR the scene's collisions (table, other objects, walls; the exact rule for what stays free) into
    `collides`/`path` (K, D), in place.

    Grasps are given in object i's frame (R_obj (K, 3, 3), t_obj (K, 3)); widths (K, D); depths (D,)
    or (K, D). Returns how many (grasp, depth) cells needed the neighbour test.
    """
    T_wo = scene.poses[i]
    R_wo, t_wo = T_wo[:3, :3], T_wo[:3, 3]
    R_world = np.einsum("ij,kjl->kil", R_wo, R_obj)
    t_world = t_obj @ R_wo.T + t_wo
    tab_c, tab_p = table_hits(R_world, t_world, widths, depths, geometry, config.approach_distance)
    collides |= tab_c
    path |= tab_p | collides

    open_ = ~collides  # collides implies collides_path: nothing left to learn where it holds
    tested = int(open_.sum())
    if not tested:
        return 0
    fine, coarse, near = scene.neighbour_samples(i, t_obj.min(axis=0) - reach, t_obj.max(axis=0) + reach)
    if near:
        k = np.nonzero(open_.any(axis=1))[0]
        dk = depths if depths.ndim == 1 else depths[k]
        hits = box_hits(R_obj[k], t_obj[k], widths[k], dk, geometry, config.approach_distance, fine, coarse,
                        group=None if group is None else group[k])
        collides[k] |= hits.collides
        path[k] |= hits.collides_path

    # A finger box wholly inside a neighbour holds none of its surface samples: test finger centres.
    ki, di = np.nonzero(~collides)
    if len(ki) and near:
        w = widths[ki, di]
        d = depths[di] if depths.ndim == 1 else depths[ki, di]
        at_grasp = finger_centres(R_obj[ki], t_obj[ki], w, d, geometry, 0.0)
        at_pre = finger_centres(R_obj[ki], t_obj[ki], w, d, geometry, config.approach_distance)
        hit_g = np.zeros(len(ki), dtype=bool)
        hit_p = np.zeros(len(ki), dtype=bool)
        for j in near:
            T_jo = np.linalg.solve(scene.poses[j], T_wo)  # object-i frame -> object-j frame
            m = scene.mesh(j)
            for centres, hit in ((at_grasp, hit_g), (at_pre, hit_p)):
                q = centres.reshape(-1, 3) @ T_jo[:3, :3].T + T_jo[:3, 3]
                inb = np.all((q >= m.bounds[0]) & (q <= m.bounds[1]), axis=1)
                if inb.any():
                    inside = np.zeros(len(q), dtype=bool)
                    inside[inb] = m.contains(q[inb])
                    hit |= inside.reshape(2, -1).any(axis=0)
        collides[ki, di] |= hit_g
        path[ki, di] |= hit_g | hit_p
    _exact_pass(scene.solids(geometry), R_world, t_world, widths, depths, collides, path, config.approach_distance)
    return tested


def _exact_pass(solids: SceneSolids, R_world: np.ndarray, t_world: np.ndarray, widths: np.ndarray,
                depths: np.ndarray, collides: np.ndarray, path: np.ndarray, approach_distance: float) -> None:
    """Decide by the exact rule every (grasp, depth) cell the sampled tests left free, in place."""
    ki, di = np.nonzero(~path)  # free on the whole approach: test the sweep, then the pose if it hits
    kj, dj = np.nonzero(path & ~collides)  # the sweep hits: only the pose is open
    for k, d, with_path in ((ki, di, True), (kj, dj, False)):
        if not len(k):
            continue
        dd = depths[d] if depths.ndim == 1 else depths[k, d]
        c, p = solids.collide(R_world[k], t_world[k], widths[k, d], dd, approach_distance, path=with_path)
        collides[k, d] |= c
        path[k, d] |= p


def _load(spec: SceneSpec, library: Library, config: CandidateConfig, rng, geometry) -> _Scene:
    records = [library.get(o.name) for o in spec.objects]
    streams = [None] * len(records) if rng is None else rng.spawn(len(records))
    ocs = [object_candidates(r, library, config, s, geometry) for r, s in zip(records, streams)]
    return _Scene(spec, library, ocs, records)


def label_scene_analytic(
    spec: SceneSpec,
    library: Library,
    config: CandidateConfig = DEFAULT_CONFIG,
    rng: np.random.Generator | None = None,
    geometry: GripperGeometry = DEFAULT_GEOMETRY,
) -> AnalyticLabels:
    """Analytic labels of every candidate of every object in `spec` (rows ordered by object, then
    point, view, angle, depth: row = ((p * V + v) * A + a) * D + d within an object's block).

    `rng=None` uses each object's canonical cached grid (the same in every scene, recommended); a
    Generator spawns one stream per object, which gives per-scene grids (and per-scene cache entries).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    scene = _load(spec, library, config, rng, geometry)
    t_object, c_object = time.perf_counter() - t0, time.process_time() - c0
    reach = gripper_reach(geometry, config)
    parts: list[dict[str, np.ndarray]] = []
    n_tested = 0
    for i, oc in enumerate(scene.ocs):
        P, V, A, D = oc.grid_shape
        K = P * V * A
        R_obj = np.broadcast_to(oc.R_object_grasp[None], (P, V, A, 3, 3)).reshape(K, 3, 3)
        t_obj = np.broadcast_to(oc.points[:, None, None, :], (P, V, A, 3)).reshape(K, 3)
        group = np.broadcast_to(np.arange(V * A).reshape(1, V, A), (P, V, A)).reshape(K)
        widths = oc.width.reshape(K, D).astype(np.float64)
        depths = np.asarray(oc.depths, dtype=np.float64)
        collides = oc.collides.reshape(K, D).copy()
        path = oc.collides_path.reshape(K, D).copy()
        n_tested += _scene_collision(scene, i, R_obj, t_obj, widths, depths, collides, path, config, geometry,
                                     reach, group)
        T_wo = scene.poses[i]
        R_world = np.einsum("ij,vajk->vaik", T_wo[:3, :3], oc.R_object_grasp)
        t_world = oc.points @ T_wo[:3, :3].T + T_wo[:3, 3]
        n = K * D
        pidx, vidx, aidx, didx = (g.reshape(-1).astype(np.int32) for g in np.meshgrid(
            np.arange(P), np.arange(V), np.arange(A), np.arange(D), indexing="ij"))
        parts.append({
            "object_id": np.full(n, i, dtype=np.int32),
            "point_index": pidx,
            "view_index": vidx,
            "angle_index": aidx,
            "depth_index": didx,
            "rotation": R_world[vidx, aidx],
            "translation": t_world[pidx],
            "depth": depths[didx],
            "width": oc.width.reshape(-1),
            "contact_width": oc.contact_width.reshape(-1),
            "collides": collides.reshape(-1),
            "collides_path": path.reshape(-1),
            "empty": oc.empty.reshape(-1),
            "too_wide": oc.too_wide.reshape(-1),
            "fc_score": oc.fc_score.reshape(-1),
        })
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    labels = AnalyticLabels(**cat, stats={})
    t_total, c_total = time.perf_counter() - t0, time.process_time() - c0
    labels.stats.update({
        "candidates": len(labels),
        "collision_free": int(labels.collision_free.sum()),
        "valid": int(labels.valid.sum()),
        "force_closed_valid": int((labels.valid & labels.force_closed).sum()),
        "neighbour_tested": int(n_tested),
        "time_object_s": t_object,
        "time_scene_s": t_total - t_object,
        "time_total_s": t_total,
        "cpu_object_s": c_object,
        "cpu_scene_s": c_total - c_object,
        "cpu_total_s": c_total,
    })
    return labels


def label_grasps_analytic(
    grasps: GraspSet,
    spec: SceneSpec,
    library: Library,
    config: CandidateConfig = DEFAULT_CONFIG,
    geometry: GripperGeometry = DEFAULT_GEOMETRY,
    use_grasp_width: bool = False,
) -> AnalyticLabels:
    """Analytic labels of arbitrary world-frame grasps (e.g. a planner's), each judged on the object
    `grasps.object_id` names (ids index `spec.objects`).

    With `use_grasp_width=False` the fingers close from the maximum opening and the label width comes
    from the contacts, as for the grid; with True (graspnetAPI's evaluation) they start at each grasp's
    own width, which is also the opening used for the collision tests. Grid indices are -1.
    """
    n = len(grasps)
    oid = grasps.object_id
    if n and (oid.min() < 0 or oid.max() >= len(spec.objects)):
        raise InputError(
            f"label_grasps_analytic: object ids must index the scene's {len(spec.objects)} objects; got "
            f"{sorted(set(oid[(oid < 0) | (oid >= len(spec.objects))].tolist()))[:5]} (assign each grasp its target)"
        )
    scene = _load(spec, library, config, None, geometry)
    reach = gripper_reach(geometry, config)
    width = np.zeros(n)
    contact_width = np.full(n, np.nan)
    too_wide = np.zeros(n, dtype=bool)
    fc = np.full(n, np.nan)
    empty = np.zeros(n, dtype=bool)
    collides = np.zeros(n, dtype=bool)
    path = np.zeros(n, dtype=bool)
    for i in np.unique(oid):
        rows = np.nonzero(oid == i)[0]
        oc = scene.ocs[i]
        T_wo = scene.poses[i]
        R_wo, t_wo = T_wo[:3, :3], T_wo[:3, 3]
        R_obj = np.einsum("ji,kjl->kil", R_wo, grasps.rotation[rows])  # R_object_grasp
        t_obj = (grasps.translation[rows] - t_wo) @ R_wo
        d = grasps.depth[rows]
        mesh = scene.mesh(i)
        open_w = np.minimum(grasps.width[rows], geometry.max_width) if use_grasp_width else geometry.max_width
        surface = object_surface(mesh, scene.records[i].primitive, config.exact_primitives, config.ray_engine)
        lc = grasp_line_contacts(surface, t_obj + d[:, None] * R_obj[:, :, 0], R_obj[:, :, 1], open_w,
                                 config.width_margin, config.friction, config.contact_rule)
        w = np.minimum(grasps.width[rows], geometry.max_width) if use_grasp_width else \
            lc.width.astype(np.float32).astype(np.float64)
        hits = box_hits(R_obj, t_obj, w[:, None], d[:, None], geometry, config.approach_distance,
                        oc.samples_fine, oc.samples_coarse, count_closing=True)
        c, p = hits.collides.copy(), hits.collides_path | hits.collides
        _scene_collision(scene, int(i), R_obj, t_obj, w[:, None], d[:, None], c, p, config, geometry, reach)
        width[rows], contact_width[rows], too_wide[rows], fc[rows] = w, lc.contact_width, lc.too_wide, lc.fc_score
        empty[rows] = hits.closing_count[:, 0] < config.empty_min_points  # type: ignore[index]  # closing_count is set when counts are requested (here)
        collides[rows], path[rows] = c[:, 0], p[:, 0]
    minus = np.full(n, -1, dtype=np.int32)
    return AnalyticLabels(
        object_id=oid.astype(np.int32), point_index=minus, view_index=minus.copy(), angle_index=minus.copy(),
        depth_index=minus.copy(), rotation=grasps.rotation.copy(), translation=grasps.translation.copy(),
        depth=grasps.depth.copy(), width=width.astype(np.float32), contact_width=contact_width.astype(np.float32),
        collides=collides, collides_path=path, empty=empty, too_wide=too_wide, fc_score=fc.astype(np.float32),
        stats={"candidates": n},
    )
