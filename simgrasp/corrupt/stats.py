"""Observed-vs-clean statistics of corruption overlays (`simgrasp stats DATASET --corruption NAME`).

This module owns how an overlay is measured against its clean labels and `corruption_stats`, which
does it for a whole overlay on disk: unit overlays through `simgrasp.corrupt.unit_stats` (fractions of
(point, view) units, positive rates of hidden vs observed grasps per score source, noisy changes),
row overlays as follows. Per scene `compare_counts` sums
counts and absolute changes (so scenes aggregate exactly), `ratios` turns the sums into fractions and
means, and `corruption_stats` does it for a whole overlay on disk. The corruption driver records the
same ratios in the overlay's meta.json when it writes it.

Definitions (N = label rows): fraction missing = unobserved / N; fraction changed = observed rows with
some value different from the clean one / N (`changed_of_observed` divides by the observed rows);
per field (angle, width, score, center): the fraction of the N rows whose observed value differs, and
the mean absolute change over the observed rows (`mean_abs_change`) and over the changed ones
(`mean_abs_change_changed`). Angles are compared on the pi-periodic grid (rad); scores only where both
are finite (success flips are counted apart: `success_to_failure`, `failure_to_success`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.corrupt.unit_stats import add_unit_counts, format_unit_invariants, unit_counts, unit_invariants
from simgrasp.io.labels import load_scene_labels
from simgrasp.io.overlays import UNIT_POINT_VIEW, observed_labels, overlay_unit, read_overlay_meta, unit_masks

FIELDS = ("angle", "width", "score", "center")


def compare_counts(clean_angle: np.ndarray, clean_width: np.ndarray, clean_score: np.ndarray, n_angles: int,
                   observed: np.ndarray, angle_index: np.ndarray, width: np.ndarray, score: np.ndarray,
                   changed: np.ndarray, selected: np.ndarray | None = None,
                   center_offset: np.ndarray | None = None) -> dict[str, float]:
    """Sums over one scene's rows (see the module docstring); add the dicts of several scenes to aggregate."""
    o = np.asarray(observed, dtype=bool)
    n = len(o)
    step = np.pi / n_angles
    da = np.abs(angle_index[o].astype(np.float64) - clean_angle[o].astype(np.float64)) * step % np.pi
    da = np.minimum(da, np.pi - da)
    dw = np.abs(width[o].astype(np.float64) - clean_width[o].astype(np.float64))
    s_obs, s_clean = score[o].astype(np.float64), clean_score[o].astype(np.float64)
    fin_o, fin_c = np.isfinite(s_obs), np.isfinite(s_clean)
    both = fin_o & fin_c
    ds = np.abs(s_obs - s_clean)[both]
    score_diff = (both & (np.where(both, s_obs - s_clean, 0.0) != 0)) | (fin_o != fin_c)
    if center_offset is None:
        dc = np.zeros(int(o.sum()))
    else:
        dc = np.linalg.norm(np.asarray(center_offset, dtype=np.float64)[o], axis=1)
    out: dict[str, float] = {
        "rows": n, "observed": int(o.sum()), "missing": int(n - o.sum()), "changed": int(np.count_nonzero(changed)),
        "angle_changed": int(np.count_nonzero(da > 1e-9)), "angle_abs_sum": float(da.sum()),
        "width_changed": int(np.count_nonzero(dw > 0)), "width_abs_sum": float(dw.sum()),
        "score_changed": int(np.count_nonzero(score_diff)), "score_abs_sum": float(ds.sum()),
        "score_both_finite": int(both.sum()),
        "success_to_failure": int(np.count_nonzero(fin_c & ~fin_o)),
        "failure_to_success": int(np.count_nonzero(~fin_c & fin_o)),
        "center_changed": int(np.count_nonzero(dc > 0)), "center_abs_sum": float(dc.sum()),
    }
    if selected is not None:
        out["selected"] = int(np.count_nonzero(selected))
    return out


def add_counts(total: dict[str, float], part: dict[str, float]) -> dict[str, float]:
    for k, v in part.items():
        total[k] = total.get(k, 0) + v
    return total


def ratios(c: dict[str, float]) -> dict[str, Any]:
    """Fractions and means from summed counts (see the module docstring)."""
    n = max(c.get("rows", 0), 1)
    nobs = max(c.get("observed", 0), 1)

    def f(x: float) -> float:
        return round(float(x), 10)  # stable JSON text across platforms' last-bit differences

    out: dict[str, Any] = {
        "rows": int(c.get("rows", 0)),
        "missing": f(c.get("missing", 0) / n),
        "changed": f(c.get("changed", 0) / n),
        "changed_of_observed": f(c.get("changed", 0) / nobs),
    }
    if "selected" in c:
        out["selected"] = f(c["selected"] / n)
    for fld in FIELDS:
        changed = c.get(f"{fld}_changed", 0)
        denom = max(c.get("score_both_finite", 0), 1) if fld == "score" else nobs
        out[fld] = {"changed": f(changed / n), "mean_abs_change": f(c.get(f"{fld}_abs_sum", 0.0) / denom),
                    "mean_abs_change_changed": f(c.get(f"{fld}_abs_sum", 0.0) / max(changed, 1))}
    out["score"]["success_to_failure"] = f(c.get("success_to_failure", 0) / n)
    out["score"]["failure_to_success"] = f(c.get("failure_to_success", 0) / n)
    return out


def corruption_stats(dataset: str | Path, name: str) -> dict[str, Any]:
    """Observed vs clean statistics of overlay NAME, recomputed from the files.

    Returns {"name", "model", "params", "score_source", "unit", "seed", "scenes", "counts", "ratios",
    "recorded", ...}: "ratios" are this computation's, "recorded" the ratios meta.json stored when the
    overlay was made (they agree unless the files changed). Row overlays add "columns" / "rows" (the
    figures as a table); unit overlays' "ratios" are the invariants of `unit_invariants`.
    """
    meta = read_overlay_meta(dataset, name)
    cfg = meta["config"]
    unit = overlay_unit(meta)
    ids = sorted(int(s) for s in meta["scenes"])
    total: dict[str, Any] = {}
    if unit == UNIT_POINT_VIEW:
        for sid in ids:
            m = unit_masks(dataset, sid, name)
            add_unit_counts(total, unit_counts(load_scene_labels(dataset, sid), m.hidden, m.scaled, m.factor,
                                               cfg.get("max_width", 0.10)))
        r = unit_invariants(total, cfg["model"], cfg["params"], len(ids))
        extra: dict[str, Any] = {}
    else:
        for sid in ids:
            ob = observed_labels(dataset, sid, name)
            t = ob.clean
            add_counts(total, compare_counts(t.angle_index, t.width, t.score, ob.n_angles, ob.observed,
                                             ob.angle_index, ob.width, ob.score, ob.changed,
                                             center_offset=ob.center_offset))
        r = ratios(total)
        extra = {"columns": list(TABLE_COLUMNS), "rows": table_rows(r)}
    return {"name": name, "model": cfg["model"], "params": cfg["params"], "score_source": cfg["score_source"],
            "unit": unit, "seed": meta["seed"], "scenes": len(ids), "counts": total, "ratios": r,
            "recorded": meta.get("ratios"), **extra}


TABLE_COLUMNS = ("field", "unit", "missing", "changed", "mean_abs_change", "mean_abs_change_changed")
UNITS = {"angle": "rad", "width": "m", "score": "mu", "center": "m"}


def table_rows(r: dict[str, Any]) -> list[dict[str, Any]]:
    """The ratios as table rows: "all" (fraction missing / changed of all rows), then one row per field."""
    rows = [{"field": "all", "unit": "-", "missing": r["missing"], "changed": r["changed"],
             "mean_abs_change": None, "mean_abs_change_changed": None}]
    for fld in FIELDS:
        x = r[fld]
        rows.append({"field": fld, "unit": UNITS[fld], "missing": r["missing"], "changed": x["changed"],
                     "mean_abs_change": x["mean_abs_change"], "mean_abs_change_changed": x["mean_abs_change_changed"]})
    return rows


def format_corruption_stats(stats: dict[str, Any]) -> str:
    """A plain-text report of `corruption_stats` output (invariant lines for unit overlays, a table for rows)."""
    r = stats["ratios"]
    params = ", ".join(f"{k}={v}" for k, v in stats["params"].items()) or "-"
    if stats.get("unit") == UNIT_POINT_VIEW:
        head = (f"overlay {stats['name']}: model {stats['model']} ({params}), unit (point, view), seed "
                f"{stats['seed']}, {stats['scenes']} scenes, {r['units']} units, {r['cells']} grasps")
        return "\n".join([head, *format_unit_invariants(r, stats["model"])])
    lines = [
        (f"overlay {stats['name']}: model {stats['model']} ({params}), score {stats['score_source']}, "
         f"seed {stats['seed']}, {stats['scenes']} scenes, {r['rows']} label rows"),
        f"  fraction missing  {r['missing']:.4f}",
        f"  fraction changed  {r['changed']:.4f}  (of observed rows: {r['changed_of_observed']:.4f})",
        f"  {'field':<8}{'changed':>10}{'mean |d| (observed)':>22}{'mean |d| (changed)':>21}  unit",
    ]
    for fld in FIELDS:
        x = r[fld]
        lines.append(f"  {fld:<8}{x['changed']:>10.4f}{x['mean_abs_change']:>22.6f}"
                     f"{x['mean_abs_change_changed']:>21.6f}  {UNITS[fld]}")
    lines.append(f"  success -> failure {r['score']['success_to_failure']:.4f}, "
                 f"failure -> success {r['score']['failure_to_success']:.4f}")
    return "\n".join(lines)
