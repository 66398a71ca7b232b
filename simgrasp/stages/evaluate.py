"""The evaluate stage: `run_evaluate(config, inputs, out) -> EvaluateReport` evaluates grasp planners on
datasets in simulation (analytic AP, physics trials of the same grasps, clutter removal;
`simgrasp.evaluate.runner.evaluate_planner`) and writes OUT/results.json, OUT/table.md, OUT/table.json
(docs/results.md's layout) and PNG plots (`simgrasp.evaluate.report.write_outputs`).

Several datasets are pooled per split (one results document per planner, `pool_results`); clutter removal
generates its own scenes, so it runs once per planner, with the last dataset. Several planners give one
table with a row each, in the order given.
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from tyro.conf import Positional, Suppress, UseAppendAction

from simgrasp.core.errors import InputError
from simgrasp.evaluate.settings import EvaluateConfig, PlannerOptions
from simgrasp.stages.base import StageReport, elapsed

if TYPE_CHECKING:
    from simgrasp.core.planner import Planner
    from simgrasp.evaluate.runner import PlannerResults

log = logging.getLogger(__name__)

__all__ = ["EvaluateConfig", "EvaluateInputs", "EvaluateReport", "PlannerOptions", "ResultsTable", "run_evaluate"]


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
    names: Suppress[tuple[str, ...]] = ()  # the planners' own names, one per --planner (not a table label)


@dataclass(frozen=True)
class ResultsTable:
    """The results table as data (docs/results.md's layout): its columns, one row per planner (numbers in
    percent, text, or None where a column does not apply) and its notes."""

    columns: tuple[str, ...]
    rows: tuple[Mapping[str, float | str | None], ...]
    notes: tuple[str, ...]

    def to_json(self) -> dict[str, Any]:
        """{"columns", "rows", "notes"}: what OUT/table.json holds."""
        return {"columns": list(self.columns), "rows": [dict(r) for r in self.rows], "notes": list(self.notes)}


@dataclass(frozen=True)
class EvaluateReport(StageReport):
    """The results table (`markdown`, and as data) and the files written; `results` and `planners` (not
    in `to_json`) are each planner's results and the planners that made them, in the order given."""

    files: Mapping[str, str]
    markdown: str
    table: ResultsTable
    time_s: float = 0.0
    results: tuple[PlannerResults, ...] = field(default=(), repr=False, compare=False)
    planners: tuple[tuple[str, Planner], ...] = field(default=(), repr=False, compare=False)  # (label, planner)


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _debug(msg: str) -> None:
    log.debug(msg)


def run_evaluate(config: EvaluateConfig, inputs: EvaluateInputs, out: Path) -> EvaluateReport:
    """Evaluate every planner of `inputs` on its datasets and write the results into `out`."""
    t0 = time.perf_counter()
    if not inputs.datasets or not inputs.planner:
        raise InputError("evaluate: give DATASET and --planner P")
    if inputs.label and len(inputs.label) != len(inputs.planner):
        raise InputError(f"--label: give one per --planner ({len(inputs.planner)}), got {len(inputs.label)}")
    if inputs.names and len(inputs.names) != len(inputs.planner):
        raise InputError(f"EvaluateInputs.names: give one per planner ({len(inputs.planner)}), got {len(inputs.names)}")
    import dataclasses

    from simgrasp.evaluate.planners import make_planner
    from simgrasp.evaluate.report import json_safe, markdown_table, table_json, write_outputs
    from simgrasp.evaluate.runner import evaluate_planner, pool_results

    # clutter removal makes its own scenes: it runs once, with the last dataset
    datasets = inputs.datasets[-1:] if config.mode == "clutter" else inputs.datasets
    no_clutter = dataclasses.replace(config, mode="physics") if config.mode == "all" else config
    labels = inputs.label or (None,) * len(inputs.planner)
    names = inputs.names or labels
    say = _debug if config.no_progress else _stderr
    results, planners = [], []
    for spec, label, name in zip(inputs.planner, labels, names):
        planner = make_planner(spec, seed=config.planner.seed, name=label or name,
                               network=config.planner.network_options())
        if len(inputs.planner) > 1:
            say(f"evaluate: {label or spec} ({', '.join(config.modes)} on {len(datasets)} dataset(s))")
        per = [evaluate_planner(ds, planner, config if k == len(datasets) - 1 else no_clutter,
                                library=inputs.library, progress=say) for k, ds in enumerate(datasets)]
        res = per[0] if len(per) == 1 else pool_results(per, config)
        results.append(res if label is None else res.labelled(label))
        planners.append((label or spec, planner))
    docs = [r.document for r in results]
    files = write_outputs(out, docs, plots=config.plots)
    t = table_json(docs)
    return EvaluateReport(files=files, markdown=markdown_table([json_safe(d) for d in docs]),
                          table=ResultsTable(tuple(t["columns"]), tuple(t["rows"]), tuple(t["notes"])),
                          time_s=elapsed(t0), results=tuple(results), planners=tuple(planners))
