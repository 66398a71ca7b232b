"""Labels of one scene: the analytic stage over the whole grid, then the physics stage on a sample.

`label_scene(spec, library, config, scene_seed)` returns the `simgrasp.io.labels.SceneLabels` of the
scene and its stats. Analytic: `simgrasp.candidates.label_scene_analytic` on each object's canonical
(cached) grid. Physics: the valid candidates (collision-free, not empty, in contact, not too wide; the
others are certain failures) or a budgeted stratified sample of them (`simgrasp.labels.sampling`) run as
MuJoCo trials through `simgrasp.physics.score.physical_scores`: each verified cell first runs at the
largest mu of the physics list (its outcome, reason and diagnostics are stored); those that succeed get
their physical score by bisection over the rest of the list. Cells not sampled are absent from the
physics rows, never guessed.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.candidates.grid import view_rotations
from simgrasp.candidates.scene import AnalyticLabels, label_scene_analytic
from simgrasp.core.errors import SimulationError
from simgrasp.core.rng import make_rng
from simgrasp.core.transforms import invert_T
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.io import labels as fmt
from simgrasp.labels.config import LabelConfig
from simgrasp.labels.sampling import analytic_level, stratified_sample
from simgrasp.scenes.spec import SceneSpec

# Seed path under the scene seed for the physics sample (other streams may use other paths).
SAMPLE_STREAM = (1,)


def analytic_arrays(spec: SceneSpec, al: AnalyticLabels, config: LabelConfig) -> dict[str, np.ndarray]:
    """The grid, scene and dense analytic arrays of labels.npz from `label_scene_analytic`'s rows.

    Its rows run object by object, each block ordered (point, view, angle, depth), so with the points
    of all objects numbered consecutively the row index is the flat cell index.
    """
    cc = config.grid_candidates
    V, A, D = cc.n_views, cc.n_angles, len(cc.depths)
    per_point = V * A * D
    n = len(al)
    if n % per_point:
        raise SimulationError(f"scene {spec.scene_id}: {n} analytic rows are not a whole number of grids "
                              f"of {per_point}")
    P = n // per_point
    first = np.arange(P) * per_point
    point_object_id = al.object_id[first].astype(np.int32)
    if np.any(al.point_index[first] != np.concatenate(
            [np.arange(c) for c in np.bincount(point_object_id, minlength=len(spec.objects))])):
        raise SimulationError(f"scene {spec.scene_id}: analytic rows are not in "
                              "(object, point, view, angle, depth) order")
    poses = np.stack([o.T_world_object for o in spec.objects])
    pw = al.translation[first]
    inv = invert_T(poses)[point_object_id]
    po = np.einsum("nij,nj->ni", inv[:, :3, :3], pw) + inv[:, :3, 3]
    offsets = np.concatenate([[0], np.cumsum(np.bincount(point_object_id, minlength=len(spec.objects)))])
    views, R_og = view_rotations(V, cc.angles)
    flags = (al.collides * fmt.FLAG_COLLIDES + al.collides_path * fmt.FLAG_COLLIDES_PATH + al.empty * fmt.FLAG_EMPTY
             + al.too_wide * fmt.FLAG_TOO_WIDE + (~np.isfinite(al.contact_width) & ~al.too_wide) * fmt.FLAG_NO_CONTACT)
    shape = (P, V, A, D)
    return {
        "views": views, "angles": cc.angles, "depths": np.asarray(cc.depths), "R_object_grasp": R_og,
        "analytic_friction": np.asarray(cc.friction), "physics_friction": np.asarray(config.physics_friction),
        "grasp_height": np.float64(GripperGeometry().finger_height),
        "object_pose": poses, "object_point_offsets": offsets.astype(np.int64), "point_object_id": point_object_id,
        "points_object": po.astype(np.float32), "points_world": pw.astype(np.float32),
        "fc_score": al.fc_score.reshape(shape), "width": al.width.reshape(shape),
        "flags": flags.astype(np.uint8).reshape(shape),
    }


def empty_physics(n_friction: int) -> dict[str, np.ndarray]:
    return {name: np.zeros((0, n_friction) if name == "phys_tested" else (0,), dtype=dtype)
            for name, (dtype, _shape) in fmt.PHYS_ARRAYS.items()}


def physics_stage(spec: SceneSpec, library: Library, al: AnalyticLabels, cells: np.ndarray, weights: np.ndarray,
                  config: LabelConfig, threads: int = 1) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Trials of the given flat cells (ascending); returns the physics arrays and stats.

    `simgrasp.physics.score.physical_scores` runs every cell at the largest mu of the list (its outcome,
    reason and diagnostics are the stored ones) and bisects the score of those that hold there.
    """
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.score import physical_scores

    F = len(config.physics_friction)
    if len(cells) == 0:
        return empty_physics(F), {"verified": 0, "trials": 0}
    tm = TrialModel(spec, library, config.trial_config(threads))
    grasps = al.to_graspset(score=np.zeros(len(al)), mask=cells)
    ps = physical_scores(tm, grasps, grasps.object_id)
    r = ps.at_max
    arrays = {
        "phys_cell": cells, "phys_outcome": r.outcome, "phys_reason": r.reason, "phys_score": ps.score,
        "phys_tested": ps.tested, "phys_trials": ps.n_trials, "phys_lifted_height": r.lifted_height,
        "phys_slip_distance": r.slip_distance, "phys_slip_angle": r.slip_angle,
        "phys_lifted_object": r.lifted_object, "phys_seed": r.seed, "phys_weight": weights,
    }
    stats = {"verified": len(cells), "trials": ps.total_trials,
             "success_at_max_mu": int(np.sum(r.success)), "reasons": r.summary()}
    return arrays, stats


def select_cells(al: AnalyticLabels, config: LabelConfig, scene_seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The valid cells the physics stage verifies (ascending) and their sampling weights."""
    valid = np.flatnonzero(al.valid)
    if config.budget() == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.float32)
    level = analytic_level(al.fc_score[valid], np.asarray(config.grid_candidates.friction))
    return stratified_sample(valid, al.object_id[valid], level, config.budget(),
                             make_rng(scene_seed, *SAMPLE_STREAM))


def label_scene(spec: SceneSpec, library: Library, config: LabelConfig, scene_seed: int,
                threads: int = 1) -> tuple[fmt.SceneLabels, dict[str, Any]]:
    """Analytic and physics labels of one scene, and stats with per-stage timings (seconds).

    `scene_seed` (from `derive_seed(config.seed, scene_id)`) drives the physics sample only; the grid
    is each object's canonical cached grid. `threads` (trial threads) changes speed, not results.
    """
    t0 = time.perf_counter()
    al = label_scene_analytic(spec, library, config.grid_candidates, rng=None)
    t1 = time.perf_counter()
    arrays = analytic_arrays(spec, al, config)
    cells, weights = select_cells(al, config, scene_seed)
    t2 = time.perf_counter()
    phys, pstats = physics_stage(spec, library, al, cells, weights, config, threads)
    t3 = time.perf_counter()
    labels = fmt.SceneLabels(**arrays, **phys)
    valid = labels.valid
    stats = {
        "objects": len(spec.objects),
        "candidates": labels.n_cells,
        "collision_free": int(labels.collision_free.sum()),
        "valid": int(valid.sum()),
        "force_closed_valid": int((valid & np.isfinite(labels.fc_score)).sum()),
        "verified": pstats["verified"],
        "physical_success": int(np.isfinite(labels.phys_score).sum()),
        "trials": pstats["trials"],
        "reasons_at_max_mu": pstats.get("reasons", {}),
        "timings_s": {"analytic": t1 - t0, "select": t2 - t1, "physics": t3 - t2,
                      "analytic_object": al.stats.get("time_object_s", 0.0),
                      "analytic_scene": al.stats.get("time_scene_s", 0.0)},
    }
    return labels, stats
