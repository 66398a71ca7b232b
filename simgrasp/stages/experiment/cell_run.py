"""Running one cell of the grid: its training run, then the evaluation of each test split, resumed
from what an earlier run left (the cell's directory: `simgrasp.experiment.cells`)."""

from __future__ import annotations

import json
import time
import traceback
from pathlib import Path
from typing import Any

from simgrasp.experiment.cells import RESULT, CellTask, read_result, scenes_digest, start_cell
from simgrasp.io.atomic import atomic_write_json
from simgrasp.stages.experiment import compose


def _evaluate_split(task: CellTask, d: Path, test: Any) -> dict[str, Any]:
    from simgrasp.evaluate.report import json_safe
    from simgrasp.experiment.data import cell_metrics

    p = d / f"eval_{test.split}.json"
    doc = json.loads(p.read_text()) if p.is_file() else None
    if doc is None or doc.get("cell_key") != task.key:
        doc = json_safe(
            {
                **compose.evaluate(d / "run", test, task.eval_config, task.planner, task.cell_id),
                "cell_key": task.key,
            }
        )
        atomic_write_json(p, doc)
    return {**cell_metrics(doc, test.split), "digest": scenes_digest(doc)}


def run_cell(task: CellTask) -> dict[str, Any]:
    """Train and evaluate one cell (resuming what an earlier run left); returns its result.json content."""
    done = read_result(task.directory, task.key)
    if done is not None:
        return done
    d = start_cell(task)
    t0, c0 = time.perf_counter(), time.process_time()
    summary = compose.train(task.train_dataset, task.train_config, task.corruption, d / "run")
    t1, c1 = time.perf_counter(), time.process_time()
    metrics = {t.split: _evaluate_split(task, d, t) for t in task.tests}
    t2, c2 = time.perf_counter(), time.process_time()
    views = sum(m["views"] for m in metrics.values())
    # CPU seconds of this process (all its threads): the cost without other jobs' contention.
    timing = {
        "train_s": t1 - t0,
        "evaluate_s": t2 - t1,
        "train_cpu_s": c1 - c0,
        "evaluate_cpu_s": c2 - c1,
        "views": views,
        "steps": summary.get("steps"),
    }
    atomic_write_json(d / "timing.json", timing)
    last = summary.get("last") or {}
    result = {
        "cell": task.cell_id,
        "key": task.key,
        "metrics": metrics,
        "train": {
            "epochs": summary.get("epochs"),
            "steps": summary.get("steps"),
            "loss": last.get("loss"),
            "objectness_acc": last.get("objectness_acc"),
        },
    }
    atomic_write_json(d / RESULT, result)
    return result


def run_cell_safely(task: CellTask) -> dict[str, Any]:
    """`run_cell`, with a failure returned as a record (the experiment reports it and goes on)."""
    t0 = time.perf_counter()
    try:
        res = run_cell(task)
        return {"status": "done", "cell": task.cell_id, "result": res, "wall_s": time.perf_counter() - t0}
    except Exception as exc:  # noqa: BLE001 - one failing cell is reported and counted; the grid goes on
        return {
            "status": "failed",
            "cell": task.cell_id,
            "reason": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(),
            "wall_s": time.perf_counter() - t0,
        }
