"""Row corruption models: label values of the label table's rows (valid cells) changed or dropped.

This module owns the models beyond the paper that act on label *values* (flips, Gaussian noise,
analytic-as-truth, best-only annotation) and the two old row protocols kept under explicit names:

* `missing-valid` (missing not at random): hides a fraction of the *valid* cells only. Every other
  cell (collisions, empty grasps, no contact) stays observed as a failure, so the hidden part is far
  richer in successes than what the learner sees (docs/benchmarks.md, "Corruption invariants"), and
  targets computed from the observed remainder change. It is the model `missing` was before overlay
  schema 2; it is never a default.
* `noisy-cells`: a row's angle index is scaled and the row *moves* to that cell (its clean cell falls
  back to failure), so scores change too; the paper's `noisy` (a unit model) changes only the
  rotation and width targets.

A model is ``fn(labels: CleanLabels, rng, params) -> Observed``, pure (`simgrasp.corrupt.spec`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.corrupt.spec import (
    CleanLabels,
    Observed,
    ParamSpec,
    rebin_angle,
    scaled_angle_index,
    scaled_width,
    select_rows,
    select_within,
)


def _base(labels: CleanLabels) -> dict[str, np.ndarray]:
    """Fresh copies of the clean values (a model edits these, never its inputs)."""
    n = len(labels)
    return {"observed": np.ones(n, dtype=bool), "angle_index": labels.angle_index.astype(np.int16),
            "width": labels.width.astype(np.float32), "score": labels.score.astype(np.float32)}


def _drop(labels: CleanLabels, drop: np.ndarray) -> Observed:
    out = _base(labels)
    out["observed"] = ~drop
    return Observed(**out, selected=drop.copy())


def missing_valid(labels: CleanLabels, rng: np.random.Generator, params: dict[str, Any]) -> Observed:
    """MNAR: a fraction kappa of the label table's rows (valid cells only) becomes unobserved."""
    return _drop(labels, select_rows(rng, len(labels), params["kappa"], params["selection"]))


def noisy_cells(labels: CleanLabels, rng: np.random.Generator, params: dict[str, Any]) -> Observed:
    """A fraction kappa of the rows has its angle index and width multiplied by factor; the row moves to
    the re-binned angle's cell (the clean cell becomes a failure: scores change; not the paper's)."""
    sel = select_rows(rng, len(labels), params["kappa"], params["selection"])
    out = _base(labels)
    eps = params["factor"]
    out["angle_index"][sel] = scaled_angle_index(out["angle_index"][sel], eps, labels.n_angles)
    out["width"][sel] = scaled_width(out["width"][sel], eps, labels.max_width)
    return Observed(**out, selected=sel)


def missing_best(labels: CleanLabels, rng: np.random.Generator, params: dict[str, Any]) -> Observed:
    """Missing not at random: of each object's labels only the best-scoring ones are annotated.

    round(kappa * n_object) labels of each object are dropped, the worst first: failures (NaN), then the
    largest mu; ties are broken at random.
    """
    n = len(labels)
    drop = np.zeros(n, dtype=bool)
    kappa = params["kappa"]
    # Worst first: NaN ranks above every mu; a random permutation before the stable sort breaks ties.
    perm = rng.permutation(n)
    key = np.where(np.isfinite(labels.score), labels.score, np.inf)[perm]
    order = perm[np.lexsort((-key, labels.object_id[perm]))]
    obj_sorted = labels.object_id[order]
    starts = np.flatnonzero(np.r_[True, obj_sorted[1:] != obj_sorted[:-1]])
    ends = np.r_[starts[1:], n]
    for s, e in zip(starts, ends):
        drop[order[s:s + int(np.rint(kappa * (e - s)))]] = True
    return _drop(labels, drop)


def _flip(labels: CleanLabels, rng: np.random.Generator, flip: np.ndarray, success_score: str) -> Observed:
    """Success labels of `flip` rows turned to failures (NaN) and failures to successes (a mu of the list)."""
    out = _base(labels)
    success = np.isfinite(labels.score)
    to_fail = flip & success
    to_success = flip & ~success
    out["score"][to_fail] = np.nan
    if to_success.any():
        if not labels.friction:
            raise InputError("flip models need the friction list of the score (CleanLabels.friction)")
        mu = np.asarray(labels.friction, dtype=np.float32)
        if success_score == "max":
            out["score"][to_success] = mu.max()
        else:
            out["score"][to_success] = mu[rng.integers(0, len(mu), int(to_success.sum()))]
    return Observed(**out, selected=flip)


SUCCESS_SCORE = ParamSpec("success_score", "random",
                          "mu given to a failure flipped to success: random (uniform from the list) or max (weakest)",
                          kind="choice", choices=("random", "max"))


def flip_symmetric(labels: CleanLabels, rng: np.random.Generator, params: dict[str, Any]) -> Observed:
    """Symmetric label noise: a fraction kappa of the labels has its success label flipped (either way)."""
    flip = select_rows(rng, len(labels), params["kappa"], params["selection"])
    return _flip(labels, rng, flip, params["success_score"])


def flip_asymmetric(labels: CleanLabels, rng: np.random.Generator, params: dict[str, Any]) -> Observed:
    """Asymmetric label noise: a fraction kappa_pos of the successes becomes failures and kappa_neg of the
    failures becomes successes (selected within each class)."""
    success = np.isfinite(labels.score)
    flip = (select_within(rng, success, params["kappa_pos"], params["selection"])
            | select_within(rng, ~success, params["kappa_neg"], params["selection"]))
    return _flip(labels, rng, flip, params["success_score"])


def gaussian(labels: CleanLabels, rng: np.random.Generator, params: dict[str, Any]) -> Observed:
    """Gaussian annotation noise on a fraction kappa of the labels: width (clipped to [0, max_width]),
    in-plane angle (re-binned to the grid) and grasp centre (an observed offset of the grasp point)."""
    n = len(labels)
    sel = select_rows(rng, n, params["kappa"], params["selection"])
    k = int(sel.sum())
    out = _base(labels)
    # Always draw all three so the stream (and so each field's noise) does not depend on which sigma is zero.
    z_w, z_a, z_c = rng.standard_normal(k), rng.standard_normal(k), rng.standard_normal((k, 3))
    if params["sigma_width"] > 0:
        out["width"][sel] = np.clip(out["width"][sel] + params["sigma_width"] * z_w, 0.0,
                                    labels.max_width).astype(np.float32)
    if params["sigma_angle"] > 0:
        a = out["angle_index"][sel].astype(np.float64) * (np.pi / labels.n_angles)
        out["angle_index"][sel] = rebin_angle(a + params["sigma_angle"] * z_a, labels.n_angles)
    offset = None
    if params["sigma_center"] > 0:
        offset = np.zeros((n, 3), dtype=np.float32)
        offset[sel] = (params["sigma_center"] * z_c).astype(np.float32)
    return Observed(**out, selected=sel, center_offset=offset)


def analytic_as_truth(labels: CleanLabels, rng: np.random.Generator, params: dict[str, Any]) -> Observed:
    """Analytic labels as noisy ground truth for physics truth: observed scores are the analytic ones,
    the clean scores (the overlay's reference) the physical ones. Every row is 'selected'."""
    if labels.score_analytic is None:
        raise InputError("analytic-as-truth needs the analytic scores (CleanLabels.score_analytic)")
    out = _base(labels)
    out["score"] = labels.score_analytic.astype(np.float32)
    return Observed(**out, selected=np.ones(len(labels), dtype=bool))
