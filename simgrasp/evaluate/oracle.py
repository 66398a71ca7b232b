"""The oracle: ground truth as a planner (a ceiling for the metrics), holding that truth itself.

Observations carry sensor data only (`simgrasp.core.planner.Observation`). A planner that reads the
ground truth says so by implementing `GroundTruthPlanner.set_truth`: the evaluation hands it the scene
(`SceneTruth`: the settled SceneSpec, its object library and, when the scene comes from a labeled
dataset, that dataset) before it plans that scene's views; every other planner never receives it.
Such planners see no cloud and are exempt from the cloud collision filter.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.core.planner import Observation
from simgrasp.core.vocabulary import graspnet_label_score
from simgrasp.scenes.spec import SceneSpec


@dataclass(frozen=True, eq=False)
class SceneTruth:
    """What the evaluation knows of a scene that planners do not see."""

    spec: SceneSpec  # the settled scene (objects, poses, frictions)
    library: Library  # the library of its objects
    labels_dataset: Path | None = None  # the dataset holding this scene's labels, if it has them
    judge: Any = None  # the evaluation's `SceneGeometry` of this scene (None: built with the default APConfig)


@runtime_checkable
class GroundTruthPlanner(Protocol):
    """A planner that reads the ground truth (an oracle): it is told the scene before planning it."""

    name: str

    def set_truth(self, truth: SceneTruth) -> None:
        """Hold `truth` for the following `plan` calls (until the next `set_truth`)."""
        ...

    def plan(self, observation: Observation) -> GraspSet:
        ...


@dataclass
class OraclePlanner:
    """Ground truth as a planner: the scene's valid, force-closed labels as the AP evaluator judges them.

    Candidates: the dataset's labels (`simgrasp generate`), else the scene's analytic labels from its
    exact geometry (`label_scene_analytic`, cached per object). Each is judged by the evaluator's own
    step 5 (`simgrasp.evaluate.ap.judge_grasps`: the one collision rule, emptiness, force closure on the
    object the AP assigns it to); failures are dropped and the rest rank by that quality (smaller mu
    first), then physically verified successes (smaller physical mu first), then the label's own
    score. NMS and the per-object cut are applied as the AP applies them, so the AP sees the best
    grasps of every object: a ceiling by construction (tested against the other planners on generated
    pile, packed and bin data). The oracle ignores the observation's cloud: it is not a perception method.
    """

    max_grasps: int = 2000
    use_labels: bool = True
    name: str = "oracle"
    _truth: SceneTruth | None = field(default=None, repr=False)
    _grasps: GraspSet | None = field(default=None, repr=False)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "kind": "oracle", "max_grasps": self.max_grasps, "use_labels": self.use_labels}

    def set_truth(self, truth: SceneTruth) -> None:
        if truth is not self._truth:
            self._truth, self._grasps = truth, None  # one scene at a time: bounded memory

    def plan(self, observation: Observation) -> GraspSet:
        if self._truth is None:
            raise InputError("the oracle planner holds no scene truth: evaluate it with evaluate_planner or "
                             "clutter_removal, or call set_truth(SceneTruth(spec, library)) before plan")
        if observation.scene_id is not None and int(observation.scene_id) != int(self._truth.spec.scene_id):
            raise InputError(f"the oracle holds scene {self._truth.spec.scene_id} but was asked to plan scene "
                             f"{observation.scene_id}; call set_truth with that scene first")
        if self._grasps is None:
            self._grasps = self._best(self._truth, *self._scene_grasps(self._truth))
        return self._grasps

    def _scene_grasps(self, truth: SceneTruth) -> tuple[GraspSet, np.ndarray]:
        """Candidate grasps (score: the label's) and their physical scores (NaN: not verified)."""
        sid = int(truth.spec.scene_id)
        if self.use_labels and truth.labels_dataset is not None:
            from simgrasp.io.labels import labeled_scene_ids, load_scene_labels

            if sid in labeled_scene_ids(Path(truth.labels_dataset)):
                lab = load_scene_labels(truth.labels_dataset, sid)
                cells = np.flatnonzero(lab.valid.reshape(-1) & np.isfinite(lab.fc_score.reshape(-1)))
                fc = lab.fc_score.reshape(-1)[cells].astype(np.float64)
                phys = lab.physical_score_dense().reshape(-1)[cells].astype(np.float64)
                return lab.to_graspset(cells, graspnet_label_score(fc)), phys
        from simgrasp.candidates.scene import label_scene_analytic

        al = label_scene_analytic(truth.spec, truth.library)
        g = al.to_graspset("graspnet", mask=al.valid & al.force_closed)
        return g, np.full(len(g), np.nan)

    def _best(self, truth: SceneTruth, g: GraspSet, phys: np.ndarray) -> GraspSet:
        from simgrasp.evaluate.ap import SceneGeometry, clip_widths, grasp_nms, judge_grasps, select_top

        scene = truth.judge if truth.judge is not None else SceneGeometry(truth.spec, truth.library)
        cfg = scene.config
        g = clip_widths(g, cfg.geometry.max_width)
        g = GraspSet(g.score, g.width, g.height, g.depth, g.rotation, g.translation, scene.assign(g.translation))
        quality, _, _ = judge_grasps(g, scene, cfg)
        ok = quality > 0
        g, quality, phys = g[ok], quality[ok], phys[ok]
        # Lower evaluator mu first (it counts at every larger mu); within one mu, physical successes
        # (smaller physical mu first), then the label's own score (in [0, 1]).
        score = -100.0 * quality + np.where(np.isfinite(phys), 2.0 + graspnet_label_score(phys), 0.0) \
            + np.clip(g.score, 0.0, 1.0)
        g = GraspSet(score, g.width, g.height, g.depth, g.rotation, g.translation, g.object_id)
        g = g[grasp_nms(g, cfg.nms_translation, cfg.nms_rotation)]
        g = g[select_top(g.score, g.object_id, cfg.top_per_object, self.max_grasps)]
        return g[: self.max_grasps]
