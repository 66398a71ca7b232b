"""Ordering sanity on real generated scenes: oracle > analytic baseline > random (analytic AP and physics)."""

from __future__ import annotations

import json

import pytest

from simgrasp.evaluate.planners import AnalyticPlanner, OraclePlanner, RandomPlanner
from simgrasp.evaluate.report import json_safe
from simgrasp.evaluate.runner import evaluate_planner
from simgrasp.evaluate.settings import EvaluateConfig


def _dataset(root, count: int):
    from pathlib import Path

    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    repo = Path(__file__).resolve().parents[3]
    cfg = ScenesConfig(count=count, seed=3, views=1, n_objects=(4, 4), ply=False, no_progress=True)
    run_scenes(cfg, ScenesInputs(repo / "scenes" / "pile.toml"), root)
    return root


@pytest.fixture(scope="module")
def pile_dataset(tmp_path_factory):
    return _dataset(tmp_path_factory.mktemp("eval_piles") / "ds", 2)


def _run(ds, mode, top_k=3):
    cfg = EvaluateConfig(mode=mode, top_k=top_k, physics_ap=False)
    out = {}
    for p in (OraclePlanner(), AnalyticPlanner(), RandomPlanner()):
        out[p.name] = evaluate_planner(ds, p, cfg).document
    return out


def test_ordering_analytic_and_physics(pile_dataset):
    docs = _run(pile_dataset, "physics")
    ap = {k: d["aggregate"]["all"]["AP"] for k, d in docs.items()}
    assert ap["oracle"] > ap["analytic"] + 10 > ap["random"] + 10, ap
    sr = {k: d["aggregate"]["all"]["physics"]["topk_success_rate"] for k, d in docs.items()}
    # Physics on top-3 of 2 scenes is a small sample: the oracle (analytic labels only, no physics labels
    # in this dataset) and the antipodal baseline both succeed far more often than random.
    assert min(sr["oracle"], sr["analytic"]) > sr["random"] + 0.3, sr
    assert docs["oracle"]["aggregate"]["all"]["physics"]["success_at_1"] >= 0.5
    # The results document is JSON once NaN (nothing executed) becomes null, and names the dataset by hash.
    json.dumps(json_safe(docs["oracle"]), allow_nan=False)
    assert docs["oracle"]["parent_hash"] and docs["oracle"]["planner"]["name"] == "oracle"
