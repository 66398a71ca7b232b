"""Corruption overlays on disk: layout, writer, readers, and the observed-vs-clean label readers.

This module owns the overlay format (written by `simgrasp.corrupt`, read by statistics and training).
An overlay never modifies the clean labels (`simgrasp.io.labels`); it sits beside them::

    DATASET/corruptions/NAME/
        meta.json            # artifact_meta (kind "corruption-overlay", overlay_schema_version 2):
                             # parent_hash = hash of the clean label files, config (model, params, score
                             # source), unit ("point-view" or "row"), seed, achieved ratios, per-scene
                             # records (seed, sha256 of the clean labels.npz, counts)
        scene_00000.npz      # one per labelled scene

    unit overlays (unit "point-view": missing, noisy, missing-object, missing-visibility), P grasp
    points x V views of the scene's candidate grid, one entry per (point, view) ground-truth unit:
            hidden           #   (P, V) bool  the unit's ground truth is missing: every (angle, depth) cell
                             #                and every target it feeds (view, angle, score, width, tolerance)
            scaled           #   (P, V) bool  the unit's rotation and width targets are multiplied by
                             #                config.params.factor (scores, views, objectness stay clean)
    row overlays (unit "row": label-value models and missing-valid), N rows aligned with the scene's
    label table (`simgrasp.io.labels.LabelTable`, ascending cell):
            observed         #   (N,) bool        False: the label is missing (unobserved)
            angle_index      #   (N,) int16       observed in-plane angle index (angle = index * pi / A); -1 missing
            width            #   (N,) float32 m   observed width; NaN missing
            score            #   (N,) float32 mu  observed score (NaN: failure, or missing - use `observed`)
            changed          #   (N,) bool        observed and some value differs from the clean one
            center_offset    #   (N,3) float32 m  observed minus clean grasp point, world frame (only written
                             #                    by models that move centres; absent: zero)

Schema 1 overlays (written before the unit models: `missing` then hid only valid cells, `noisy` moved
cells) are refused with a message naming the rerun command. The whole NAME directory is built under a
temporary name and renamed into place in one step, so a directory `corruptions/NAME` with a meta.json
is always complete. Numpy, json and `simgrasp.core` only: no mujoco, no torch.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.core.errors import DatasetError, InputError
from simgrasp.core.vocabulary import scene_dir_name, scene_file_name
from simgrasp.io.atomic import (
    atomic_directory,
    atomic_write_bytes,
    atomic_write_json,
    is_temporary,
    npz_bytes,
    recover_directory,
)
from simgrasp.io.hashing import load_npz, read_json, sha256_bytes, sha256_file, sha256_json
from simgrasp.io.labels import (
    LABELS_META,
    LABELS_NPZ,
    LabelTable,
    SceneLabels,
    labeled_scene_ids,
    load_scene_labels,
    make_label_table,
)

OVERLAY_KIND = "corruption-overlay"
OVERLAY_SCHEMA_VERSION = 2
UNIT_POINT_VIEW = "point-view"
UNIT_ROW = "row"
CORRUPTIONS_DIR = "corruptions"
OVERLAY_META = "meta.json"

# name: (dtype, trailing shape); every array has N rows (row overlays).
OVERLAY_ARRAYS: dict[str, tuple[str, tuple[int, ...]]] = {
    "observed": ("bool", ()),
    "angle_index": ("int16", ()),
    "width": ("float32", ()),
    "score": ("float32", ()),
    "changed": ("bool", ()),
}
OPTIONAL_ARRAYS: dict[str, tuple[str, tuple[int, ...]]] = {"center_offset": ("float32", (3,))}
UNIT_ARRAYS = ("hidden", "scaled")  # (P, V) bool each (unit overlays)

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.=+-]{0,99}$")


def check_name(name: str) -> str:
    """An overlay name is one safe path component (letters, digits, `_ . = + -`)."""
    if not isinstance(name, str) or not _NAME_RE.match(name) or is_temporary(Path(name)) or ".." in name:
        raise InputError(f"overlay name {name!r}: use 1-100 letters, digits or _ . = + - (e.g. 'missing-0.5')")
    return name


def overlay_dir(dataset: str | Path, name: str) -> Path:
    return Path(dataset) / CORRUPTIONS_DIR / check_name(name)


def list_overlays(dataset: str | Path) -> list[str]:
    """Names of the complete overlays of a dataset, sorted."""
    d = Path(dataset) / CORRUPTIONS_DIR
    if not d.is_dir():
        return []
    return sorted(p.name for p in d.iterdir() if p.is_dir() and not is_temporary(p) and (p / OVERLAY_META).is_file())


# --- hashes of the clean labels -------------------------------------------------------------------------


def scene_labels_sha256(dataset: str | Path, scene_id: int) -> str:
    """sha256 of one scene's clean labels.npz (the file the overlay's rows align with)."""
    return sha256_file(Path(dataset) / "scenes" / scene_dir_name(scene_id) / LABELS_NPZ)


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
    """The overlay arrays of one scene cast to their dtypes, with every shape checked: either the two
    (P, V) unit masks or the N-row arrays of a row overlay."""
    if "hidden" in arrays or "scaled" in arrays:
        return _checked_units(arrays, where)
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


def _checked_units(arrays: dict[str, np.ndarray], where: str) -> dict[str, np.ndarray]:
    if sorted(arrays) != sorted(UNIT_ARRAYS):
        raise InputError(f"{where}: a unit overlay holds exactly {list(UNIT_ARRAYS)}, got {sorted(arrays)}")
    out = {k: np.ascontiguousarray(np.asarray(arrays[k]).astype(bool, copy=False)) for k in UNIT_ARRAYS}
    if out["hidden"].ndim != 2 or out["hidden"].shape != out["scaled"].shape:
        raise InputError(f"{where}: unit masks must be (P, V) alike, got {out['hidden'].shape} and "
                         f"{out['scaled'].shape}")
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
        atomic_write_bytes(self.tmp / scene_file_name(scene_id, ".npz"), data)
        self.scenes[int(scene_id)] = sha256_bytes(data)
        return self.scenes[int(scene_id)]

    def write_meta(self, meta: dict[str, Any]) -> None:
        if meta.get("kind") != OVERLAY_KIND:
            raise InputError(f"overlay meta.json must have kind {OVERLAY_KIND!r}, got {meta.get('kind')!r}")
        # The files table makes the overlay complete only when every scene file matches it.
        files = {scene_file_name(i, ".npz"): h for i, h in sorted(self.scenes.items())}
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


def rerun_command(dataset: str | Path, name: str, meta: dict[str, Any]) -> str:
    """The `simgrasp corrupt` command that rewrites overlay NAME with this simgrasp, from its meta.json."""
    cfg = meta.get("config") or {}
    model, params = cfg.get("model", "MODEL"), dict(cfg.get("params") or {})
    if model == "missing":
        how = f"missing --kappa {params.get('kappa', 'K1')}"
    elif model == "noisy":
        how = f"noisy --kappa {params.get('kappa', 'K2')} --factor {params.get('factor', 'EPS')}"
    else:  # the model's subcommand with each parameter as its flag
        how = " ".join([model] + [f"--{k.replace('_', '-')} {v}" for k, v in params.items()])
    seed = meta.get("seed", 0)
    return f"simgrasp corrupt {dataset} --name {name} {how}" + (f" --seed {seed}" if seed else "") + " --force"


def read_overlay_meta(dataset: str | Path, name: str) -> dict[str, Any]:
    """meta.json of overlay NAME, checked for kind and schema version (an old schema is refused with the
    command that rewrites it)."""
    p = overlay_dir(dataset, name) / OVERLAY_META
    if not p.is_file():
        have = list_overlays(dataset)
        raise DatasetError(f"{dataset}: no corruption overlay {name!r} (overlays: {', '.join(have) or 'none'}); "
                           f"make one with `simgrasp corrupt {dataset} --name {name} ...`")
    meta = read_json(p, fix=f"recreate it with `simgrasp corrupt {dataset} --name {name} ... --force`")
    meta = meta if isinstance(meta, dict) else {}
    version = meta.get("overlay_schema_version")
    if meta.get("kind") == OVERLAY_KIND and isinstance(version, int) and version < OVERLAY_SCHEMA_VERSION:
        raise DatasetError(f"overlay {name!r} of {dataset} was written by the old corruption models (overlay schema "
                           f"{version}: missing hid only valid cells, noisy moved cells); rewrite it with "
                           f"`{rerun_command(dataset, name, meta)}`")
    if meta.get("kind") != OVERLAY_KIND or version != OVERLAY_SCHEMA_VERSION:
        raise DatasetError(f"{p}: kind {meta.get('kind')!r}, overlay schema {version}; this simgrasp reads "
                           f"{OVERLAY_KIND!r} schema {OVERLAY_SCHEMA_VERSION}: rewrite it with "
                           f"`{rerun_command(dataset, name, meta)}`")
    return meta


def overlay_unit(meta: dict[str, Any]) -> str:
    """UNIT_POINT_VIEW or UNIT_ROW: what the overlay's scene files hold."""
    unit = meta.get("unit")
    if unit not in (UNIT_POINT_VIEW, UNIT_ROW):
        raise DatasetError(f"overlay {meta.get('name')!r}: unit {unit!r} is neither {UNIT_POINT_VIEW!r} "
                           f"nor {UNIT_ROW!r}")
    return str(unit)


def read_overlay_scene(dataset: str | Path, name: str, scene_id: int) -> dict[str, np.ndarray]:
    """The overlay arrays of one scene (center_offset only if the overlay has one)."""
    p = overlay_dir(dataset, name) / scene_file_name(scene_id, ".npz")
    if not p.is_file():
        raise DatasetError(f"overlay {name!r} of {dataset} has no scene {scene_id} ({p.name} missing)")
    digest = read_overlay_meta(dataset, name).get("files", {}).get(p.name)  # none before "files": unchecked
    fix = f"recreate the overlay with `simgrasp corrupt {dataset} --name {name} ... --force`"
    arrays = load_npz(p, digest, fix, manifest=str(p.parent / OVERLAY_META))
    return _checked(arrays, str(p))


@dataclass(frozen=True, eq=False)
class ObservedLabels:
    """One scene's labels as the corrupted annotator saw them, with the clean ones beside them.

    `clean` is the clean label table (its `score` is the overlay's score source: physical, analytic or
    hybrid).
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


SCORE_SOURCES = ("physical", "analytic", "hybrid")
# The score source training and row overlays use by default (chosen from measurements: docs/benchmarks.md,
# "Score source"); numpy side, so that both the corruption and the learning side read one constant.
DEFAULT_SCORE_SOURCE = "hybrid"


def scored_label_table(labels: SceneLabels, source: str) -> LabelTable:
    """The label table of one scene with `score` from `source`: "physical" (verified cells; NaN elsewhere,
    tell apart with `verified`), "analytic" (force closure) or "hybrid" (physical where verified,
    analytic elsewhere)."""
    if source not in SCORE_SOURCES:
        raise InputError(f"score source {source!r}; use one of {', '.join(SCORE_SOURCES)}")
    if source != "hybrid":
        return make_label_table(labels, source)
    t = make_label_table(labels, "physical")
    score = np.where(t.verified, t.score_physical, t.score_analytic).astype(np.float32)
    return dataclasses.replace(t, score=score, score_source="hybrid")


def _checked_scene(dataset: str | Path, corruption: str, scene_id: int, check: bool) -> dict[str, Any]:
    """meta.json of overlay `corruption`, after checking it covers the scene and (with `check`) that the
    scene's clean labels.npz is still the file the overlay was made from."""
    meta = read_overlay_meta(dataset, corruption)
    rec = meta.get("scenes", {}).get(str(int(scene_id)))
    if rec is None:
        raise DatasetError(f"overlay {corruption!r} of {dataset} has no scene {scene_id} "
                           f"(it covers {len(meta.get('scenes', {}))} scenes)")
    if check and scene_labels_sha256(dataset, scene_id) != rec["labels_sha256"]:
        raise DatasetError(f"{dataset}: the clean labels of scene {scene_id} changed after overlay {corruption!r} "
                           f"was made; rewrite it with `{rerun_command(dataset, corruption, meta)}`")
    return meta


@dataclass(frozen=True, eq=False)
class UnitMasks:
    """One scene's unit overlay: (P, V) `hidden` and `scaled` masks over (grasp point, view) units, and
    the factor the scaled units' rotation and width are multiplied by (1.0 when nothing is scaled)."""

    hidden: np.ndarray
    scaled: np.ndarray
    factor: float
    corruption: str
    model: str


def unit_masks(dataset: str | Path, scene_id: int, corruption: str, check: bool = True) -> UnitMasks:
    """The (point, view) masks of unit overlay `corruption` for one scene (see the module docstring)."""
    meta = _checked_scene(dataset, corruption, scene_id, check)
    if overlay_unit(meta) != UNIT_POINT_VIEW:
        raise DatasetError(f"overlay {corruption!r} holds label-table rows, not unit masks; read it with "
                           "`observed_labels`")
    arr = read_overlay_scene(dataset, corruption, scene_id)
    factor = float(meta["config"]["params"].get("factor", 1.0))
    return UnitMasks(hidden=arr["hidden"], scaled=arr["scaled"], factor=factor, corruption=corruption,
                     model=meta["config"]["model"])


def observed_labels(dataset: str | Path, scene_id: int, corruption: str, check: bool = True) -> ObservedLabels:
    """Observed (row overlay NAME = `corruption`) and clean labels of one scene, side by side.

    With `check` the scene's clean labels.npz must still be the file the overlay was made from (else a
    DatasetError naming the command that rewrites the overlay).
    """
    meta = _checked_scene(dataset, corruption, scene_id, check)
    if overlay_unit(meta) != UNIT_ROW:
        raise DatasetError(f"overlay {corruption!r} holds (point, view) unit masks, not label rows; read it "
                           "with `unit_masks`")
    clean = scored_label_table(load_scene_labels(dataset, scene_id), meta["config"]["score_source"])
    arr = read_overlay_scene(dataset, corruption, scene_id)
    if len(arr["observed"]) != len(clean):
        raise DatasetError(f"overlay {corruption!r} scene {scene_id}: {len(arr['observed'])} rows but the label "
                           f"table has {len(clean)}; rewrite it with `{rerun_command(dataset, corruption, meta)}`")
    offset = arr.get("center_offset")
    if offset is None:
        offset = np.zeros((len(clean), 3), dtype=np.float32)
    return ObservedLabels(clean=clean, observed=arr["observed"], angle_index=arr["angle_index"], width=arr["width"],
                          score=arr["score"], changed=arr["changed"], center_offset=offset,
                          n_angles=int(meta["n_angles"]), corruption=corruption, model=meta["config"]["model"])
