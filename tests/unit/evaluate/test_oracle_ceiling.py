"""The oracle is a ceiling by construction: on generated pile, packed and bin scenes (with their labels),
its AP is at least every other planner's, in every view, and none of its grasps collides in the evaluator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from simgrasp.evaluate.planners import AnalyticPlanner, OraclePlanner, RandomPlanner
from simgrasp.evaluate.runner import evaluate_planner
from simgrasp.evaluate.settings import EvaluateConfig

REPO = Path(__file__).resolve().parents[3]


def _labelled(root: Path, family: str) -> Path:
    from simgrasp.candidates import CandidateConfig
    from simgrasp.labels.config import LabelConfig
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels
    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    cfg = ScenesConfig(count=1, seed=41, views=2, n_objects=(5, 5), ply=False, no_progress=True)
    run_scenes(cfg, ScenesInputs(REPO / "scenes" / f"{family}.toml"), root)
    cand = CandidateConfig(n_points=24, n_views=24, n_angles=6, cache_dir=str(root.parent / "cand"))
    run_labels(LabelsConfig(LabelConfig(candidates=cand, physics_budget=0), threads=1, no_progress=True),
               LabelsInputs(), root)
    return root


@pytest.mark.parametrize("family", ["pile", "packed", "bin"])
def test_oracle_is_at_least_every_planner_in_every_view(tmp_path, family):
    ds = _labelled(tmp_path / "ds", family)
    cfg = EvaluateConfig(mode="analytic")
    planners = (OraclePlanner(), AnalyticPlanner(), RandomPlanner())
    docs = {p.name: evaluate_planner(ds, p, cfg).document for p in planners}
    views = {k: [v for s in d["scenes"] for v in s["views"]] for k, d in docs.items()}
    for v_oracle, *others in zip(views["oracle"], views["analytic"], views["random"]):
        assert v_oracle["ap"]["n_collision"] == 0 and v_oracle["ap"]["n_empty"] == 0
        assert all(q > 0 for q in v_oracle["ap"]["quality"])  # every grasp it puts forward succeeds
        for v in others:
            assert v_oracle["AP"] >= v["AP"], (family, v_oracle["AP"], v["AP"])
    ap = {k: d["aggregate"]["all"]["AP"] for k, d in docs.items()}
    print(family, ap)
    assert ap["oracle"] >= ap["analytic"] >= ap["random"], ap
    assert np.isfinite(ap["oracle"]) and ap["oracle"] > 0
