"""The labels stage: add analytic and physics labels to every accepted scene of a scenes dataset.

`run_labels(dataset, config, workers)` writes per scene `labels.json` then `labels.npz`
(`simgrasp.io.labels.write_scene_labels`, atomic; labels.npz present = complete) and
`DATASET/labels_meta.json` (artifact_meta: label schema, resolved config, versions, base seed, parent =
the scenes dataset's hash, counts, failed scenes with their reasons).

Resume: a rerun keeps scenes whose labels are complete (labels.npz's sha256 is the one labels.json
records) and made with the same config hash, and redoes the rest (a scene killed mid-write has a
labels.json without its labels.npz, or a `.tmp-` file, which is removed). The run holds the exclusive
lock of the dataset folder (`simgrasp.io.lock`).
Determinism: scene i uses only `derive_seed(config.seed, i)` and its own shard, so the output does not
depend on the worker count, the trial threads or the order scenes finish in. A scene that raises is
reported on stderr, counted in labels_meta.json with its reason, and retried by the next rerun; the
batch goes on.
"""

from __future__ import annotations

import logging
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.errors import DatasetError
from simgrasp.core.progress import stage_bar
from simgrasp.core.rng import derive_seed
from simgrasp.core.vocabulary import OUTCOMES, REASONS
from simgrasp.io import dataset as ds
from simgrasp.io import labels as fmt
from simgrasp.io.atomic import atomic_write_json, remove_temporaries
from simgrasp.io.hashing import sha256_json
from simgrasp.io.lock import output_lock
from simgrasp.io.meta import artifact_meta
from simgrasp.labels.config import LabelConfig
from simgrasp.runtime.parallel import check_backend, parallel_map

log = logging.getLogger(__name__)


def scenes_dataset_hash(root: Path) -> str:
    """Hash of a scenes dataset: its meta.json and every shard.json (which hold the shard files' hashes).

    Label files are not part of it, so it stays the same while labels are added; nor is where the
    library lies (`library_ref`, `library_root`, `config.library`): `library_hash` names the library, so
    a dataset copied or moved away from its custom library keeps its hash.
    """
    root = Path(root)
    meta = ds.content_meta(ds.read_meta(root, resolve=False))
    shards = {str(k): v for k, v in sorted(ds.complete_shards(root).items())}
    return sha256_json({"meta": meta, "shards": shards})


def _config_diff(a: Any, b: Any, path: str = "") -> list[str]:
    """Dotted paths where two config dicts differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b)):
            out += _config_diff(a.get(k), b.get(k), f"{path}.{k}" if path else str(k))
        return out
    return [] if a == b else [path]


def _library_for(dset: ds.SceneDataset, library: str | Path | None) -> Library:
    """The library `dset` was made with (`library` if given), checked by hash and content."""
    from simgrasp.assets.library import MANIFEST

    want = dset.meta.get("library_hash")
    where = dset.meta.get("library_root")
    if library is None and where is not None and not (Path(where) / MANIFEST).is_file():
        raise DatasetError(
            f"{dset.root} was made with the library at {where} (hash {str(want)[:12]}), which is not there "
            "(the dataset or the library moved?); pass that library with --library PATH"
        )
    lib = Library.load(library or where)
    if want not in (None, lib.hash):
        raise DatasetError(
            f"library {lib.root} is not the one {dset.root} was made with (hash {str(want)[:12]}); "
            "pass that library with --library PATH"
        )
    bad = lib.verify()
    if bad:
        raise DatasetError(
            f"library {lib.root} is damaged: {len(bad)} file(s) differ from its manifest (e.g. "
            f"{bad[0]}); rebuild or re-import it"
        )
    return lib


def label_one(
    root: Path, scene_id: int, config: LabelConfig, library: Library, threads: int = 1
) -> dict[str, Any]:
    """Label scene `scene_id` of the dataset at `root` and write its label files; returns a summary."""
    from simgrasp.labels.scene import label_scene
    from simgrasp.scenes.spec import SceneSpec

    t0 = time.perf_counter()
    shard = ds.shard_dir(root, scene_id)
    seed = derive_seed(config.seed, scene_id)
    try:
        spec = SceneSpec.from_json(ds.read_scene_json(root, scene_id))
        labels, stats = label_scene(spec, library, config, seed, threads=threads)
        # Timings stay out of labels.json so that the same config and seed give byte-identical shards.
        kept = {k: v for k, v in stats.items() if k != "timings_s"}
        record = {
            "scene_id": int(scene_id),
            "seed": int(seed),
            "config_hash": config.config_hash(),
            "status": "complete",
            "split": spec.split,
            "objects": [o.name for o in spec.objects],
            "stats": kept,
        }
        digest = fmt.write_scene_labels(shard, labels, record)
    except Exception as exc:  # noqa: BLE001 - any failure of one scene is reported and counted; the batch goes on
        log.debug("scene %d failed:\n%s", scene_id, traceback.format_exc())
        return {
            "scene_id": int(scene_id),
            "status": "failed",
            "reason": f"{type(exc).__name__}: {exc}",
            "total_s": time.perf_counter() - t0,
        }
    return {
        "scene_id": int(scene_id),
        "status": "complete",
        "labels_npz_sha256": digest,
        "stats": stats,
        "total_s": time.perf_counter() - t0,
    }


_WORKER: dict[str, Any] = {}


def _init_worker(root: str, config: LabelConfig, library_root: str, threads: int) -> None:
    _WORKER.update(root=Path(root), config=config, library=Library.load(library_root), threads=threads)


def _work(scene_id: int) -> dict[str, Any]:
    return label_one(_WORKER["root"], scene_id, _WORKER["config"], _WORKER["library"], _WORKER["threads"])


def _summary(root: Path, ids: list[int], config_hash: str | None = None) -> dict[str, Any]:
    """Totals over the complete label files (of `config_hash`, when given) of the given scenes."""
    keys = (
        "candidates",
        "collision_free",
        "valid",
        "force_closed_valid",
        "verified",
        "physical_success",
        "trials",
    )
    tot = {k: 0 for k in keys}
    digests = {}
    for i in ids:
        rec = fmt.read_scene_record(ds.shard_dir(root, i))
        if rec is None or not fmt.scene_labels_complete(ds.shard_dir(root, i), config_hash, verify=True):
            continue  # absent, killed mid-write or stale: not counted
        digests[str(i)] = rec.get("labels_npz_sha256")
        for k in keys:
            tot[k] += int(rec.get("stats", {}).get(k, 0))
    return {"scenes_labeled": len(digests), **tot, "labels_hash": sha256_json(digests)}


def run_labels(
    dataset: str | Path,
    config: LabelConfig | None = None,
    workers: int = 1,
    *,
    threads: int | None = None,
    library: str | Path | None = None,
    overwrite: bool = False,
    progress: bool = True,
    backend: str = "process",
    address: str | None = None,
) -> dict[str, Any]:
    """Label (or resume labeling) every accepted scene of `dataset`; returns labels_meta.json's content.

    `threads`: trial threads per worker (default: the CPU count split over the workers; 1 per task on
    Ray). `overwrite`:
    allow replacing labels made with another config (otherwise that is an error). `backend` /
    `address`: see `simgrasp.runtime.parallel.parallel_map` (with Ray every worker must see `dataset`; each
    task reserves `threads` CPUs).
    """
    config = LabelConfig() if config is None else config
    root = Path(dataset)
    check_backend(backend, workers, address)
    dset = ds.SceneDataset(root)
    for sid in dset.scene_ids:  # every scene.json against its shard.json before any scene is labelled
        dset.scene_json(sid)
    with output_lock(root, what="dataset"):
        return _run_locked(dset, config, (workers, backend, address), threads, library, overwrite, progress)


def _trial_threads(threads: int | None, workers: int | None, backend: str) -> int:
    """Trial threads per worker: as given, else the CPU count split over the workers (1 per Ray task)."""
    if threads is None:  # a Ray task asks for `threads` CPUs, so on Ray one thread per task fills the cluster
        threads = 1 if backend == "ray" else max(1, (os.cpu_count() or 1) // (workers or 1))
    return max(1, int(threads))


def _check_same_config(root: Path, config: LabelConfig, chash: str, overwrite: bool) -> None:
    """A DatasetError where `root` holds labels of another label config and `overwrite` is off."""
    if not (root / fmt.LABELS_META).is_file() or overwrite:
        return
    old = fmt.read_labels_meta(root)
    if old.get("config_hash") != chash:
        diff = _config_diff(old.get("config", {}), config.to_dict())
        raise DatasetError(
            f"{root} already holds labels made with another label config (differs in: {', '.join(diff[:6]) or '?'}"
            f"{', ...' if len(diff) > 6 else ''}); rerun with the same options (and simgrasp version: the trial "
            "protocol is part of the config) to resume, or pass --overwrite to relabel"
        )


def _labels_meta(dset: ds.SceneDataset, config: LabelConfig, chash: str, parent: str, status: str,
                 failed: dict[str, str], extra: dict[str, Any]) -> dict[str, Any]:
    """labels_meta.json's content."""
    return artifact_meta(
        fmt.LABELS_KIND,
        config.to_dict(),
        config.seed,
        parent,
        schema_version=fmt.LABELS_SCHEMA_VERSION,
        label_semantics=dict(fmt.LABEL_SEMANTICS),
        status=status,
        config_hash=chash,
        parent_kind=ds.DATASET_KIND,
        scenes=len(dset.scene_ids),
        scenes_upstream_failed=len(dset.failed_ids),
        scenes_failed=len(failed),
        failed=failed,
        reasons=list(REASONS),
        outcomes=list(OUTCOMES),
        flags={str(k): v for k, v in fmt.FLAG_NAMES.items()},
        layout="see simgrasp.io.labels and docs/dataset-format.md",
        **extra,
    )


def _label_scenes(root: Path, todo: list[int], n_scenes: int, config: LabelConfig, lib: Library, threads: int,
                  parallel: tuple[int | None, str, str | None], progress: bool
                  ) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """Label the scenes `todo` (in workers); (every scene's result, {scene id: reason} of the failed)."""
    workers, backend, address = parallel
    bar = stage_bar(n_scenes, "labels", "scene", progress, initial=n_scenes - len(todo))
    results: list[dict[str, Any]] = []
    failed: dict[str, str] = {}
    try:
        for r in parallel_map(_work, todo, workers=workers if len(todo) > 1 or backend == "ray" else 1,
                              backend=backend, address=address, initializer=_init_worker,
                              initargs=(str(root), config, str(lib.root), threads), cpus_per_item=threads):
            results.append(r)
            if r["status"] != "complete":
                failed[str(r["scene_id"])] = r["reason"]
                bar.write(f"labels: scene {r['scene_id']} failed: {r['reason']}", file=sys.stderr)
            bar.update(1)
    finally:
        bar.close()
    return results, failed


def _run_locked(
    dset: ds.SceneDataset,
    config: LabelConfig,
    parallel: tuple[int | None, str, str | None],
    threads: int | None,
    library: str | Path | None,
    overwrite: bool,
    progress: bool,
) -> dict[str, Any]:
    root = dset.root
    workers, backend, _address = parallel
    lib = _library_for(dset, library)
    threads = _trial_threads(threads, workers, backend)
    chash = config.config_hash()
    _check_same_config(root, config, chash, overwrite)
    parent = scenes_dataset_hash(root)
    ids = dset.scene_ids
    remove_temporaries(root)  # leftovers of a killed atomic write: labels_meta.json's
    for i in ids:
        remove_temporaries(ds.shard_dir(root, i))
    todo = [i for i in ids if not fmt.scene_labels_complete(ds.shard_dir(root, i), chash, verify=True)]
    meta_path = root / fmt.LABELS_META
    atomic_write_json(meta_path, _labels_meta(dset, config, chash, parent, "incomplete", {},
                                              _summary(root, ids, chash)))
    results, failed = _label_scenes(root, todo, len(ids), config, lib, threads, parallel, progress)
    complete = all(fmt.scene_labels_complete(ds.shard_dir(root, i), chash, verify=True) for i in ids)
    doc = _labels_meta(dset, config, chash, parent, "complete" if complete else "incomplete",
                       dict(sorted(failed.items(), key=lambda kv: int(kv[0]))), _summary(root, ids, chash))
    atomic_write_json(meta_path, doc)
    ok = [r for r in results if r["status"] == "complete"]
    timing = (
        {k: float(np.mean([r["stats"]["timings_s"][k] for r in ok])) for k in ("analytic", "physics")}
        if ok
        else {}
    )
    return {
        **doc,
        "run": {
            "scenes_labeled_now": len(ok),
            "threads": threads,
            "workers": workers,
            "timings_mean_s": timing,
        },
    }
