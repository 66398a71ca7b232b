"""The grid's cells: what each one is, the hash of its inputs, and running one (train + evaluate).

A cell is (corruption, method, seed). Its seed fixes the overlay's randomness and the network's
initialisation, sample order and inference sampling, so the cells of one (corruption, seed) share one
overlay and one initialisation across methods (the pairing of the paired differences).

Directory of a cell, `OUT/cells/<corruption>/<method>/s<seed>/`::

    cell.json        # the resolved inputs and their hash (the cell's key)
    run/             # the training run (simgrasp.train: checkpoint.pt, metrics.csv, summary.json)
    eval_<split>.json  # the evaluation document of each test split (written as each one finishes)
    result.json      # the cell's numbers; written last: present with the current key = finished
    timing.json      # wall seconds of training and evaluation (kept out of result.json)

A cell whose result.json holds the current key is never recomputed; a killed cell reruns from its
last training epoch and its finished evaluations; a cell whose inputs changed (another key) starts
over. Every file is written atomically.
"""

from __future__ import annotations

import json
import shutil
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simgrasp.io.atomic import atomic_write_json
from simgrasp.io.hashing import sha256_json

CELL_SCHEMA_VERSION = 1
RESULT = "result.json"


@dataclass(frozen=True)
class Corruption:
    """One row group of a table: the clean row (model None) or a corruption level."""

    slug: str  # directory name: "clean", "missing-0.5", "noisy-0.5x0.6"
    model: str | None
    kappa: float = 0.0
    factor: float | None = None

    @property
    def params(self) -> dict[str, Any]:
        if self.model is None:
            return {}
        return {"kappa": self.kappa} if self.factor is None else {"kappa": self.kappa, "factor": self.factor}

    def to_json(self) -> dict[str, Any]:
        return {"slug": self.slug, "model": self.model, "kappa": self.kappa, "factor": self.factor}


def corruptions(table: str, kappa: tuple[float, ...], factor: tuple[float, ...],
                controls: tuple[tuple[str, float], ...] = ()) -> list[Corruption]:
    """The rows of a table: clean first, then κ1 (missing) or κ2 × ε (noisy), ascending, then the
    control rows ((overlay model, κ) pairs, e.g. missing-object 0.7, the positive control that must hurt)."""
    rows = [Corruption("clean", None)]
    if table == "missing":
        rows += [Corruption(f"missing-{k:g}", "missing", float(k)) for k in sorted(kappa)]
    else:
        rows += [
            Corruption(f"noisy-{k:g}x{e:g}", "noisy", float(k), float(e))
            for k in sorted(kappa)
            for e in sorted(factor)
        ]
    rows += [Corruption(f"{model}-{k:g}", model, float(k)) for model, k in controls]
    return rows


@dataclass(frozen=True)
class CellTask:
    """Everything one cell needs, picklable (it runs in a worker process)."""

    cell_id: str  # "missing-0.5/robust/s1"
    directory: str
    key: str
    inputs: dict[str, Any]  # the resolved inputs the key hashes (written to cell.json)
    train_dataset: str
    train_config: Any  # TrainConfig
    eval_config: Any  # EvaluateConfig
    planner: dict[str, Any]
    tests: tuple[Any, ...]  # TestSet per split


def cell_key(inputs: dict[str, Any]) -> str:
    """The hash of a cell's resolved inputs (what a finished cell is recognised by)."""
    return sha256_json({"cell_schema": CELL_SCHEMA_VERSION, **inputs})


def read_result(directory: str | Path, key: str) -> dict[str, Any] | None:
    """The finished result of a cell directory if it holds key `key`, else None."""
    p = Path(directory) / RESULT
    if not p.is_file():
        return None
    try:
        doc = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return doc if doc.get("key") == key else None


def train_key(inputs: dict[str, Any]) -> str:
    """The hash of what a cell's training depends on (its training set, overlay, method, seed, config)."""
    keep = {k: inputs.get(k) for k in ("overlay", "method", "seed", "train", "versions")}
    return sha256_json({"cell_schema": CELL_SCHEMA_VERSION, "train_set": inputs["dataset"]["train"], **keep})


def _start(task: CellTask) -> Path:
    """The cell directory, emptied first when it holds another key's work (its inputs changed); a
    finished training run is kept when only the evaluation's inputs changed."""
    d = Path(task.directory)
    cj = d / "cell.json"
    new_train = train_key(task.inputs)
    if cj.is_file():
        try:
            old = json.loads(cj.read_text())
        except (OSError, json.JSONDecodeError):
            old = {}
        if old.get("key") != task.key:
            if old.get("train_key") == new_train and (d / "run" / "summary.json").is_file():
                for p in d.iterdir():
                    if p.name != "run":
                        shutil.rmtree(p) if p.is_dir() else p.unlink()
            else:
                shutil.rmtree(d)
    d.mkdir(parents=True, exist_ok=True)
    if not cj.is_file():
        doc = {"cell": task.cell_id, "key": task.key, "train_key": new_train, "inputs": task.inputs}
        atomic_write_json(cj, doc)
    return d


def scenes_digest(doc: dict[str, Any]) -> str:
    """Hash of an evaluation's per-view records (grasp scores, qualities, trial outcomes), timings left out:
    two runs that planned and judged the same grasps have the same digest."""
    return sha256_json([{k: v for k, v in s.items() if k != "timing"} for s in doc["scenes"]])


def _evaluate_split(task: CellTask, d: Path, test: Any) -> dict[str, Any]:
    from simgrasp.evaluate.report import json_safe
    from simgrasp.experiment.stages import cell_metrics, evaluate_run

    p = d / f"eval_{test.split}.json"
    doc = json.loads(p.read_text()) if p.is_file() else None
    if doc is None or doc.get("cell_key") != task.key:
        doc = json_safe(
            {
                **evaluate_run(d / "run", test, task.eval_config, task.planner, task.cell_id),
                "cell_key": task.key,
            }
        )
        atomic_write_json(p, doc)
    return {**cell_metrics(doc, test.split), "digest": scenes_digest(doc)}


def run_cell(task: CellTask) -> dict[str, Any]:
    """Train and evaluate one cell (resuming what an earlier run left); returns its result.json content."""
    from simgrasp.experiment.stages import train_run

    done = read_result(task.directory, task.key)
    if done is not None:
        return done
    d = _start(task)
    t0, c0 = time.perf_counter(), time.process_time()
    summary = train_run(task.train_dataset, task.train_config, d / "run")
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
