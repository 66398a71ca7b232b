"""Training checkpoints: atomic save and checked load, and the hashes that tie a run to its data.

Owns the checkpoint file (RUN/checkpoint.pt, a torch.save dict written with `simgrasp.io.atomic`):
``kind``, ``schema_version``, ``epoch`` (epochs completed), ``step``, ``model``, ``optimizer``,
``teacher`` (or None), ``rng`` (torch's global generator state, and the seeds the numpy sampling
streams derive from: they are pure functions of (seed, epoch, sample), so no numpy state has to be
carried), ``config`` (the resolved TrainConfig), ``net`` (the resolved NetConfig of the last completed
epoch: with `TrainConfig.dense_crop_epochs` its crop count, which the planner uses), ``dataset_hash``,
``overlay_hash``, ``history`` (the per-epoch metrics rows) and package versions.

Loading never unpickles code: the file is read with `torch.load(weights_only=True)`, whose unpickler
accepts tensors and plain data (dict, list, tuple, str, int, float, bool, None) only, and
`save_checkpoint` refuses to write anything else. A file carrying any other pickled object (which
full unpickling would construct, and so could run code) is refused with a one-line DatasetError.
"""

from __future__ import annotations

import io
import pickle
import re
from collections import OrderedDict
from pathlib import Path
from typing import Any

import torch

from simgrasp.core.errors import DatasetError
from simgrasp.core.vocabulary import SCENE_DIR_PREFIX
from simgrasp.io.atomic import atomic_write_bytes, remove_temporaries
from simgrasp.io.hashing import sha256_file, sha256_json, sha256_tree
from simgrasp.io.meta import SCHEMA_VERSION, package_versions

CHECKPOINT = "checkpoint.pt"
CHECKPOINT_KIND = "simgrasp-train-checkpoint"


def dataset_hash(root: str | Path) -> str:
    """Hash of a labeled dataset: its meta.json (less where the library lies: `content_meta`), every
    shard.json (which holds its files' sha256) and the clean label files (labels_meta.json and each
    labels.npz)."""
    from simgrasp.io.dataset import content_meta, read_meta

    root = Path(root)
    doc: dict[str, Any] = {}
    meta = root / "meta.json"
    doc["meta"] = sha256_json(content_meta(read_meta(root, resolve=False))) if meta.is_file() else None
    sdir = root / "scenes"
    shards = sorted(sdir.glob(f"{SCENE_DIR_PREFIX}*/shard.json")) if sdir.is_dir() else []
    doc["shards"] = {p.parent.name: sha256_file(p) for p in shards if ".tmp-" not in p.parent.name}
    lm = root / "labels_meta.json"
    doc["labels_meta"] = sha256_file(lm) if lm.is_file() else None
    doc["labels"] = (
        {
            p.parent.name: sha256_file(p)
            for p in sorted(sdir.glob(f"{SCENE_DIR_PREFIX}*/labels.npz"))
            if ".tmp-" not in p.parent.name
        }
        if sdir.is_dir()
        else {}
    )
    return sha256_json(doc)


def overlay_hash(root: str | Path, corruption: str | None) -> str | None:
    """sha256 over the files of overlay `corruption` of a dataset (None without corruption)."""
    if corruption is None:
        return None
    d = Path(root) / "corruptions" / corruption
    if not d.is_dir():
        raise DatasetError(f"{root}: no corruption overlay {corruption!r} ({d} missing)")
    return sha256_tree(d)


def plain_data(obj: Any, where: str = "checkpoint") -> Any:
    """`obj` with numpy scalars turned into Python numbers; a TypeError for anything that is not a
    tensor or plain data (what `torch.load(weights_only=True)` reads back)."""
    if isinstance(obj, torch.Tensor) or obj is None or isinstance(obj, (str, bool, int, float)):
        return obj
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, (str, int)):
                raise TypeError(f"{where}: key {k!r} ({type(k).__name__}) is not a str or int")
            out[k] = plain_data(v, f"{where}.{k}")
        return OrderedDict(out) if isinstance(obj, OrderedDict) else out
    if isinstance(obj, (list, tuple)):
        return type(obj)(plain_data(v, f"{where}[{i}]") for i, v in enumerate(obj))
    item = getattr(obj, "item", None)
    if callable(item) and getattr(obj, "shape", None) == ():  # numpy scalar
        return item()
    raise TypeError(f"{where}: {type(obj).__name__} is not a tensor or plain data; convert it before saving")


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> None:
    """Write a checkpoint atomically (a kill leaves the previous one intact); plain data only.

    Leftovers of killed writes in the run folder (`*.tmp-*`) are removed first.
    """
    remove_temporaries(Path(path).parent)
    doc = plain_data(
        {"kind": CHECKPOINT_KIND, "schema_version": SCHEMA_VERSION, "versions": package_versions(), **state}
    )
    buf = io.BytesIO()
    torch.save(doc, buf)
    atomic_write_bytes(Path(path), buf.getvalue())


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint written by `save_checkpoint` (a DatasetError if it is not one)."""
    p = Path(path)
    if p.is_dir():
        p = p / CHECKPOINT
    if not p.is_file():
        raise DatasetError(f"checkpoint {p} does not exist; train with `simgrasp train ... --out {p.parent}`")
    try:
        doc = torch.load(p, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        found = re.search(r"(?:unsupported GLOBAL|Unsupported global|Unsupported operand)[^\n]*", str(exc))
        what = found.group(0).strip() if found else "an object outside the weights-only allow-list"
        raise DatasetError(
            f"{p} is refused: it carries pickled objects beyond tensors and plain data, which "
            f"could run code when loaded ({what}); use checkpoints written by `simgrasp train`"
        ) from None
    except Exception as exc:  # noqa: BLE001 - truncated or foreign file
        text = " ".join(str(exc).split()).split(". This is")[0][:120]
        raise DatasetError(
            f"{p} is not a readable checkpoint ({type(exc).__name__}: {text}); retrain or pass another file"
        ) from None
    if not isinstance(doc, dict) or doc.get("kind") != CHECKPOINT_KIND:
        raise DatasetError(f"{p} is not a simgrasp training checkpoint")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise DatasetError(
            f"{p}: checkpoint schema {doc.get('schema_version')}, this simgrasp reads "
            f"{SCHEMA_VERSION}; retrain with this version"
        )
    return doc
