"""The grid's cells: what each one is, the hash of its inputs, and its directory (running one, train +
evaluate, is `simgrasp.stages.experiment.cell_run`).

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
    corruption: str | None = None  # the overlay the cell trains on (None: clean labels)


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


def start_cell(task: CellTask) -> Path:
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
