"""The labels stage: `run_labels(config, inputs, out) -> LabelsReport` adds analytic and physics-verified
grasp labels to every accepted scene of dataset `out` (per scene: `simgrasp.labels.scene_job.label_one`),
then writes `labels_meta.json`: the analytic stage over the candidate grid, then MuJoCo trials of a
stratified sample.

Resume: a rerun keeps scenes whose labels are complete (labels.npz's sha256 is the one labels.json
records) and made with the same config hash, and redoes the rest (a scene killed mid-write has a
labels.json without its labels.npz, or a `.tmp-` file, which is removed). A scene that raises is
reported on stderr, counted in labels_meta.json with its reason, and retried by the next rerun; the
batch goes on. The run holds the exclusive lock of the dataset folder (`simgrasp.io.lock`).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from tyro.conf import OmitArgPrefixes

from simgrasp.labels.config import LabelConfig
from simgrasp.runtime.ranges import LIMITS, check_range
from simgrasp.stages.base import ParallelOptions, StageReport, elapsed

if TYPE_CHECKING:
    from simgrasp.assets.library import Library
    from simgrasp.io.dataset import SceneDataset


@dataclass(frozen=True)
class LabelsInputs:
    """What the labels stage reads besides the dataset it labels."""

    library: Path | None = None
    """object library (default: the dataset's)"""


@dataclass(frozen=True)
class LabelsConfig:
    """The label settings (`simgrasp.labels.config.LabelConfig`) and how the run goes."""

    label: Annotated[LabelConfig, OmitArgPrefixes] = field(default_factory=LabelConfig)
    threads: int | None = None
    """trial threads per worker (default: cores / workers)"""
    overwrite: bool = False
    """replace labels made with another label config"""
    no_progress: bool = False
    """no progress bar"""
    parallel: Annotated[ParallelOptions, OmitArgPrefixes] = field(default_factory=ParallelOptions)

    def check(self) -> None:
        check_range("--threads", self.threads, 1, LIMITS["threads"], integer=True)


@dataclass(frozen=True)
class LabelsReport(StageReport):
    """labels_meta.json's headline figures, and what this run did."""

    status: str
    scenes: int
    scenes_labeled: int
    scenes_failed: int
    candidates: int
    valid: int
    verified: int
    physical_success: int
    trials: int
    failed: Mapping[str, str]
    """scene id -> why it failed"""
    timings_mean_s: Mapping[str, float]
    """mean seconds per scene labelled now, of the analytic and the physics stage"""
    scenes_labeled_now: int = 0
    threads: int = 1
    time_s: float = 0.0

    @property
    def complete(self) -> bool:
        return self.status == "complete"


def run_labels(config: LabelsConfig, inputs: LabelsInputs, out: Path) -> LabelsReport:
    """Label (or resume labelling) dataset `out` (written in place). The physics sample's seed is
    `config.label.label_seed` (None: 0; `run_generate` sets it to the scenes' seed)."""
    from simgrasp.io import dataset as ds
    from simgrasp.io.lock import output_lock
    from simgrasp.runtime.parallel import check_backend

    t0 = time.perf_counter()
    config.check()
    root = Path(out)
    p = config.parallel
    check_backend(p.backend, p.worker_count(), p.address)
    dset = ds.SceneDataset(root)
    for sid in dset.scene_ids:  # every scene.json against its shard.json before any scene is labelled
        dset.scene_json(sid)
    with output_lock(root, what="dataset"):
        return _run_locked(dset, config, inputs, t0)


def with_seed(config: LabelsConfig, seed: int) -> LabelsConfig:
    """`config` with label seed `seed` where it has none."""
    if config.label.label_seed is not None:
        return config
    return dataclasses.replace(config, label=dataclasses.replace(config.label, label_seed=seed))


_WORKER: dict[str, Any] = {}


def _init_worker(root: str, config: LabelConfig, library_root: str, threads: int) -> None:
    from simgrasp.assets.library import Library

    _WORKER.update(root=Path(root), config=config, library=Library.load(library_root), threads=threads)


def _work(scene_id: int) -> dict[str, Any]:
    from simgrasp.labels.scene_job import label_one

    return label_one(_WORKER["root"], scene_id, _WORKER["config"], _WORKER["library"], _WORKER["threads"])


def _label_scenes(root: Path, todo: list[int], n_scenes: int, config: LabelsConfig, lib: Library, threads: int
                  ) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """Label the scenes `todo` (in workers); (every scene's result, {scene id: reason} of the failed)."""
    from simgrasp.core.progress import stage_bar
    from simgrasp.runtime.parallel import parallel_map

    p = config.parallel
    bar = stage_bar(n_scenes, "labels", "scene", not config.no_progress, initial=n_scenes - len(todo))
    results: list[dict[str, Any]] = []
    failed: dict[str, str] = {}
    try:
        for r in parallel_map(_work, todo, workers=p.worker_count() if len(todo) > 1 or p.backend == "ray" else 1,
                              backend=p.backend, address=p.address, initializer=_init_worker,
                              initargs=(str(root), config.label, str(lib.root), threads), cpus_per_item=threads):
            results.append(r)
            if r["status"] != "complete":
                failed[str(r["scene_id"])] = r["reason"]
                bar.write(f"labels: scene {r['scene_id']} failed: {r['reason']}", file=sys.stderr)
            bar.update(1)
    finally:
        bar.close()
    return results, failed


def _run_locked(dset: SceneDataset, config: LabelsConfig, inputs: LabelsInputs, t0: float) -> LabelsReport:
    import numpy as np

    from simgrasp.io import dataset as ds
    from simgrasp.io import labels as fmt
    from simgrasp.io.atomic import atomic_write_json, remove_temporaries
    from simgrasp.labels.scene_job import (
        check_same_config,
        labels_meta,
        library_for,
        scenes_dataset_hash,
        summarize_labels,
        trial_threads,
    )

    root = dset.root
    label = config.label
    p = config.parallel
    lib = library_for(dset, inputs.library)
    threads = trial_threads(config.threads, p.worker_count(), p.backend)
    chash = label.config_hash()
    check_same_config(root, label, chash, config.overwrite)
    parent = scenes_dataset_hash(root)
    ids = dset.scene_ids
    remove_temporaries(root)  # leftovers of a killed atomic write: labels_meta.json's
    for i in ids:
        remove_temporaries(ds.shard_dir(root, i))
    todo = [i for i in ids if not fmt.scene_labels_complete(ds.shard_dir(root, i), chash, verify=True)]
    meta_path = root / fmt.LABELS_META
    atomic_write_json(meta_path, labels_meta(dset, label, chash, parent, "incomplete", {},
                                             summarize_labels(root, ids, chash)))
    results, failed = _label_scenes(root, todo, len(ids), config, lib, threads)
    complete = all(fmt.scene_labels_complete(ds.shard_dir(root, i), chash, verify=True) for i in ids)
    failed = dict(sorted(failed.items(), key=lambda kv: int(kv[0])))
    totals = summarize_labels(root, ids, chash)
    status = "complete" if complete else "incomplete"
    atomic_write_json(meta_path, labels_meta(dset, label, chash, parent, status, failed, totals))
    ok = [r for r in results if r["status"] == "complete"]
    timing = (
        {k: float(np.mean([r["stats"]["timings_s"][k] for r in ok])) for k in ("analytic", "physics")}
        if ok
        else {}
    )
    return LabelsReport(status=status, scenes=len(ids), scenes_labeled=totals["scenes_labeled"],
                        scenes_failed=len(failed), candidates=totals["candidates"], valid=totals["valid"],
                        verified=totals["verified"], physical_success=totals["physical_success"],
                        trials=totals["trials"], failed=failed, timings_mean_s=timing, scenes_labeled_now=len(ok),
                        threads=threads, time_s=elapsed(t0))
