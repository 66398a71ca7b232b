"""simgrasp labels as GraspNet-1Billion's label arrays: scores, offsets, collision masks, tolerance.

What a scene's annotator recorded over the dense candidate grid (P, V, A, D) is a `GridLabels`: which
cells are observed, their score (mu), in-plane angle index and width. `clean_grid` builds it from the
clean labels for a score source; `overlay_grid` from a corruption overlay. **`overlay_grid` is the only
place that knows the overlay format** (through `simgrasp.io.overlays.observed_labels`); when the overlay
format changes, only it changes.

`graspnet_object_arrays` turns one object's block of a `GridLabels` into GraspNet's arrays:

* `scores` (Np, V, A, D) float32: the friction coefficient mu at which the grasp holds (GraspNet's
  semantics: smaller is better); `FAILURE` (-1) where it holds at no mu of the list or is a certain
  failure of the object alone (empty, too wide, no contact); `MISSING` (NaN) where the label is
  unobserved (graspnet-baseline has no such marker; see docs/interop.md for what a loss must do);
* `offsets` (Np, V, A, D, 3) float32: (in-plane angle rad, depth m, width m) per cell; angle and width
  are NaN where the label is missing (depth is the grid's, a coordinate and not a label);
* `collision` (Np, V, A, D) bool: the gripper at the grasp pose or on its approach meets the scene
  (target included); False where the label is missing, so that graspnet-baseline's `scores[collision] = 0`
  cannot turn a missing label into a failure.

`tolerance_labels` is graspnet-baseline's `dataset/generate_tolerance_label.py` rule, vectorised.
Numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simgrasp.core.errors import DatasetError, InputError
from simgrasp.io.labels import (
    FLAG_COLLIDES,
    FLAG_COLLIDES_PATH,
    FLAG_EMPTY,
    FLAG_NO_CONTACT,
    FLAG_TOO_WIDE,
    SceneLabels,
)

FAILURE = -1.0  # GraspNet's score of a grasp that holds at no friction coefficient
MISSING = np.float32(np.nan)  # simgrasp's marker of an unobserved label (graspnet-baseline has none)
SCORE_SOURCES = ("analytic", "physical", "hybrid")
# Failures of the object alone, whatever the clutter: they are -1 in the object-level scores.
OBJECT_FAILURE_FLAGS = FLAG_EMPTY | FLAG_TOO_WIDE | FLAG_NO_CONTACT
SCENE_COLLISION_FLAGS = FLAG_COLLIDES | FLAG_COLLIDES_PATH


@dataclass(frozen=True, eq=False)
class GridLabels:
    """One scene's labels over its dense grid (P, V, A, D), as an annotator recorded them.

    `score` is mu where the grasp holds, NaN where it holds at no mu; both only where `observed`.
    `angle_index` is the recorded in-plane angle index (the cell's own index unless a noisy overlay moved
    it), `width` the recorded opening in m.
    """

    observed: np.ndarray  # bool
    score: np.ndarray  # float32 mu, NaN: holds at no mu
    angle_index: np.ndarray  # int16
    width: np.ndarray  # float32 m
    source: str  # what the labels are: a score source, or "overlay NAME (source)"


def clean_grid(labels: SceneLabels, score: str = "analytic") -> GridLabels:
    """The clean labels of a scene over its grid for a score source.

    analytic: force-closure mu on exact geometry, every cell observed. physical: the physics-verified
    mu; valid cells without a trial are unobserved (never guessed), invalid cells are certain failures.
    hybrid: physical where verified, analytic elsewhere.
    """
    if score not in SCORE_SOURCES:
        raise InputError(f"score source {score!r}: use one of {', '.join(SCORE_SOURCES)}")
    shape = labels.grid_shape
    angle = np.broadcast_to(np.arange(shape[2], dtype=np.int16)[None, None, :, None], shape).copy()
    observed = np.ones(shape, dtype=bool)
    mu = labels.fc_score.astype(np.float32, copy=True)
    if score in ("physical", "hybrid"):
        verified = labels.verified_dense()
        phys = labels.physical_score_dense()
        if score == "physical":
            mu = np.where(labels.valid, phys, np.float32(np.nan)).astype(np.float32)
            observed = verified | ~labels.valid
        else:
            mu = np.where(verified, phys, mu).astype(np.float32)
    return GridLabels(observed=observed, score=mu, angle_index=angle, width=labels.width.astype(np.float32),
                      source=score)


def overlay_grid(dataset: str | Path, scene_id: int, overlay: str, labels: SceneLabels) -> GridLabels:
    """A corruption overlay of a scene over its grid: what the corrupted annotator recorded.

    Unit overlays (overlay schema 2: `missing`, `noisy`, ... over (point, view) units): the cells of a
    hidden unit are unobserved; a scaled unit keeps its scores and records every cell's in-plane angle
    index a as round(factor * a) and its width as factor * width (the paper multiplies the rotation and
    width of a grasp); the clean scores are those of the overlay's recorded score source. Row overlays
    hold one row per *valid* cell of the scene's label table; the other cells are certain failures,
    recorded as such. Rows the overlay hides are unobserved; rows it keeps carry its observed score,
    angle index and width. Under a physical score source, a row without a physics trial stays unobserved
    whatever the overlay says (its clean value is unknown too).
    """
    from simgrasp.io.overlays import UNIT_POINT_VIEW, observed_labels, overlay_unit, read_overlay_meta

    meta = read_overlay_meta(dataset, overlay)
    if overlay_unit(meta) == UNIT_POINT_VIEW:
        return _unit_overlay_grid(dataset, scene_id, overlay, labels, meta["config"]["score_source"])
    ob = observed_labels(dataset, scene_id, overlay)
    if np.any(ob.center_offset != 0):
        raise InputError(f"overlay {overlay!r} moves grasp centres ({ob.model}); GraspNet-1Billion's layout keeps "
                         "grasp points per object and cannot hold that: export another overlay")
    grid = clean_grid(labels, ob.clean.score_source)
    cells = ob.clean.cell
    if len(cells) and not np.all(labels.valid.reshape(-1)[cells]):
        raise DatasetError(f"overlay {overlay!r} scene {scene_id}: rows on invalid cells; recreate the overlay")
    observed, score = grid.observed.copy(), grid.score.copy()
    angle, width = grid.angle_index.copy(), grid.width.copy()
    observed.reshape(-1)[cells] = ob.observed & observed.reshape(-1)[cells]
    score.reshape(-1)[cells] = ob.score
    angle.reshape(-1)[cells] = np.where(ob.observed, ob.angle_index, angle.reshape(-1)[cells])
    width.reshape(-1)[cells] = ob.width
    return GridLabels(observed=observed, score=score, angle_index=angle, width=width,
                      source=f"overlay {overlay} ({ob.clean.score_source})")


def _unit_overlay_grid(dataset: str | Path, scene_id: int, overlay: str, labels: SceneLabels, score: str
                       ) -> GridLabels:
    """`overlay_grid` of a unit overlay (see there)."""
    from simgrasp.corrupt.spec import scaled_angle_index, scaled_width
    from simgrasp.io.overlays import unit_masks

    m = unit_masks(dataset, scene_id, overlay)
    grid = clean_grid(labels, score)
    observed = grid.observed & ~m.hidden[:, :, None, None]
    scaled = np.broadcast_to(m.scaled[:, :, None, None], grid.angle_index.shape)
    angle = np.where(scaled, scaled_angle_index(grid.angle_index, m.factor, labels.grid_shape[2]),
                     grid.angle_index).astype(np.int16)
    width = np.where(scaled, scaled_width(grid.width, m.factor), grid.width).astype(np.float32)
    return GridLabels(observed=observed, score=grid.score, angle_index=angle, width=width,
                      source=f"overlay {overlay} ({score})")


@dataclass(frozen=True, eq=False)
class GraspNetArrays:
    """One object's GraspNet label arrays in one scene (see the module docstring)."""

    points: np.ndarray  # (Np, 3) float32, object frame
    scores: np.ndarray  # (Np, V, A, D) float32
    offsets: np.ndarray  # (Np, V, A, D, 3) float32
    collision: np.ndarray  # (Np, V, A, D) bool
    observed: np.ndarray  # (Np, V, A, D) bool


def graspnet_object_arrays(labels: SceneLabels, grid: GridLabels, i: int) -> GraspNetArrays:
    """GraspNet arrays of object `i` of a scene (its block of the grid)."""
    lo, hi = int(labels.object_point_offsets[i]), int(labels.object_point_offsets[i + 1])
    flags = labels.flags[lo:hi]
    observed = grid.observed[lo:hi]
    mu = grid.score[lo:hi]
    holds = np.isfinite(mu) & ((flags & OBJECT_FAILURE_FLAGS) == 0)
    scores = np.where(holds, mu, np.float32(FAILURE)).astype(np.float32)
    scores[~observed] = MISSING
    A = len(labels.angles)
    offsets = np.empty((*flags.shape, 3), dtype=np.float32)
    offsets[..., 0] = grid.angle_index[lo:hi].astype(np.float64) * (np.pi / A)
    offsets[..., 1] = labels.depths.astype(np.float32)[None, None, None, :]
    offsets[..., 2] = grid.width[lo:hi]
    offsets[~observed, 0] = np.nan
    offsets[~observed, 2] = np.nan
    collision = ((flags & SCENE_COLLISION_FLAGS) != 0) & observed
    return GraspNetArrays(points=labels.points_object[lo:hi].astype(np.float32), scores=scores, offsets=offsets,
                          collision=collision, observed=observed.copy())


def tolerance_labels(points: np.ndarray, scores: np.ndarray, mu_thresh: float = 0.55,
                     pos_ratio_thresh: float = 0.8, radii: np.ndarray | None = None) -> np.ndarray:
    """(Np, V, A, D) float32 tolerance in m, graspnet-baseline's `generate_tolerance_label.py` rule.

    For each grasp point and cell: the largest radius r (0, 1, ..., 50 mm) at which at least
    `pos_ratio_thresh` of the object's grasp points within r (the point itself included) hold the cell at
    mu in (0, mu_thresh]; radii grow until no cell of the point passes. Unobserved labels (NaN scores)
    do not count in the ratio (fully observed labels give exactly the generator's numbers) and get a NaN
    tolerance.
    """
    pts = np.asarray(points, dtype=np.float32)
    s = np.asarray(scores, dtype=np.float32)
    n = len(pts)
    radii = np.array([0.001 * x for x in range(51)]) if radii is None else np.asarray(radii, dtype=np.float64)
    out = np.zeros(s.shape, dtype=np.float32)
    if n == 0:
        return out
    dists = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)  # float32, as the generator
    flat = s.reshape(n, -1)
    seen = np.isfinite(flat)
    pos = seen & (flat > 0) & (flat <= mu_thresh)
    tol = out.reshape(n, -1)
    for p in range(n):
        # The ball of radius r is a prefix of the points sorted by distance from p: running counts over
        # that order give every radius; the ratio changes only where the ball gains a point.
        order = np.argsort(dists[p], kind="stable")
        n_pos = np.cumsum(pos[order], axis=0, dtype=np.int32)
        n_seen = np.cumsum(seen[order], axis=0, dtype=np.int32)
        inside = np.searchsorted(dists[p][order], radii, side="right")  # ball sizes, >= 1 (p itself)
        last_k, passed = -1, None
        for r, k in zip(radii, inside):
            if k != last_k:
                with np.errstate(invalid="ignore", divide="ignore"):
                    passed = n_pos[k - 1] / n_seen[k - 1] >= pos_ratio_thresh
                last_k = k
            if not passed.any():  # type: ignore[union-attr]  # passed is set at the first radius (last_k starts unequal)
                break
            tol[p, passed] = r
    tol[~seen] = np.nan
    return out
