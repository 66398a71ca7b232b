"""From a scene's label rows on its candidate grid to dense class codes and targets on the network's
grid (numpy).

Owns the conversions of label values to head classes, the targets derived from groups of cells, and
the mapping of the label grid (object-frame views x angles x depths) to the network's grid
(camera-frame template views x angle classes x crop depths) for one (scene, camera view) sample,
after augmentation.

Codes (int8 class indices): >= 0 a class, ``MISSING`` (-1) a label that exists but is unknown (hidden
by the overlay, an unverified physical score, or a seed beyond the assignment radius), ``IGNORE``
(-2) no label is defined here (grid gaps, widths of certain failures): never supervised.

Cell values: score = 1.1 - mu (GraspNet's label score) clipped to the score bins, 0 for failures (mu
NaN) and for every cell missing from the label table (collision, empty, too wide, no contact: certain
failures); widths in metres; tolerance (see `tolerance_codes`) in metres, a per-grasp annotation
computed once from the CLEAN grid (as GraspNet-1Billion ships its tolerance labels with the dataset).

Targets derived from groups of cells (docs/design.md §9; the unit of the paper's corruption, a (point,
view) with its A x D cells, is what makes each of them either fully observed or fully hidden):

* view target of (point, view): the best label score over its A x D cells (graspnet-baseline's view
  label is the max over the cells too), binned on the view bins;
* best-angle targets of (point, view, depth): the angle with the best score over the A angles (first
  on ties) is the angle target and the cell where score, width and tolerance are supervised; a
  (point, view, depth) whose best score is a failure is not graspable (angle, width, tolerance IGNORE,
  score 0);
* any unknown cell in the group makes the group's target MISSING: a target is never recomputed from
  an observed remainder (that turns missing labels into wrong ones);
* a unit overlay's scaled units (the paper's noisy protocol) change only the angle target (best angle
  index a -> round(factor * a), in the label frame) and the width target (width * factor); scores,
  views, objectness and the supervised cell stay clean.

Mapping (graspnet-baseline's matching, made explicit): each object's label views are rotated into the
camera frame; each network template view takes the nearest label view (by direction; so a label grid
with V different from the network's maps correctly, coarser or finer). In-plane angles are then
compared in the network's frame: each label angle's closing axis is expressed in the template view's
frame and goes to the nearest network angle class (mod pi; a jaw is symmetric under a half turn).
Where two label angles land in one class the better score wins; network classes that no label angle
reaches are IGNORE (graspnet-baseline instead reuses the label frame's angle 0 during training and the
template frame's at inference). Label depths go to the nearest network depth.
"""

from __future__ import annotations

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.core.vocabulary import graspnet_label_score
from simgrasp.corrupt.spec import scaled_angle_index
from simgrasp.data.source import LabelRows
from simgrasp.model.config import BinSpec, NetConfig

MISSING = -1
IGNORE = -2
# Where a cell's clean score comes from (`source_codes`): the geometry stage (an invalid cell is a
# certain failure), the analytic force-closure score, or a physics trial.
SOURCE_GEOMETRY, SOURCE_ANALYTIC, SOURCE_PHYSICS = 0, 1, 2
SOURCE_NAMES = ("geometry", "analytic", "physics")
BEST_KEYS = ("angle", "cell", "score", "width", "tol")  # best-angle targets per (point, view, depth)


def to_bin(values: np.ndarray, spec: BinSpec) -> np.ndarray:
    """Nearest bin index (int8), clamped to the ends (the numpy twin of simgrasp.model.value_to_bin)."""
    step = (spec.high - spec.low) / (spec.num - 1)
    return np.clip(np.round((np.asarray(values, np.float64) - spec.low) / step), 0, spec.num - 1).astype(np.int8)


def score_values(mu: np.ndarray) -> np.ndarray:
    """GraspNet's label score 1.1 - mu in [0, 1]; NaN mu (no friction of the list succeeds) -> 0."""
    return np.clip(graspnet_label_score(mu), 0.0, 1.0)


def fibonacci_templates(num_view: int) -> np.ndarray:
    """(V, 3) the network's template views (simgrasp.model.generate_views), in numpy float64."""
    phi = (np.sqrt(5.0) - 1.0) / 2.0
    i = np.arange(num_view, dtype=np.float64)
    z = (2.0 * i + 1.0) / num_view - 1.0
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return np.stack([r * np.cos(2 * np.pi * i * phi), r * np.sin(2 * np.pi * i * phi), z], 1)


def frames_at_angle0(approach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(y0, z0) closing and height axes (..., 3) at in-plane angle 0 (graspnetAPI / simgrasp.model)."""
    x = approach / np.linalg.norm(approach, axis=-1, keepdims=True)
    y = np.stack([-x[..., 1], x[..., 0], np.zeros_like(x[..., 0])], -1)
    n = np.linalg.norm(y, axis=-1, keepdims=True)
    vertical = n[..., 0] < 1e-8
    y = np.where(vertical[..., None], np.array([0.0, 1.0, 0.0]), y / np.maximum(n, 1e-12))
    return y, np.cross(x, y)


def label_grid_codes(labels: LabelRows, cfg: NetConfig, version: str) -> dict[str, np.ndarray]:
    """Dense codes over the label grid (P, V_l, A_l, D_l) of one version ("obs" or "clean").

    Returns score and width codes (int8); cells outside the table are failures (score class of 0,
    width IGNORE); unknown scores are MISSING. "obs" applies the overlay: hidden rows of a row overlay
    are MISSING at their clean cell (rows that land in one cell, a moved angle, keep the better score)
    and every cell of a hidden (point, view) unit is MISSING in score and width.
    """
    p, v, a, d = len(labels.point_object_id), len(labels.views), len(labels.angles), len(labels.depths)
    shape = (p, v, a, d)
    score = np.full(shape, to_bin(np.array([0.0]), cfg.score_bins)[0], dtype=np.int8)
    width = np.full(shape, IGNORE, dtype=np.int8)
    if version == "obs":
        keep = labels.observed
        ang, w, mu = labels.angle_obs, labels.width_obs, labels.score_obs
        hidden = ~labels.observed
    elif version == "clean":
        keep = np.ones(len(labels), dtype=bool)
        ang, w, mu = labels.angle_clean, labels.width_clean, labels.score_clean
        hidden = np.zeros(len(labels), dtype=bool)
    else:
        raise InputError(f"version={version!r}; use 'obs' or 'clean'")
    known = labels.score_known
    # Hidden rows: the clean cell is unknown to the learner (MISSING), in both score and width.
    hflat = np.ravel_multi_index((labels.point_index[hidden], labels.view_index[hidden],
                                  labels.angle_clean[hidden], labels.depth_index[hidden]), shape)
    score.reshape(-1)[hflat] = MISSING
    width.reshape(-1)[hflat] = MISSING
    flat = np.ravel_multi_index((labels.point_index[keep], labels.view_index[keep], ang[keep],
                                 labels.depth_index[keep]), shape)
    sc = np.where(known[keep], to_bin(score_values(mu[keep]), cfg.score_bins), MISSING).astype(np.int8)
    wc = to_bin(w[keep], cfg.width_bins)
    # Ascending score order, then numpy's in-order assignment leaves the best row of a cell last.
    order = np.argsort(sc, kind="stable")
    score.reshape(-1)[flat[order]] = sc[order]
    width.reshape(-1)[flat[order]] = wc[order]
    if version == "obs":
        score[labels.hidden_units] = MISSING
        width[labels.hidden_units] = MISSING
    return {"score": score, "width": width}


def source_codes(labels: LabelRows) -> np.ndarray:
    """(P, V_l, A_l, D_l) int8: where each cell's clean score comes from (SOURCE_*)."""
    shape = (len(labels.point_object_id), len(labels.views), len(labels.angles), len(labels.depths))
    src = np.full(shape, SOURCE_GEOMETRY, dtype=np.int8)
    flat = np.ravel_multi_index((labels.point_index, labels.view_index, labels.angle_clean, labels.depth_index),
                                shape)
    src.reshape(-1)[flat] = np.where(labels.score_from_physics, SOURCE_PHYSICS, SOURCE_ANALYTIC)  # type: ignore[arg-type]  # score_from_physics is set for label rows read from disk
    return src


def width_values(labels: LabelRows) -> np.ndarray:
    """(P, V_l, A_l, D_l) float32 clean widths, m (NaN outside the label table)."""
    shape = (len(labels.point_object_id), len(labels.views), len(labels.angles), len(labels.depths))
    out = np.full(shape, np.nan, dtype=np.float32)
    out[labels.point_index, labels.view_index, labels.angle_clean, labels.depth_index] = labels.width_clean
    return out


def observed_tolerance(tol_clean: np.ndarray, score_obs: np.ndarray) -> np.ndarray:
    """The tolerance codes the learner sees: the clean annotation where the observed score is a success,
    MISSING where the observed score is unknown, IGNORE elsewhere."""
    out = np.where(score_obs > 0, tol_clean, IGNORE).astype(np.int8)
    out[score_obs == MISSING] = MISSING
    return out


def view_targets(score: np.ndarray, cfg: NetConfig) -> np.ndarray:
    """(P, V_l) view codes from score codes (P, V_l, A_l, D_l): the best score over the unit's cells on the
    view bins; MISSING where some cell of the unit is unknown."""
    best = score.max((2, 3)).astype(np.float64)
    step = (cfg.score_bins.high - cfg.score_bins.low) / (cfg.score_bins.num - 1)
    value = cfg.score_bins.low + np.maximum(best, 0) * step
    out = to_bin(value, cfg.view_bins)
    return np.where((score == MISSING).any((2, 3)), MISSING, out).astype(np.int8)


def best_angle_targets(score: np.ndarray, width: np.ndarray, tol: np.ndarray, labels: LabelRows,
                       cfg: NetConfig, version: str) -> dict[str, np.ndarray]:
    """Best-angle targets (P, V_l, D_l) int8 of one version (see the module docstring): "angle" (label angle
    index), "cell" (label angle where score / width / tolerance are read), "score", "width", "tol"."""
    best = score.max(2)  # (P, V, D)
    arg = score.argmax(2)
    unknown = (score == MISSING).any(2)
    graspable = (best > 0) & ~unknown
    pick = arg[:, :, None, :]
    out = {
        "angle": np.where(graspable, arg, IGNORE),
        "cell": np.where(graspable, arg, IGNORE),
        "score": np.where(unknown, MISSING, best),
        "width": np.where(graspable, np.take_along_axis(width, pick, 2)[:, :, 0], IGNORE),
        "tol": np.where(graspable, np.take_along_axis(tol, pick, 2)[:, :, 0], IGNORE),
    }
    for k in ("angle", "cell", "width", "tol"):
        out[k] = np.where(unknown, MISSING, out[k])
    scaled = labels.scaled_units[:, :, None] & graspable  # type: ignore[index]  # scaled_units is set for unit overlays, the only callers
    if version == "obs" and scaled.any():
        a_l = len(labels.angles)
        f = labels.noise_factor
        out["angle"] = np.where(scaled, scaled_angle_index(arg, f, a_l), out["angle"])
        w = np.take_along_axis(width_values(labels), pick, 2)[:, :, 0]
        w_scaled = to_bin(np.clip(f * np.nan_to_num(w.astype(np.float64)), 0.0, cfg.width_bins.high), cfg.width_bins)
        out["width"] = np.where(scaled, w_scaled, out["width"])
    return {k: v.astype(np.int8) for k, v in out.items()}


def tolerance_codes(labels: LabelRows, score_codes: np.ndarray, cfg: NetConfig) -> np.ndarray:
    """Tolerance codes (P, V_l, A_l, D_l): GraspNet's tolerance is how far a grasp can move and stay good.

    simgrasp's labels carry no tolerance, so it is derived from the grid: for a successful cell
    (score class > 0), the distance from its grasp point to the nearest grasp point of the same object
    whose same (view, angle, depth) cell is a known failure, capped at the tolerance bins' top (no
    such point within it: the top). Other cells: IGNORE; cells with an unknown score: MISSING.
    """
    p = len(labels.point_object_id)
    tol = np.full(score_codes.shape, IGNORE, dtype=np.int8)
    tol[score_codes == MISSING] = MISSING
    cap = cfg.tolerance_bins.high
    flat_codes = score_codes.reshape(p, -1)
    out = tol.reshape(p, -1)
    for o in np.unique(labels.point_object_id):
        idx = np.flatnonzero(labels.point_object_id == o)
        pts = labels.points_world[idx]
        dist = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1))
        order = np.argsort(dist, axis=1, kind="stable")
        sd = np.take_along_axis(dist, order, 1)
        k = max(1, int((sd <= cap).sum(1).max()))
        nbr, nd = order[:, :k], sd[:, :k]  # neighbours within the cap, nearest first (self at 0)
        codes = flat_codes[idx]  # (n, C)
        good = codes > 0
        for r in range(len(idx)):
            cells = np.flatnonzero(good[r])
            if not len(cells):
                continue
            bad = codes[nbr[r]][:, cells] == 0  # (k, c): known failures of the neighbours
            first = np.where(bad.any(0), bad.argmax(0), k)
            d = np.where(first < k, nd[r][np.minimum(first, k - 1)], cap)
            out[idx[r], cells] = to_bin(np.minimum(d, cap), cfg.tolerance_bins)
    return tol


def map_views_and_angles(R_cam_object: np.ndarray, label_views: np.ndarray, label_angles: np.ndarray,
                         cfg: NetConfig) -> tuple[np.ndarray, np.ndarray]:
    """For each object (O, 3, 3 rotations into the sample's camera frame, reflections allowed):
    vmap (O, V_m) the label view nearest each template view, amap (O, V_m, A_l) the network angle
    class of each label angle at that view."""
    templates = fibonacci_templates(cfg.num_view)  # (V_m, 3)
    my0, mz0 = frames_at_angle0(-templates)
    ly0, lz0 = frames_at_angle0(-np.asarray(label_views, np.float64))  # object frame
    o = len(R_cam_object)
    vmap = np.zeros((o, cfg.num_view), dtype=np.int64)
    amap = np.zeros((o, cfg.num_view, len(label_angles)), dtype=np.int64)
    c, s = np.cos(label_angles), np.sin(label_angles)
    step = np.pi / cfg.num_angle
    for i, R in enumerate(R_cam_object):
        u = np.asarray(label_views, np.float64) @ R.T  # label views in the camera frame
        vm = np.argmax(templates @ u.T, axis=1)
        vmap[i] = vm
        # Closing axis of each label angle (object frame, then camera frame) at the matched view.
        y = (c[None, :, None] * ly0[vm][:, None] + s[None, :, None] * lz0[vm][:, None]) @ R.T  # (V_m, A_l, 3)
        theta = np.arctan2((y * mz0[:, None]).sum(-1), (y * my0[:, None]).sum(-1)) % np.pi
        amap[i] = np.round(theta / step).astype(np.int64) % cfg.num_angle
    return vmap, amap


def depth_map(label_depths: np.ndarray, cfg: NetConfig, tol: float = 0.005) -> np.ndarray:
    """(D_l,) the network depth index nearest each label depth (an error beyond `tol` m)."""
    md = np.asarray(cfg.depths, np.float64)
    dl = np.asarray(label_depths, np.float64)
    j = np.argmin(np.abs(dl[:, None] - md[None]), axis=1)
    far = np.abs(md[j] - dl) > tol
    if far.any():
        raise InputError(f"label depths {dl[far].tolist()} m are more than {tol} m from every network depth "
                         f"{md.tolist()}; label with the network's depths or change NetConfig.depths")
    return j


def to_model_grid(codes: np.ndarray, points: np.ndarray, point_object: np.ndarray, vmap: np.ndarray,
                  amap: np.ndarray, dmap: np.ndarray, num_angle: int, num_depth: int,
                  priority: np.ndarray | None = None) -> np.ndarray:
    """Codes (P, V_l, A_l, D_l) of the grasp points `points` (P',) → (P', V_m, D_m, A_m) on the network
    grid, IGNORE where no label angle/depth lands. `priority` (same shape as codes) decides collisions
    (highest wins; default the codes themselves)."""
    o = point_object[points]
    src = codes[points[:, None], vmap[o]]  # (P', V_m, A_l, D_l)
    pri = src if priority is None else priority[points[:, None], vmap[o]]
    ang = amap[o]  # (P', V_m, A_l)
    pn, vm, al, dl = src.shape
    out = np.full((pn, vm, num_depth, num_angle), IGNORE, dtype=np.int8)
    best = np.full(out.shape, np.iinfo(np.int16).min, dtype=np.int16)
    ii, jj = np.meshgrid(np.arange(pn), np.arange(vm), indexing="ij")
    for a in range(al):
        ta = ang[:, :, a]
        for d in range(dl):
            td = dmap[d]
            cur = best[ii, jj, td, ta]
            cand = pri[:, :, a, d].astype(np.int16)
            win = cand > cur
            best[ii[win], jj[win], td, ta[win]] = cand[win]
            out[ii[win], jj[win], td, ta[win]] = src[:, :, a, d][win]
    return out


def best_to_model_grid(best: dict[str, np.ndarray], points: np.ndarray, point_object: np.ndarray,
                       vmap: np.ndarray, amap: np.ndarray, dmap: np.ndarray, num_depth: int) -> dict[str, np.ndarray]:
    """Best-angle targets (P, V_l, D_l) of the grasp points `points` (P',) -> (P', V_m, D_m) on the network
    grid: label view by `vmap`, label angles ("angle", "cell") to network classes by `amap`, label depths
    by `dmap` (where two label depths land in one network depth the better score wins; network depths
    no label depth reaches are IGNORE)."""
    o = point_object[points]
    vm = vmap[o]  # (P', V_m)
    pn, nv = vm.shape
    out = {k: np.full((pn, nv, num_depth), IGNORE, dtype=np.int8) for k in BEST_KEYS}
    prio = np.full((pn, nv, num_depth), np.iinfo(np.int16).min, dtype=np.int16)
    amap_o = amap[o]  # (P', V_m, A_l)
    for dl, dm in enumerate(dmap):
        src = {k: best[k][points[:, None], vm, dl] for k in BEST_KEYS}  # (P', V_m)
        cand = src["score"].astype(np.int16)
        win = cand > prio[:, :, dm]
        prio[:, :, dm] = np.where(win, cand, prio[:, :, dm])
        for k in BEST_KEYS:
            val = src[k].astype(np.int64)
            if k in ("angle", "cell"):
                cls = np.take_along_axis(amap_o, np.clip(val, 0, None)[:, :, None], 2)[:, :, 0]
                val = np.where(val >= 0, cls, val)
            out[k][:, :, dm] = np.where(win, val, out[k][:, :, dm])
    return out


def view_to_model_grid(view: np.ndarray, points: np.ndarray, point_object: np.ndarray, vmap: np.ndarray
                       ) -> np.ndarray:
    """View codes (P, V_l) of the grasp points `points` (P',) -> (P', V_m): each template view takes its
    matched label view's target."""
    return view[points[:, None], vmap[point_object[points]]].astype(np.int8)
