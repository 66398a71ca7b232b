"""Statistics and invariants of unit overlays (`missing`, `noisy`, ...) against the clean labels (numpy).

This module owns how a (point, view) unit overlay is measured on the ground truth it hides or scales,
for every score source at once (so one overlay serves training on any of them):

* cells (P x V x A x D per scene, every candidate of the grid): *known* where the source has a score
  (analytic and hybrid: every cell; physical: verified cells and the invalid cells, which are certain
  failures: collision, empty, too wide, no contact), *positive* where the known score is a success
  with GraspNet's label score 1.1 - mu > 0;
* `unit_counts` sums, per scene and per group (hidden / observed units), what the tests and `simgrasp
  stats` need: unit counts, and per source the sums S_p, S_k, S_pp, S_kk, S_pk of the units' positive and
  known cell counts (so the positive rate r = S_p / S_k and its cluster-robust standard error aggregate
  exactly over scenes), and the graspable (point, view, depth) targets (some positive angle);
* under `noisy`, per source, how many graspable targets of the scaled units change their rotation
  (the best angle index a -> round(factor * a)) and their width (width * factor).

`unit_invariants` turns the sums into the invariant verdicts of docs/design.md §7 (hidden fraction =
kappa within 4 binomial standard deviations plus the per-scene rounding of exact selection; positive
rate of hidden = of observed grasps within 4 standard errors of the difference).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from simgrasp.core.vocabulary import graspnet_label_score
from simgrasp.corrupt.spec import scaled_angle_index, scaled_width
from simgrasp.io.labels import SceneLabels

SOURCES = ("analytic", "physical", "hybrid")
GROUPS = ("hidden", "observed")


def cell_scores(labels: SceneLabels, source: str) -> tuple[np.ndarray, np.ndarray]:
    """(known, mu) over the cells (P, V, A, D) for a score source: mu NaN = failure (or unknown where
    `known` is False: physical scores of valid cells the physics stage did not verify)."""
    valid = labels.valid
    fc = np.where(valid, labels.fc_score, np.nan).astype(np.float64)
    if source == "analytic":
        return np.ones(valid.shape, dtype=bool), fc
    verified = labels.verified_dense()
    phys = labels.physical_score_dense().astype(np.float64)
    if source == "physical":
        return verified | ~valid, np.where(verified, phys, np.nan)
    return np.ones(valid.shape, dtype=bool), np.where(verified, phys, fc)


def _positive(mu: np.ndarray) -> np.ndarray:
    return graspnet_label_score(mu) > 0


def _group_sums(pos_u: np.ndarray, known_u: np.ndarray) -> dict[str, float]:
    p, k = pos_u.astype(np.float64), known_u.astype(np.float64)
    return {"n": float(len(p)), "p": float(p.sum()), "k": float(k.sum()), "pp": float((p * p).sum()),
            "kk": float((k * k).sum()), "pk": float((p * k).sum())}


def unit_counts(labels: SceneLabels, hidden: np.ndarray, scaled: np.ndarray, factor: float = 1.0,
                max_width: float = 0.10) -> dict[str, Any]:
    """Summable counts of one scene's unit overlay (see the module docstring); add with `add_unit_counts`."""
    p, v, a, d = labels.grid_shape
    hidden = np.asarray(hidden, dtype=bool)
    scaled = np.asarray(scaled, dtype=bool)
    out: dict[str, Any] = {"units": p * v, "hidden_units": int(hidden.sum()), "scaled_units": int(scaled.sum()),
                           "cells": p * v * a * d, "angles": a, "depths": d, "sources": {}}
    width = labels.width.astype(np.float64)
    for src in SOURCES:
        known, mu = cell_scores(labels, src)
        pos = _positive(mu) & known
        pos_u, known_u = pos.sum((2, 3)), known.sum((2, 3))
        graspable = pos.any(2)  # (P, V, D)
        rec: dict[str, Any] = {g: _group_sums(pos_u[m], known_u[m]) for g, m in (("hidden", hidden),
                                                                                   ("observed", ~hidden))}
        rec["graspable_hidden"] = int(graspable[hidden].sum())
        rec["graspable_observed"] = int(graspable[~hidden].sum())
        # Best angle per (point, view, depth): the largest label score, first angle on ties.
        value = np.where(pos, graspnet_label_score(mu), -1.0)
        best = value.argmax(2)  # (P, V, D)
        sel = graspable & scaled[:, :, None]
        a_best = best[sel]
        w_best = np.take_along_axis(width, best[:, :, None, :], 2)[:, :, 0, :][sel]
        rec["graspable_scaled"] = int(sel.sum())
        rec["graspable_all"] = int(graspable.sum())
        rec["rotation_changed"] = int((scaled_angle_index(a_best, factor, a) != a_best).sum())
        rec["width_changed"] = int((scaled_width(w_best, factor, max_width) != w_best.astype(np.float32)).sum())
        out["sources"][src] = rec
    return out


def add_unit_counts(total: dict[str, Any], part: dict[str, Any]) -> dict[str, Any]:
    """total += part (nested sums; `angles` / `depths` are kept, not summed)."""
    for k, v in part.items():
        if isinstance(v, dict):
            add_unit_counts(total.setdefault(k, {}), v)
        elif k in ("angles", "depths"):
            total[k] = v
        else:
            total[k] = total.get(k, 0) + v
    return total


def _ratio_and_var(s: dict[str, float]) -> tuple[float, float]:
    """Ratio estimator r = S_p / S_k and its linearised cluster variance n/(n-1) sum (p - r k)^2 / S_k^2."""
    if s.get("k", 0) <= 0:
        return float("nan"), float("nan")
    r = s["p"] / s["k"]
    n = s["n"]
    resid = max(s["pp"] - 2 * r * s["pk"] + r * r * s["kk"], 0.0)
    var = (n / max(n - 1, 1)) * resid / (s["k"] ** 2)
    return r, var


def _round(x: float, nd: int = 10) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), nd)


def unit_invariants(counts: dict[str, Any], model: str, params: dict[str, Any], n_scenes: int) -> dict[str, Any]:
    """The invariants of a unit overlay from its summed counts: fractions, positive rates, noisy changes.

    Returns {"unit", "units", "cells", "hidden", "scaled", "kappa_check", "positive_rate": {source: ...},
    "noisy": {source: ...}}; every check carries its value, tolerance and "ok".
    """
    n = max(int(counts["units"]), 1)
    out: dict[str, Any] = {"unit": "point-view", "units": int(counts["units"]), "cells": int(counts["cells"]),
                           "hidden": _round(counts["hidden_units"] / n), "scaled": _round(counts["scaled_units"] / n)}
    kappa = params.get("kappa")
    which = {"missing": "hidden", "noisy": "scaled"}.get(model)
    if which is not None and kappa is not None:
        frac = counts[f"{which}_units"] / n
        tol = 4 * math.sqrt(kappa * (1 - kappa) / n) + n_scenes / (2 * n)
        out["kappa_check"] = {"fraction": which, "value": _round(frac), "kappa": kappa, "tolerance": _round(tol),
                              "ok": bool(abs(frac - kappa) <= tol)}
    rates: dict[str, Any] = {}
    noisy: dict[str, Any] = {}
    for src, rec in counts["sources"].items():
        rh, vh = _ratio_and_var(rec["hidden"])
        ro, vo = _ratio_and_var(rec["observed"])
        tol = 4 * math.sqrt(vh + vo) if math.isfinite(vh + vo) else float("nan")
        ok = bool(abs(rh - ro) <= tol) if math.isfinite(tol) else None
        rates[src] = {"hidden": _round(rh), "observed": _round(ro), "known_hidden": int(rec["hidden"]["k"]),
                      "known_observed": int(rec["observed"]["k"]), "positive_hidden": int(rec["hidden"]["p"]),
                      "positive_observed": int(rec["observed"]["p"]), "diff": _round(rh - ro),
                      "tolerance": _round(tol), "ok": ok,
                      "graspable_targets_hidden": rec["graspable_hidden"],
                      "graspable_targets_observed": rec["graspable_observed"]}
        g = max(rec["graspable_all"], 1)
        noisy[src] = {"graspable_targets": rec["graspable_all"], "scaled_targets": rec["graspable_scaled"],
                      "rotation_changed": _round(rec["rotation_changed"] / g),
                      "width_changed": _round(rec["width_changed"] / g)}
    out["positive_rate"] = rates
    if counts["scaled_units"]:
        out["noisy"] = noisy
    return out


def format_unit_invariants(inv: dict[str, Any], model: str) -> list[str]:
    """The invariant lines `simgrasp stats --corruption NAME` prints for a unit overlay."""
    lines = []
    k = inv.get("kappa_check")
    if k is not None:
        what = "hidden" if k["fraction"] == "hidden" else "scaled"
        sym = "kappa1" if what == "hidden" else "kappa2"
        lines.append(f"  invariant {what} fraction: {k['value']:.4f} of {inv['units']} (point, view) units "
                     f"({inv['cells']} grasps); {sym} {k['kappa']:g} +- {k['tolerance']:.4f}: "
                     f"{'ok' if k['ok'] else 'FAILED'}")
    else:
        lines.append(f"  hidden fraction {inv['hidden']:.4f}, scaled fraction {inv['scaled']:.4f} of "
                     f"{inv['units']} (point, view) units")
    if inv["hidden"]:
        for src, r in inv["positive_rate"].items():
            verdict = "n/a" if r["ok"] is None else ("ok" if r["ok"] else "FAILED")
            if r["hidden"] is None or r["observed"] is None:
                lines.append(f"  invariant positive rate, {src} scores: no known cell in one group: {verdict}")
                continue
            lines.append(f"  invariant positive rate, {src} scores: hidden {r['hidden']:.5f} "
                         f"({r['positive_hidden']}/{r['known_hidden']}) vs observed {r['observed']:.5f} "
                         f"({r['positive_observed']}/{r['known_observed']}), diff {r['diff']:+.5f}, "
                         f"4 se {r['tolerance']:.5f}: {verdict}")
    for src, r in inv.get("noisy", {}).items():
        lines.append(f"  noisy, {src} scores: {r['scaled_targets']} of {r['graspable_targets']} graspable "
                     f"(point, view, depth) targets scaled; rotation changed {r['rotation_changed']:.4f}, "
                     f"width changed {r['width_changed']:.4f} of all graspable targets")
    return lines


def score_source_counts(labels: SceneLabels) -> dict[str, dict[str, int]]:
    """Per score source, over one scene's cells: known / unknown cells, positive cells and where the
    positives' scores come from (a physics trial or the analytic force closure), and the graspable
    (point, view, depth) targets (some positive angle, no unknown cell). Sum scenes with `add_unit_counts`."""
    verified = labels.verified_dense()
    out: dict[str, dict[str, int]] = {}
    for src in SOURCES:
        known, mu = cell_scores(labels, src)
        pos = _positive(mu) & known
        from_physics = pos & verified if src != "analytic" else np.zeros_like(pos)
        determined = ~(~known).any(2)
        out[src] = {"cells": int(known.size), "known": int(known.sum()), "unknown": int((~known).sum()),
                    "positive": int(pos.sum()), "positive_physics": int(from_physics.sum()),
                    "positive_analytic": int((pos & ~from_physics).sum()),
                    "graspable_targets": int((pos.any(2) & determined).sum()),
                    "determined_targets": int(determined.sum())}
    return out
