"""The labels of one scene of a scenes dataset and the records around them: `label_one` labels scene i
and writes its `labels.json` then `labels.npz` (`simgrasp.io.labels.write_scene_labels`, atomic; labels.npz
present = complete); `labels_meta` is `DATASET/labels_meta.json`'s content (label schema, resolved
config, versions, base seed, parent = the scenes dataset's hash, counts, failed scenes with their
reasons); `library_for` finds and checks the library a dataset was made with. The resumable, parallel
run over all scenes is `simgrasp.stages.labels`.

Determinism: scene i uses only `derive_seed(config.base_seed, i)` and its own shard, so its labels do
not depend on the worker count, the trial threads or the order scenes finish in.
"""

from __future__ import annotations

import logging
import os
import time
import traceback
from pathlib import Path
from typing import Any

from simgrasp.assets.library import Library
from simgrasp.core.errors import DatasetError
from simgrasp.core.rng import derive_seed
from simgrasp.core.vocabulary import OUTCOMES, REASONS
from simgrasp.io import dataset as ds
from simgrasp.io import labels as fmt
from simgrasp.io.hashing import sha256_json
from simgrasp.io.meta import artifact_meta
from simgrasp.labels.config import LabelConfig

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


def config_diff(a: Any, b: Any, path: str = "") -> list[str]:
    """Dotted paths where two config dicts differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b)):
            out += config_diff(a.get(k), b.get(k), f"{path}.{k}" if path else str(k))
        return out
    return [] if a == b else [path]


def library_for(dset: ds.SceneDataset, library: str | Path | None) -> Library:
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
    seed = derive_seed(config.base_seed, scene_id)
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


def summarize_labels(root: Path, ids: list[int], config_hash: str | None = None) -> dict[str, Any]:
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


def trial_threads(threads: int | None, workers: int | None, backend: str) -> int:
    """Trial threads per worker: as given, else the CPU count split over the workers (1 per Ray task)."""
    if threads is None:  # a Ray task asks for `threads` CPUs, so on Ray one thread per task fills the cluster
        threads = 1 if backend == "ray" else max(1, (os.cpu_count() or 1) // (workers or 1))
    return max(1, int(threads))


def check_same_config(root: Path, config: LabelConfig, chash: str, overwrite: bool) -> None:
    """A DatasetError where `root` holds labels of another label config and `overwrite` is off."""
    if not (root / fmt.LABELS_META).is_file() or overwrite:
        return
    old = fmt.read_labels_meta(root)
    if old.get("config_hash") != chash:
        diff = config_diff(old.get("config", {}), config.to_dict())
        raise DatasetError(
            f"{root} already holds labels made with another label config (differs in: {', '.join(diff[:6]) or '?'}"
            f"{', ...' if len(diff) > 6 else ''}); rerun with the same options (and simgrasp version: the trial "
            "protocol is part of the config) to resume, or pass --overwrite to relabel"
        )


def labels_meta(dset: ds.SceneDataset, config: LabelConfig, chash: str, parent: str, status: str,
                 failed: dict[str, str], extra: dict[str, Any]) -> dict[str, Any]:
    """labels_meta.json's content."""
    return artifact_meta(
        fmt.LABELS_KIND,
        config.to_dict(),
        config.base_seed,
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
