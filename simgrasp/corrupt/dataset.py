"""Writing a corruption overlay: `write_overlay` corrupts every labelled scene of a dataset into
DATASET/corruptions/NAME (the corrupt stage, `simgrasp.stages.corrupt`, is how users and scripts call it).

This module owns the per-scene mechanism: it builds the model's inputs from a scene's clean labels (the
(point, view) unit grid for unit models, the scored label table for row models; visibility from the
scene's views.npz when the model needs it), runs the model with the scene's own Generator (seed
`derive_seed(seed, scene_id)`, so any scene replays alone) and writes the unit masks or observed rows
through `simgrasp.io.overlays`; `overlay_meta` is the meta.json the overlay ends with. The clean label
files are only read, never written.

Score source: a row overlay corrupts one clean score ("physical", "analytic" or "hybrid") and training
must read that source. A unit overlay never reads a score and applies to every source alike;
its `score_source` only picks the source whose statistics the summary headlines (all three are recorded).
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from simgrasp.core.errors import DatasetError, InputError
from simgrasp.core.rng import derive_seed
from simgrasp.corrupt.models import (
    DEFAULT_MAX_WIDTH,
    UNIT,
    CleanGrid,
    CleanLabels,
    CorruptionModel,
    apply_model,
    apply_unit_model,
    get_model,
)
from simgrasp.corrupt.stats import add_counts, compare_counts, ratios
from simgrasp.corrupt.unit_stats import add_unit_counts, unit_counts, unit_invariants
from simgrasp.corrupt.visibility import point_visibility
from simgrasp.io.labels import SceneLabels, labeled_scene_ids, load_scene_labels
from simgrasp.io.meta import artifact_meta
from simgrasp.io.overlays import (
    DEFAULT_SCORE_SOURCE,
    OVERLAY_KIND,
    OVERLAY_SCHEMA_VERSION,
    SCORE_SOURCES,
    UNIT_POINT_VIEW,
    UNIT_ROW,
    check_name,
    clean_labels_hash,
    overlay_writer,
    scored_label_table,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CorruptConfig:
    """An overlay's settings: the corruption model (a typed choice with its parameters), the base seed,
    the score source and whether to replace an existing overlay. `record()` is what its meta.json keeps."""

    model: CorruptionModel
    """the corruption model, a subcommand with its own flags"""
    seed: int = 0
    """base seed (scene i uses derive_seed(seed, i))"""
    score: Literal["hybrid", "physical", "analytic"] | None = None
    ("row models: the clean score corrupted (default hybrid, or the one the model needs); unit models apply "
     "to every score source and this only picks the headline statistics")
    force: bool = False
    """replace an existing overlay of the same name"""

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """The model's parameters and the score source, checked before any label is read."""
        spec = get_model(self.kind)
        self.params  # noqa: B018  # validates the parameters against the model's spec
        if self.score is not None and self.score not in SCORE_SOURCES:
            raise InputError(f"corruption: score source {self.score!r}; use one of {', '.join(SCORE_SOURCES)}")
        if spec.score_source is not None and self.score_source != spec.score_source:
            raise InputError(f"corruption model {self.kind!r} needs score source {spec.score_source!r} "
                             f"(its clean scores), got {self.score_source!r}")

    @property
    def kind(self) -> str:
        return self.model.kind

    @functools.cached_property
    def params(self) -> dict[str, Any]:
        """Every parameter of the model, validated, defaults filled in."""
        return self.model.params()

    @property
    def score_source(self) -> str:
        """Row models: the clean score corrupted (the model's own if it needs one); unit models: the
        headline statistics' source."""
        return self.score or get_model(self.kind).score_source or DEFAULT_SCORE_SOURCE

    @property
    def max_width(self) -> float:
        """m, widths are clipped to [0, max_width] (the gripper's largest opening)."""
        return DEFAULT_MAX_WIDTH

    def record(self) -> dict[str, Any]:
        """What determines the overlay besides the dataset and the seed: meta.json's "config"."""
        return {"model": self.kind, "params": dict(self.params), "score_source": self.score_source,
                "max_width": self.max_width}


def _uniform_angle_grid(angles: np.ndarray, where: str) -> int:
    """A (the angle count), checking the grid is k*pi/A, which re-binning assumes."""
    a = len(angles)
    if a < 1 or not np.allclose(angles, np.arange(a) * np.pi / a, atol=1e-9):
        raise DatasetError(f"{where}: angles {np.round(angles, 4).tolist()} are not k*pi/A; cannot re-bin")
    return a


def _visibility(dataset: str | Path, scene_id: int, labels: SceneLabels, tolerance: float, scenes: Any) -> np.ndarray:
    """(P,) bool: the grasp points some camera view of the scene sees."""
    from simgrasp.io.dataset import SceneDataset

    views = (scenes or SceneDataset(dataset)).views(scene_id)
    return point_visibility(labels.points_world, views["depth"], views["K"], views["T_world_camera"], tolerance,
                            views.get("segmentation"), labels.point_object_id)


def scene_grid(dataset: str | Path, scene_id: int, labels: SceneLabels, config: CorruptConfig,
               scenes: Any = None) -> CleanGrid:
    """A unit model's input for one scene: the (point, view) grid (and visibility if the model needs it)."""
    p, v = labels.grid_shape[:2]
    visible = None
    if "visible" in get_model(config.kind).needs:
        visible = _visibility(dataset, scene_id, labels, config.params["tolerance"], scenes)
    return CleanGrid(n_points=p, n_views=v, point_object_id=labels.point_object_id.astype(np.int64), visible=visible)


def scene_inputs(dataset: str | Path, scene_id: int, labels: SceneLabels, config: CorruptConfig,
                 scenes: Any = None) -> tuple[Any, CleanLabels]:
    """(clean label table, model inputs) of one scene for a row model; `scenes`: an open SceneDataset."""
    table = scored_label_table(labels, config.score_source)
    spec = get_model(config.kind)
    visible = None
    if "visible" in spec.needs:
        visible = _visibility(dataset, scene_id, labels, config.params["tolerance"], scenes)[table.point_index]
    friction = labels.physics_friction if config.score_source == "physical" else labels.analytic_friction
    clean = CleanLabels(object_id=table.object_id, angle_index=table.angle_index, width=table.width,
                        score=table.score, n_angles=_uniform_angle_grid(labels.angles, f"{dataset} scene {scene_id}"),
                        friction=tuple(friction), max_width=config.max_width,
                        score_analytic=table.score_analytic if "score_analytic" in spec.needs else None,
                        visible=visible)
    return table, clean


def _row_scene(w: Any, root: Path, sid: int, labels: SceneLabels, config: CorruptConfig, scenes_ds: Any,
               rng: np.random.Generator) -> dict[str, float]:
    """Corrupt one scene with a row model, write it; returns its counts."""
    table, clean = scene_inputs(root, sid, labels, config, scenes_ds)
    obs = apply_model(config.kind, clean, rng, config.params)
    w.write_scene(sid, {"observed": obs.observed, "angle_index": obs.angle_index, "width": obs.width,
                        "score": obs.score, "changed": obs.changed, "center_offset": obs.center_offset})
    counts = compare_counts(clean.angle_index, clean.width, clean.score, clean.n_angles, obs.observed,
                            obs.angle_index, obs.width, obs.score, obs.changed, obs.selected, obs.center_offset)  # type: ignore[arg-type]  # center_offset is set for row overlays, the only callers
    counts["verified"] = int(table.verified.sum())
    counts["changed_verified"] = int((obs.changed & table.verified).sum())
    return counts


def _unit_scene(w: Any, root: Path, sid: int, labels: SceneLabels, config: CorruptConfig, scenes_ds: Any,
                rng: np.random.Generator) -> dict[str, Any]:
    """Corrupt one scene with a unit model, write its masks; returns its counts (`unit_counts`)."""
    grid = scene_grid(root, sid, labels, config, scenes_ds)
    obs = apply_unit_model(config.kind, grid, rng, config.params)
    w.write_scene(sid, {"hidden": obs.hidden, "scaled": obs.scaled})
    factor = float(config.params.get("factor", 1.0))
    return unit_counts(labels, obs.hidden, obs.scaled, factor, config.max_width)


def check_seed(seed: Any) -> int:
    """The overlay's base seed, a non-negative integer (an InputError otherwise)."""
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise InputError(f"corruption: seed = {seed!r} must be a non-negative integer")
    return int(seed)


def scenes_of(root: Path, config: CorruptConfig) -> tuple[list[int], Any, list[int]]:
    """(labelled scene ids, the open SceneDataset or None, accepted scenes without labels) of a dataset."""
    ids = labeled_scene_ids(root)
    if not ids:
        raise DatasetError(f"{root} has no labelled scenes; run `simgrasp label {root}` first")
    scenes_ds = None
    unlabelled: list[int] = []
    if (root / "meta.json").is_file():  # a scenes dataset: accepted scenes without labels are reported
        from simgrasp.io.dataset import SceneDataset

        scenes_ds = SceneDataset(root)
        unlabelled = sorted(set(scenes_ds.scene_ids) - set(ids))
        if unlabelled:
            log.warning("%s: %d accepted scene(s) have no complete labels and get no overlay: %s", root,
                        len(unlabelled), unlabelled[:10])
    elif "visible" in get_model(config.kind).needs:
        raise DatasetError(f"{root}: model {config.kind!r} needs the scenes' views.npz, but this is not a scenes "
                           "dataset (no meta.json)")
    return ids, scenes_ds, unlabelled


def overlay_unit(config: CorruptConfig) -> str:
    """What the overlay's model corrupts: (point, view) units or label-table rows."""
    return UNIT_POINT_VIEW if get_model(config.kind).unit == UNIT else UNIT_ROW


def angle_count(labels: SceneLabels, where: str, n_angles: int | None) -> int:
    """The scene's angle count A, which every scene of one overlay shares."""
    a = _uniform_angle_grid(labels.angles, where)
    if n_angles is not None and a != n_angles:
        raise DatasetError(f"{where} has {a} angles, others {n_angles}")
    return a


def corrupt_scene(w: Any, root: Path, sid: int, labels: SceneLabels, config: CorruptConfig, scenes_ds: Any,
                  seed: int, labels_sha256: str, total: dict[str, Any]) -> dict[str, Any]:
    """Corrupt one scene with its own Generator (seed `derive_seed(seed, sid)`, so any scene replays
    alone), write it, add its counts to `total`; returns its meta.json record."""
    scene_seed = derive_seed(int(seed), sid)
    rng = np.random.default_rng(scene_seed)
    rec: dict[str, Any] = {"seed": scene_seed, "labels_sha256": labels_sha256}
    if overlay_unit(config) == UNIT_POINT_VIEW:
        counts = _unit_scene(w, root, sid, labels, config, scenes_ds, rng)
        add_unit_counts(total, counts)
        rec.update(units=counts["units"], hidden=counts["hidden_units"], scaled=counts["scaled_units"])
    else:
        counts = _row_scene(w, root, sid, labels, config, scenes_ds, rng)
        add_counts(total, counts)
        rec.update(rows=counts["rows"], missing=counts["missing"], changed=counts["changed"],
                   selected=counts["selected"])
    return rec


def overlay_meta(config: CorruptConfig, seed: int, parent_hash: str, name: str, n_angles: int,
                 unlabelled: list[int], total: dict[str, Any], scenes: dict[str, Any]) -> dict[str, Any]:
    """The overlay's meta.json: its config, seed, parent hash, achieved ratios and counts, per-scene records."""
    unit = overlay_unit(config)
    summary, counts_out = _summary(total, unit, config, len(scenes))
    return artifact_meta(OVERLAY_KIND, config.record(), int(seed), parent_hash,
                         overlay_schema_version=OVERLAY_SCHEMA_VERSION, name=name, unit=unit, n_angles=int(n_angles),
                         selection_note=_selection_note(config, unit),
                         scenes_without_labels=unlabelled, ratios=summary, counts=counts_out, scenes=scenes)


def write_overlay(dataset: str | Path, name: str, config: CorruptConfig) -> dict[str, Any]:
    """Write overlay NAME of a labelled dataset, every labelled scene with `corrupt_scene`, and return its
    meta.json. The overlay names its parent by the hash of the clean label files; the ratios it actually
    produced are in "ratios" (all scenes; for unit models the invariants of `unit_invariants`)."""
    check_name(name)
    seed = check_seed(config.seed)
    root = Path(dataset)
    ids, scenes_ds, unlabelled = scenes_of(root, config)
    parent_hash, shas = clean_labels_hash(root, ids)
    total: dict[str, Any] = {}
    scenes: dict[str, Any] = {}
    n_angles = None
    with overlay_writer(root, name, overwrite=config.force) as w:
        for sid in ids:
            labels = load_scene_labels(root, sid)
            n_angles = angle_count(labels, f"{root} scene {sid}", n_angles)
            scenes[str(sid)] = corrupt_scene(w, root, sid, labels, config, scenes_ds, seed, shas[sid], total)
        assert n_angles is not None  # ids is not empty (scenes_of)
        meta = overlay_meta(config, seed, parent_hash, name, n_angles, unlabelled, total, scenes)
        w.write_meta(meta)
    return meta


def _summary(total: dict[str, Any], unit: str, config: CorruptConfig, n_scenes: int
             ) -> tuple[dict[str, Any], dict[str, Any]]:
    """(ratios, counts) recorded in meta.json."""
    if unit == UNIT_POINT_VIEW:
        return unit_invariants(total, config.kind, dict(config.params), n_scenes), total
    summary = ratios(total)
    summary["changed_of_verified"] = round(total.get("changed_verified", 0) / max(total.get("verified", 0), 1), 10)
    return summary, {k: (int(v) if float(v).is_integer() else v) for k, v in total.items()}


def _selection_note(config: CorruptConfig, unit: str) -> str:
    what = "(point, view) units" if unit == UNIT_POINT_VIEW else "label-table rows"
    sel = config.params.get("selection")
    if sel == "exact":
        return f"exact count per scene: round(kappa * N) of the N {what} drawn uniformly without replacement"
    if sel == "bernoulli":
        return f"Bernoulli per {what.removesuffix('s')} with probability kappa"
    return "deterministic given the clean labels and the scene seed (see the model's docstring)"
