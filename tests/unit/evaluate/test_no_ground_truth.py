"""Planners see sensor data only, on a really generated dataset (`simgrasp generate` through the API):
the observation holds the stored cloud and camera pose of the view and nothing else; only the oracle is
told the scene, through `set_truth`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from simgrasp.core.planner import IDENTITY_FIELDS, SENSOR_FIELDS, Observation
from simgrasp.evaluate.oracle import SceneTruth
from simgrasp.evaluate.planners import OraclePlanner, RandomPlanner
from simgrasp.evaluate.runner import evaluate_planner
from simgrasp.evaluate.settings import EvaluateConfig


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """`simgrasp generate --family scenes/pile.toml --count 2 --views 2` with 3 objects and a small physics budget."""
    from simgrasp.labels.config import LabelConfig
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels
    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    root = tmp_path_factory.mktemp("generated") / "ds"
    repo = Path(__file__).resolve().parents[3]
    cfg = ScenesConfig(count=2, seed=11, views=2, n_objects=(3, 3), ply=False, no_progress=True)
    run_scenes(cfg, ScenesInputs(repo / "scenes" / "pile.toml"), root)
    run_labels(LabelsConfig(LabelConfig(physics_budget=4, label_seed=0), no_progress=True), LabelsInputs(), root)
    return root


class _Recorder:
    """A cloud planner that keeps every observation it is given (and would keep any truth)."""

    name = "recorder"

    def __init__(self):
        self.seen: list = []

    def plan(self, observation):
        self.seen.append(observation)
        return RandomPlanner(n_grasps=60).plan(observation)


class _RecordingOracle(OraclePlanner):
    def __init__(self):
        super().__init__()
        self.truths: list = []

    def set_truth(self, truth):
        self.truths.append(truth)
        super().set_truth(truth)


def test_planners_receive_no_ground_truth(generated):
    from simgrasp.assets.library import Library
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.scenes.spec import SceneSpec

    dset = SceneDataset(generated)
    cfg = EvaluateConfig(views=(0, 1))
    rec = _Recorder()
    doc = evaluate_planner(generated, rec, cfg).document
    assert len(rec.seen) == 2 * len(dset.scene_ids) == 4
    fields = {f.name for f in dataclasses.fields(Observation)}
    assert fields == set(SENSOR_FIELDS) | set(IDENTITY_FIELDS)
    for obs in rec.seen:
        assert type(obs) is Observation
        for name in fields:
            assert not isinstance(getattr(obs, name), (SceneSpec, Library, Path, dict, list)), name
        pts, _ids = dset.cloud(obs.scene_id, obs.view)  # the stored cloud; the per-point object ids stay behind
        np.testing.assert_array_equal(obs.points_world, np.asarray(pts, dtype=np.float64))
        np.testing.assert_array_equal(obs.T_world_camera, dset.views(obs.scene_id)["T_world_camera"][obs.view])
        assert not hasattr(obs, "spec") and not hasattr(obs, "library") and not hasattr(obs, "dataset")
    assert not hasattr(rec, "truths")
    # Every planned view went through the collision filter and says how many grasps it removed.
    views = [v for s in doc["scenes"] for v in s["views"]]
    assert all(v["filter_applied"] and v["n_planned"] >= v["ap"]["n_input"] for v in views)

    oracle = _RecordingOracle()
    odoc = evaluate_planner(generated, oracle, cfg).document
    # Told the scene before each of its views, one SceneTruth per scene.
    assert [t.spec.scene_id for t in oracle.truths] == [sid for sid in dset.scene_ids for _ in (0, 1)]
    assert oracle.truths[0] is oracle.truths[1] and oracle.truths[1] is not oracle.truths[2]
    assert all(isinstance(t, SceneTruth) and t.labels_dataset == generated for t in oracle.truths)
    assert all(not v["filter_applied"] for s in odoc["scenes"] for v in s["views"])
    # The truth is worth something: the oracle (the scenes' own labels) outranks the cloud planner.
    assert odoc["aggregate"]["all"]["AP"] > doc["aggregate"]["all"]["AP"]


def test_oracle_without_truth_is_an_error():
    from simgrasp.core.errors import InputError

    with pytest.raises(InputError, match="set_truth"):
        OraclePlanner().plan(Observation(np.zeros((3, 3)), np.eye(4), scene_id=0, view=0))
