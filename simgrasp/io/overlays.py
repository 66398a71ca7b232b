"""Corruption overlays on disk: layout, writer, readers, and the observed-vs-clean label reader.

This module owns the overlay format (written by `simgrasp.corrupt`, read by statistics and training).
An overlay never modifies the clean labels (`simgrasp.io.labels`); it sits beside them::

    DATASET/corruptions/NAME/
        meta.json            # artifact_meta (kind "corruption-overlay"): parent_hash = hash of the clean
                             # label files, config (model, params, score source), seed, achieved ratios,
                             # per-scene records (rows, seed, sha256 of the clean labels.npz, counts)
        scene_00000.npz      # one per labelled scene, rows aligned with the scene's label table
                             # (`simgrasp.io.labels.LabelTable`, ascending cell), N rows:
            observed         #   (N,) bool        False: the label is missing (unobserved)
            angle_index      #   (N,) int16       observed in-plane angle index (angle = index * pi / A); -1 missing
            width            #   (N,) float32 m   observed width; NaN missing
            score            #   (N,) float32 mu  observed score (NaN: failure, or missing - use `observed`)
            changed          #   (N,) bool        observed and some value differs from the clean one
            center_offset    #   (N,3) float32 m  observed minus clean grasp point, world frame (only written
                             #                    by models that move centres; absent: zero)

The whole NAME directory is built under a temporary name and renamed into place in one step, so a
directory `corruptions/NAME` with a meta.json is always complete. Numpy, json and `simgrasp.core` only:
no mujoco, no torch.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.core.errors import DatasetError, InputError
from simgrasp.io.atomic import (
    atomic_directory,
    atomic_write_bytes,
    atomic_write_json,
    is_temporary,
    npz_bytes,
    recover_directory,
)
from simgrasp.io.hashing import load_npz, read_json, sha256_bytes, sha256_file, sha256_json
from simgrasp.io.labels import LABELS_META, LABELS_NPZ, LabelTable, label_table, labeled_scene_ids

OVERLAY_KIND = "corruption-overlay"
OVERLAY_SCHEMA_VERSION = 1
CORRUPTIONS_DIR = "corruptions"
OVERLAY_META = "meta.json"

# name: (dtype, trailing shape); every array has N rows.
OVERLAY_ARRAYS: dict[str, tuple[str, tuple[int, ...]]] = {
    "observed": ("bool", ()),
    "angle_index": ("int16", ()),
    "width": ("float32", ()),
    "score": ("float32", ()),
    "changed": ("bool", ()),
}
OPTIONAL_ARRAYS: dict[str, tuple[str, tuple[int, ...]]] = {"center_offset": ("float32", (3,))}

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.=+-]{0,99}$")


def check_name(name: str) -> str:
    """An overlay name is one safe path component (letters, digits, `_ . = + -`)."""
    if not isinstance(name, str) or not _NAME_RE.match(name) or is_temporary(Path(name)) or ".." in name:
        raise InputError(f"overlay name {name!r}: use 1-100 letters, digits or _ . = + - (e.g. 'missing-0.5')")
    return name


def overlay_dir(dataset: str | Path, name: str) -> Path:
    return Path(dataset) / CORRUPTIONS_DIR / check_name(name)


def scene_file_name(scene_id: int) -> str:
    return f"scene_{int(scene_id):05d}.npz"


def list_overlays(dataset: str | Path) -> list[str]:
    """Names of the complete overlays of a dataset, sorted."""
    d = Path(dataset) / CORRUPTIONS_DIR
    if not d.is_dir():
        return []
    return sorted(p.name for p in d.iterdir() if p.is_dir() and not is_temporary(p) and (p / OVERLAY_META).is_file())


# --- hashes of the clean labels -------------------------------------------------------------------------


def scene_labels_sha256(dataset: str | Path, scene_id: int) -> str:
    """sha256 of one scene's clean labels.npz (the file the overlay's rows align with)."""
    return sha256_file(Path(dataset) / "scenes" / f"scene_{int(scene_id):05d}" / LABELS_NPZ)


def clean_labels_hash(dataset: str | Path, scene_ids: list[int] | None = None) -> tuple[str, dict[int, str]]:
    """(parent hash, {scene_id: labels.npz sha256}): the hash of the clean label files an overlay is
    made from: labels_meta.json and every labelled scene's labels.npz, in scene order."""
    root = Path(dataset)
    p = root / LABELS_META
    if not p.is_file():
        raise DatasetError(f"{root} has no labels ({LABELS_META} missing); run `simgrasp label {root}` first")
    ids = labeled_scene_ids(root) if scene_ids is None else list(scene_ids)
    per_scene = {int(i): scene_labels_sha256(root, i) for i in ids}
    doc = {"labels_meta": sha256_file(p), "scenes": {str(i): h for i, h in per_scene.items()}}
    return sha256_json(doc), per_scene


# --- writing -----------------------------------------------------------------------------------------------


def _checked(arrays: dict[str, np.ndarray], where: str) -> dict[str, np.ndarray]:
    """The overlay arrays cast to their dtypes, with every shape checked against the row count."""
    missing = sorted(set(OVERLAY_ARRAYS) - set(arrays))
    unknown = sorted(set(arrays) - set(OVERLAY_ARRAYS) - set(OPTIONAL_ARRAYS))
    if missing or unknown:
        raise InputError(f"{where}: overlay arrays missing {missing}, unknown {unknown}")
    n = len(np.asarray(arrays["observed"]))
    out = {}
    for name, (dtype, tail) in {**OVERLAY_ARRAYS, **OPTIONAL_ARRAYS}.items():
        if name not in arrays or arrays[name] is None:
            continue
        a = np.ascontiguousarray(np.asarray(arrays[name]).astype(dtype, copy=False))
        if a.shape != (n, *tail):
            raise InputError(f"{where}: overlay array {name!r} has shape {a.shape}, expected {(n, *tail)}")
        out[name] = a
    return out


def overlay_scene_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """Deterministic compressed npz bytes of one scene's overlay arrays (`np.load` reads them)."""
    return npz_bytes(_checked(arrays, "overlay scene"))


class OverlayWriter:
    """Fills a temporary overlay directory (see `overlay_writer`)."""

    def __init__(self, tmp: Path):
        self.tmp = tmp
        self.scenes: dict[int, str] = {}
        self.meta_written = False

    def write_scene(self, scene_id: int, arrays: dict[str, np.ndarray]) -> str:
        """Write scene_XXXXX.npz atomically; returns its sha256."""
        data = overlay_scene_bytes(arrays)
        atomic_write_bytes(self.tmp / scene_file_name(scene_id), data)
        self.scenes[int(scene_id)] = sha256_bytes(data)
        return self.scenes[int(scene_id)]

    def write_meta(self, meta: dict[str, Any]) -> None:
        if meta.get("kind") != OVERLAY_KIND:
            raise InputError(f"overlay meta.json must have kind {OVERLAY_KIND!r}, got {meta.get('kind')!r}")
        # The files table makes the overlay complete only when every scene file matches it.
        files = {scene_file_name(i): h for i, h in sorted(self.scenes.items())}
        atomic_write_json(self.tmp / OVERLAY_META, {**meta, "files": files})
        self.meta_written = True


@contextmanager
def overlay_writer(dataset: str | Path, name: str, overwrite: bool = False) -> Iterator[OverlayWriter]:
    """Build overlay NAME of a dataset in a temporary directory, renamed into place when the block ends
    without error and meta.json was written. An existing overlay is replaced only with `overwrite`."""
    final = overlay_dir(dataset, name)
    recover_directory(final)  # a killed earlier write of NAME: the old overlay back, temporaries removed
    if final.exists() and not overwrite:
        raise DatasetError(f"overlay {final} already exists; choose another --name or pass --force to replace it")
    with atomic_directory(final) as tmp:
        w = OverlayWriter(tmp)
        yield w
        if not w.meta_written:
            raise DatasetError(f"overlay {name}: meta.json was not written; nothing was kept")
        # mkdtemp / mkstemp make owner-only entries; a dataset is meant to be shared read-only.
        tmp.chmod(0o755)
        for p in tmp.iterdir():
            p.chmod(0o644)


# --- reading -----------------------------------------------------------------------------------------------


def read_overlay_meta(dataset: str | Path, name: str) -> dict[str, Any]:
    """meta.json of overlay NAME, checked for kind and schema version."""
    p = overlay_dir(dataset, name) / OVERLAY_META
    if not p.is_file():
        have = list_overlays(dataset)
        raise DatasetError(f"{dataset}: no corruption overlay {name!r} (overlays: {', '.join(have) or 'none'}); "
                           f"make one with `simgrasp corrupt {dataset} --name {name} ...`")
    meta = read_json(p, fix=f"recreate it with `simgrasp corrupt {dataset} --name {name} ... --force`")
    meta = meta if isinstance(meta, dict) else {}
    if meta.get("kind") != OVERLAY_KIND or meta.get("overlay_schema_version") != OVERLAY_SCHEMA_VERSION:
        raise DatasetError(f"{p}: kind {meta.get('kind')!r}, overlay schema {meta.get('overlay_schema_version')}; "
                           f"this simgrasp reads {OVERLAY_KIND!r} schema {OVERLAY_SCHEMA_VERSION}: recreate it")
    return meta


def read_overlay_scene(dataset: str | Path, name: str, scene_id: int) -> dict[str, np.ndarray]:
    """The overlay arrays of one scene (center_offset only if the overlay has one)."""
    p = overlay_dir(dataset, name) / scene_file_name(scene_id)
    if not p.is_file():
        raise DatasetError(f"overlay {name!r} of {dataset} has no scene {scene_id} ({p.name} missing)")
    digest = read_overlay_meta(dataset, name).get("files", {}).get(p.name)  # none before "files": unchecked
    fix = f"recreate the overlay with `simgrasp corrupt {dataset} --name {name} ... --force`"
    arrays = load_npz(p, digest, fix, manifest=str(p.parent / OVERLAY_META))
    return _checked(arrays, str(p))


@dataclass(frozen=True, eq=False)
class ObservedLabels:
    """One scene's labels as the corrupted annotator saw them, with the clean ones beside them.

    `clean` is the clean label table (its `score` is the overlay's score source, physical or analytic).
    The other arrays are row-aligned with it: use a row's observed values only where `observed` is
    True. `angle` is the observed angle in rad; `center_offset` (N,3) m is zero unless the overlay moved
    grasp centres (observed grasp point = clean grasp point + offset).
    """

    clean: LabelTable
    observed: np.ndarray  # (N,) bool
    angle_index: np.ndarray  # (N,) int16, -1 missing
    width: np.ndarray  # (N,) float32 m, NaN missing
    score: np.ndarray  # (N,) float32 mu
    changed: np.ndarray  # (N,) bool
    center_offset: np.ndarray  # (N,3) float32 m
    n_angles: int
    corruption: str
    model: str

    def __len__(self) -> int:
        return len(self.clean)

    @property
    def angle(self) -> np.ndarray:
        """(N,) float64 observed in-plane angle, rad (NaN where missing)."""
        return np.where(self.observed, self.angle_index * (np.pi / self.n_angles), np.nan)

    def columns(self) -> dict[str, np.ndarray]:
        """Flat dict: the clean table's columns under "clean_<name>", the observed ones under "obs_<name>"."""
        out = {f"clean_{k}": v for k, v in self.clean.columns().items()}
        out.update({"obs_observed": self.observed, "obs_angle_index": self.angle_index, "obs_width": self.width,
                    "obs_score": self.score, "obs_changed": self.changed, "obs_center_offset": self.center_offset})
        return out


def observed_labels(dataset: str | Path, scene_id: int, corruption: str, check: bool = True) -> ObservedLabels:
    """Observed (overlay NAME = `corruption`) and clean labels of one scene, side by side.

    With `check` the scene's clean labels.npz must still be the file the overlay was made from (else a
    DatasetError: recreate the overlay).
    """
    meta = read_overlay_meta(dataset, corruption)
    rec = meta.get("scenes", {}).get(str(int(scene_id)))
    if rec is None:
        raise DatasetError(f"overlay {corruption!r} of {dataset} has no scene {scene_id} "
                           f"(it covers {len(meta.get('scenes', {}))} scenes)")
    if check and scene_labels_sha256(dataset, scene_id) != rec["labels_sha256"]:
        raise DatasetError(f"{dataset}: the clean labels of scene {scene_id} changed after overlay {corruption!r} "
                           f"was made; recreate it with `simgrasp corrupt ... --name {corruption} --force`")
    clean = label_table(dataset, scene_id, score=meta["config"]["score_source"])
    arr = read_overlay_scene(dataset, corruption, scene_id)
    if len(arr["observed"]) != len(clean):
        raise DatasetError(f"overlay {corruption!r} scene {scene_id}: {len(arr['observed'])} rows but the label "
                           f"table has {len(clean)}; recreate the overlay")
    offset = arr.get("center_offset")
    if offset is None:
        offset = np.zeros((len(clean), 3), dtype=np.float32)
    return ObservedLabels(clean=clean, observed=arr["observed"], angle_index=arr["angle_index"], width=arr["width"],
                          score=arr["score"], changed=arr["changed"], center_offset=offset,
                          n_angles=int(meta["n_angles"]), corruption=corruption, model=meta["config"]["model"])
