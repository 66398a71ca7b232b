"""Physics evaluation of the grasps the AP ranked: the same top-k executed as MuJoCo trials.

For one scene view, the first `top_k` grasps of the AP's ranking (`simgrasp.evaluate.ap.ViewAP`, already
NMS-ed, assigned to objects and sorted by score) run in a fresh copy of the settled scene
(`simgrasp.physics.trials.run_trials`: every trial starts from the stored scene state), each aimed at the
object it was assigned to:

* at each target's own friction in the scene: success@1 (the best grasp), the top-k success rate and
  the failure reasons;
* physics AP: each grasp's physical score (the smallest mu of the AP's friction list at which its trial
  succeeds, `simgrasp.physics.score.physical_scores`) takes the place of force closure in
  precision@k(mu), k = 1..top_k;
* agreement: the analytic verdict of the same grasp (0 < quality <= mu) against the physical one
  (physical score <= mu) at every mu of the list, and the analytic verdict at the scene's friction
  against the trial's success.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.evaluate.ap import ViewAP, precision_at_k
from simgrasp.evaluate.config import PhysicsEvalConfig
from simgrasp.scenes.spec import SceneSpec


def evaluate_view_physics(view: ViewAP, spec: SceneSpec, library: Library, config: PhysicsEvalConfig,
                          trial_model: Any = None) -> dict[str, Any]:
    """Trials of the top `config.top_k` grasps of one view; returns the per-view record (JSON-ready).

    `trial_model` reuses a compiled `TrialModel` of this scene and `config.trial_config()` (one per
    scene, shared by its views).
    """
    from simgrasp.core.vocabulary import REASONS, SUCCESS
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.score import physical_scores
    from simgrasp.physics.trials import run_trials

    k = min(config.top_k, len(view.grasps))
    fr = tuple(config.friction)
    if k == 0:
        return {"n_executed": 0, "success": [], "reason": [], "physical_score": [], "analytic_quality": [],
                "target_friction": [], "precision": np.zeros((config.top_k, len(fr))).tolist(),
                "analytic_precision": np.zeros((config.top_k, len(fr))).tolist(), "trials": 0}
    g = view.grasps[np.arange(k)]
    targets = g.object_id
    tm = trial_model if trial_model is not None else TrialModel(spec, library, config.trial_config())
    res = run_trials(tm, g, targets)
    success = res.outcome == SUCCESS
    trials = len(res)
    if config.physics_ap:
        ps = physical_scores(tm, g, targets)
        phys = np.where(np.isfinite(ps.score), ps.score, -1.0)
        trials += ps.total_trials
    else:
        phys = np.full(k, np.nan)
    q = view.quality[:k]
    mu_obj = np.array([spec.objects[int(t)].friction for t in targets])
    return {
        "n_executed": int(k),
        "success": success.astype(int).tolist(),
        "reason": [REASONS[r] for r in res.reason],
        "lifted_object": res.lifted_object.astype(int).tolist(),
        "physical_score": [float(x) for x in phys],
        "analytic_quality": [float(x) for x in q],
        "target_friction": [float(x) for x in mu_obj],
        "precision": precision_at_k(phys, fr, config.top_k).tolist() if config.physics_ap else None,
        "analytic_precision": precision_at_k(q, fr, config.top_k).tolist(),
        "trials": int(trials),
    }


def agreement(records: list[dict[str, Any]], friction: tuple[float, ...]) -> dict[str, Any]:
    """Analytic vs physics verdicts of the same grasps, pooled over views (counts and rates)."""
    q = np.array([x for r in records for x in r["analytic_quality"]], dtype=np.float64)
    s = np.array([x for r in records for x in r["success"]], dtype=bool)
    mu = np.array([x for r in records for x in r["target_friction"]], dtype=np.float64)
    out: dict[str, Any] = {"n_grasps": len(q)}
    if not len(q):
        return out
    a = (q > 0) & (q <= mu)  # analytic success at the object's own friction
    out["at_scene_friction"] = {
        "both_success": int(np.sum(a & s)), "analytic_only": int(np.sum(a & ~s)),
        "physics_only": int(np.sum(~a & s)), "both_fail": int(np.sum(~a & ~s)),
        "agreement": float(np.mean(a == s)),
    }
    phys = np.array([x for r in records for x in r["physical_score"]], dtype=np.float64)
    if np.all(np.isfinite(phys)):
        per_mu = {}
        for m in friction:
            am = (q > 0) & (q <= m)
            pm = (phys > 0) & (phys <= m)
            per_mu[f"{m:g}"] = float(np.mean(am == pm))
        out["per_mu_agreement"] = per_mu
    return out


def summarize_physics(records: list[dict[str, Any]], friction: tuple[float, ...]) -> dict[str, Any]:
    """success@1, top-k success rate, physics AP (and the analytic AP of the same k) and reasons."""
    ran = [r for r in records if r["n_executed"] > 0]
    s1 = [r["success"][0] for r in ran]
    alls = [x for r in ran for x in r["success"]]
    reasons: dict[str, int] = {}
    for r in ran:
        for name in r["reason"]:
            reasons[name] = reasons.get(name, 0) + 1
    out: dict[str, Any] = {
        "views": len(records),
        "views_with_grasps": len(ran),
        # A view with no grasp is a failure at 1 (the planner found nothing to execute).
        "success_at_1": float(np.sum(s1) / len(records)) if records else float("nan"),
        "topk_success_rate": float(np.mean(alls)) if alls else float("nan"),
        "grasps_executed": len(alls),
        "trials": int(sum(r["trials"] for r in records)),
        "reasons": dict(sorted(reasons.items())),
        "agreement": agreement(ran, friction),
    }
    from simgrasp.evaluate.ap import ap_summary

    if records and all(r["precision"] is not None for r in records):
        p = np.array([r["precision"] for r in records])
        out.update({f"phys_{k}": v for k, v in ap_summary(p, friction).items()})
    pa = np.array([r["analytic_precision"] for r in records]) if records else np.zeros((0, 1, len(friction)))
    out.update({f"analytic_topk_{k}": v for k, v in ap_summary(pa, friction).items()})
    return out
