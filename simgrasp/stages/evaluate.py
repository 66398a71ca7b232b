"""The evaluate stage: `run_evaluate(config, inputs, out) -> EvaluateReport` evaluates grasp planners on
datasets in simulation (analytic AP, physics trials of the same grasps, clutter removal;
`simgrasp.evaluate.runner.evaluate_dataset`) and writes OUT/results.json, OUT/table.md, OUT/table.json
(docs/results.md's layout) and PNG plots (`simgrasp.evaluate.report.write_outputs`).

Several datasets are pooled per split (one results document per planner, `merge_docs`); clutter removal
generates its own scenes, so it runs once per planner, with the last dataset. Several planners give one
table with a row each, in the order given.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from tyro.conf import Positional, UseAppendAction

from simgrasp.core.errors import InputError
from simgrasp.stages.base import StageReport, elapsed, int_list


@dataclass(frozen=True)
class EvaluateInputs:
    """What the evaluate stage reads: datasets and planners."""

    datasets: Positional[tuple[Path, ...]]
    """dataset directories (`simgrasp scenes` / `simgrasp generate`); several are pooled per split"""
    planner: Annotated[tuple[str, ...], UseAppendAction]
    ("RUN_DIR | CHECKPOINT | analytic | random | oracle | grasps:FOLDER (a `simgrasp train` run, a "
     "checkpoint, a built-in planner or a folder of GraspGroup .npy files named scene_XXXXX/VVVV.npy); "
     "repeatable")
    label: Annotated[tuple[str, ...], UseAppendAction] = ()
    """the planners' names in the table, one per --planner (default: their own names)"""
    library: Path | None = None
    """object library (default: the dataset's)"""


@dataclass(frozen=True)
class EvaluateConfig:
    """What is measured and how (`simgrasp.evaluate.config.EvalConfig`)."""

    split: str = "all"
    """seen | similar | novel | all (reported per split)"""
    mode: Literal["analytic", "physics", "clutter", "all"] = "analytic"
    """analytic AP; physics (AP + trials of the same grasps); clutter removal; all"""
    scenes: int | None = None
    """evaluate only the first N scenes of the split"""
    views: str = "0"
    """comma-separated view ids per scene, or 'all'"""
    top_k: int = 10
    """physics: grasps executed per view"""
    no_physics_ap: bool = False
    """physics: skip the physical-score bisection"""
    trial: Literal["fast", "reference", "fastest"] = "fast"
    """trial protocol levers"""
    threads: int = 2
    """trial threads"""
    rounds: int = 2
    """clutter: rounds per seed"""
    clutter_seeds: str = "0,1"
    """clutter: comma-separated seeds"""
    clutter_family: Literal["pile", "packed"] = "pile"
    """clutter: scene family"""
    seed: int = 0
    """seed of the random / analytic planners"""
    no_collision_filter: bool = False
    ("judge planners' grasps as returned (default: graspnet-baseline's test-time collision check on the "
     "observed cloud, 1 cm voxels, threshold 0.01, for every planner but the oracle)")
    contact_rule: Literal["crossing", "graspnetapi"] = "crossing"
    ("AP force closure: crossing (the labels' rule: a finger's contact may lie past the grasp centre, where "
     "coupled fingers push the object) or graspnetapi (graspnetAPI's rule: each finger only on its own half "
     "of the grasp line)")
    no_plots: bool = False
    """no PNG plots"""
    passes: int | None = None
    """network planners: forward passes on different point subsets of a view, grasps pooled (default 16)"""
    width_scale: float | None = None
    """network planners: decoded widths x this (default 1.2, graspnet-baseline's)"""
    no_tolerance: bool = False
    """network planners: rank by the score head alone (default: score x predicted tolerance)"""
    no_view_weight: bool = False
    """network planners: do not multiply the score by the chosen view's predicted view score"""
    no_cloud_check: bool = False
    """network planners: keep grasps whose gripper meets the observed cloud (default: dropped)"""

    def network_options(self) -> dict[str, Any]:
        """`NetworkPlanner` keyword arguments of these settings (docs/results.md, "Decoding")."""
        if self.passes is not None and self.passes < 1:
            raise InputError(f"--passes {self.passes}: use 1 or more")
        if self.width_scale is not None and not self.width_scale > 0:
            raise InputError(f"--width-scale {self.width_scale}: use a number > 0")
        opts: dict[str, Any] = {"use_tolerance": not self.no_tolerance, "view_weight": not self.no_view_weight,
                                "cloud_check": not self.no_cloud_check}
        if self.passes is not None:
            opts["passes"] = self.passes
        if self.width_scale is not None:
            opts["width_scale"] = self.width_scale
        return opts

    def eval_config(self, library: Path | None = None) -> Any:
        """The `EvalConfig` of these settings."""
        from simgrasp.evaluate.cloud_filter import CollisionFilterConfig
        from simgrasp.evaluate.config import APConfig, ClutterConfig, EvalConfig, PhysicsEvalConfig

        modes = ("analytic", "physics", "clutter") if self.mode == "all" else \
            ("analytic", "physics") if self.mode == "physics" else (self.mode,)
        return EvalConfig(
            modes=modes, split=self.split, max_scenes=self.scenes,
            views=None if self.views == "all" else int_list(self.views, "--views"),
            ap=APConfig(contact_rule=self.contact_rule),
            collision_filter=CollisionFilterConfig(enabled=not self.no_collision_filter),
            physics=PhysicsEvalConfig(top_k=self.top_k, physics_ap=not self.no_physics_ap, trial=self.trial,
                                      threads=self.threads),
            clutter=ClutterConfig(rounds=self.rounds, seeds=int_list(self.clutter_seeds, "--clutter-seeds") or (),
                                  family=self.clutter_family,
                                  split=self.split if self.split in ("seen", "similar", "novel") else "seen",
                                  library=str(library) if library else None),
            plots=not self.no_plots)

    def check(self) -> None:
        self.eval_config()
        self.network_options()


@dataclass(frozen=True)
class EvaluateReport(StageReport):
    """The results table (markdown and JSON) and the files written; `docs` and `planners` (not in
    `to_json`) are the results documents and the planners that made them."""

    files: dict[str, str]
    table: str
    table_json: dict[str, Any]
    time_s: float = 0.0
    docs: list[dict[str, Any]] = field(default_factory=list, repr=False, compare=False)
    planners: list[tuple[str, Any]] = field(default_factory=list, repr=False, compare=False)


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run_evaluate(config: EvaluateConfig, inputs: EvaluateInputs, out: Path, *,
                 progress: Callable[[str], None] | None = None) -> EvaluateReport:
    """Evaluate every planner of `inputs` on its datasets and write the results into `out`."""
    t0 = time.perf_counter()
    if not inputs.datasets or not inputs.planner:
        raise InputError("evaluate: give DATASET and --planner P")
    if inputs.label and len(inputs.label) != len(inputs.planner):
        raise InputError(f"--label: give one per --planner ({len(inputs.planner)}), got {len(inputs.label)}")
    from simgrasp.evaluate.demo import merge_docs
    from simgrasp.evaluate.planners import make_planner
    from simgrasp.evaluate.report import json_safe, markdown_table, table_json, write_outputs
    from simgrasp.evaluate.runner import evaluate_dataset

    say = progress or _stderr
    ecfg = config.eval_config(inputs.library)
    pooled = dataclasses.replace(ecfg, modes=tuple(m for m in ecfg.modes if m != "clutter"))
    labels = inputs.label or (None,) * len(inputs.planner)
    docs, planners = [], []
    for spec, label in zip(inputs.planner, labels):
        planner = make_planner(spec, seed=config.seed, name=label, network=config.network_options())
        if len(inputs.planner) > 1:
            say(f"evaluate: {label or spec} ({', '.join(ecfg.modes)} on {len(inputs.datasets)} dataset(s))")
        per = [evaluate_dataset(ds, planner, ecfg if k == len(inputs.datasets) - 1 else pooled,
                                library=inputs.library, progress=say) for k, ds in enumerate(inputs.datasets)]
        doc = per[0] if len(per) == 1 else merge_docs(per, ecfg)
        if label is not None:
            doc["planner"]["label"] = label
        docs.append(doc)
        planners.append((label or spec, planner))
    files = write_outputs(out, docs, plots=ecfg.plots)
    return EvaluateReport(files=files, table=markdown_table([json_safe(d) for d in docs]), table_json=table_json(docs),
                          time_s=elapsed(t0), docs=docs, planners=planners)
