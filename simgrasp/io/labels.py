"""The grasp-label format of a dataset: arrays, dtypes, the per-scene writer and readers.

This module owns the label files the labels stage (`simgrasp.labels`) adds to a scenes dataset
(`simgrasp.io.dataset`) and that corruption overlays and training read. It imports numpy, json and
`simgrasp.core` only: readers never import mujoco, torch or open3d. `docs/dataset-format.md` documents
every array; this docstring is the short version.

Files::

    DATASET/labels_meta.json            # artifact_meta (kind "labels"): label schema version, resolved
                                        # LabelConfig, versions, base seed, parent = scenes dataset hash,
                                        # reason/outcome names, counts, failed scenes with reasons
    DATASET/scenes/scene_XXXXX/
        labels.json                     # per scene: seed, config hash, sha256 of labels.npz, stats, timings
        labels.npz                      # the arrays below; written last, atomically; complete when its
                                        # sha256 is the one labels.json records

Grid (the same in every scene of a dataset): `views` (V,3) float64 unit view directions (approach =
-view), `angles` (A,) float64 rad, `depths` (D,) float64 m, `R_object_grasp` (V,A,3,3) float64 grasp
axes in the object frame, `analytic_friction` (Fa,) and `physics_friction` (Fp,) float64 mu lists,
`grasp_height` () float64 m (finger height, GraspGroup column 2).

Scene: `object_pose` (O,4,4) float64 T_world_object; `object_point_offsets` (O+1,) int64: object i's
grasp points are rows off[i]:off[i+1]. Points (P = total over objects): `point_object_id` (P,) int32,
`points_object` (P,3) float32 (object frame, m), `points_world` (P,3) float32 (world frame, m).

Dense analytic arrays over cells (P,V,A,D), one cell = one candidate, flat index
`np.ravel_multi_index((p, v, a, d), (P, V, A, D))`: `fc_score` float32 (smallest mu of
`analytic_friction` with force closure, NaN none), `width` float32 (label opening, m), `flags` uint8
(FLAG_* bits below).

Physics rows (M verified cells, ascending `phys_cell`): `phys_cell` int64, `phys_outcome` int8 and
`phys_reason` int8 (codes of `simgrasp.core.vocabulary`) of the trial at the largest mu of `physics_friction`,
`phys_score` float32 (smallest mu of `physics_friction` at which the trial succeeds, bisection; NaN none),
`phys_tested` (M,Fp) int8 (outcome at every mu the bisection ran, -1 untested), `phys_trials` int16,
and the diagnostics of the largest-mu trial where it was decided: `phys_lifted_height` float32 m,
`phys_slip_distance` float32 m, `phys_slip_angle` float32 rad (NaN: decided before closing ended),
`phys_lifted_object` int32 (-1 none),
`phys_seed` int64 (trial perturbation seed, -1: unperturbed); `phys_weight` float32: inverse inclusion
probability of the cell in the budgeted stratified sample (eligible / sampled of its stratum; 1 when every
eligible cell was verified), for unbiased rates. Cells that were not verified are absent.

The label table of a scene (what corruption and training operate on): one row per *valid* cell
(collision-free, not empty, not too wide, in contact), rows in ascending cell order; see `LabelTable`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.core.errors import DamagedFileError, DatasetError, InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.core.vocabulary import scene_dir_name, scene_id_of
from simgrasp.io.atomic import atomic_write_bytes, atomic_write_json, crash_point, npz_bytes
from simgrasp.io.hashing import load_npz, read_json, sha256_bytes, sha256_file

LABELS_KIND = "labels"
# The label format's version: bump it when the arrays or their layout change.
LABELS_SCHEMA_VERSION = 2
# What stored labels mean, per producer: bump an entry when its semantics change (a new physics engine,
# another analytic rule). Every labels.json records these; a reader refuses a label set made with other
# values (`check_label_versions`), and the label stage's resolved config holds them, so `simgrasp label`
# relabels. physics_engine 3: the trial's table and pre-grasp checks are the one collision rule
# (simgrasp.gripper.collision); analytic 3: the labels' collision flags are that rule's verdict, walls
# included (simgrasp.candidates.config.ANALYTIC_VERSION, its history). `collision_graze_m` is the rule's
# tolerance (simgrasp.gripper.collision.GRAZE); `mujoco` the MuJoCo release trials ran with (pinned in
# pyproject.toml, checked when a trial model is built: another release refuses to run) and
# `mujoco_options` the engine options that change outcomes (both CCD paths on: MuJoCo 4.2's default).
LABEL_SEMANTICS: dict[str, Any] = {
    "physics_engine": 3, "analytic": 3, "collision_graze_m": 0.001,
    "mujoco": "4.2.0", "mujoco_options": {"multiccd": True, "nativeccd": True},
}
LABELS_META = "labels_meta.json"
LABELS_NPZ = "labels.npz"
LABELS_JSON = "labels.json"

# Bits of `flags`. A cell with none of them set is "valid" (an annotated grasp, a row of the label table).
FLAG_COLLIDES = 1  # gripper at the grasp pose meets an object or the table
FLAG_COLLIDES_PATH = 2  # the approach sweep from the pre-grasp pose meets something (implied by 1)
FLAG_EMPTY = 4  # too few target-surface samples between the fingers
FLAG_TOO_WIDE = 8  # the target spans more than the maximum opening on the grasp line
FLAG_NO_CONTACT = 16  # the fingertips' closing line meets no target surface
FLAG_NAMES = {FLAG_COLLIDES: "collides", FLAG_COLLIDES_PATH: "collides_path", FLAG_EMPTY: "empty",
              FLAG_TOO_WIDE: "too_wide", FLAG_NO_CONTACT: "no_contact"}
INVALID_FLAGS = FLAG_COLLIDES | FLAG_COLLIDES_PATH | FLAG_EMPTY | FLAG_TOO_WIDE | FLAG_NO_CONTACT


# name: (dtype, shape symbols). Symbols: V A D Fa Fp O O+1 P M, and literal ints.
GRID_ARRAYS: dict[str, tuple[str, tuple[str | int, ...]]] = {
    "views": ("float64", ("V", 3)),
    "angles": ("float64", ("A",)),
    "depths": ("float64", ("D",)),
    "R_object_grasp": ("float64", ("V", "A", 3, 3)),
    "analytic_friction": ("float64", ("Fa",)),
    "physics_friction": ("float64", ("Fp",)),
    "grasp_height": ("float64", ()),
}
SCENE_ARRAYS: dict[str, tuple[str, tuple[str | int, ...]]] = {
    "object_pose": ("float64", ("O", 4, 4)),
    "object_point_offsets": ("int64", ("O+1",)),
    "point_object_id": ("int32", ("P",)),
    "points_object": ("float32", ("P", 3)),
    "points_world": ("float32", ("P", 3)),
    "fc_score": ("float32", ("P", "V", "A", "D")),
    "width": ("float32", ("P", "V", "A", "D")),
    "flags": ("uint8", ("P", "V", "A", "D")),
}
PHYS_ARRAYS: dict[str, tuple[str, tuple[str | int, ...]]] = {
    "phys_cell": ("int64", ("M",)),
    "phys_outcome": ("int8", ("M",)),
    "phys_reason": ("int8", ("M",)),
    "phys_score": ("float32", ("M",)),
    "phys_tested": ("int8", ("M", "Fp")),
    "phys_trials": ("int16", ("M",)),
    "phys_lifted_height": ("float32", ("M",)),
    "phys_slip_distance": ("float32", ("M",)),
    "phys_slip_angle": ("float32", ("M",)),
    "phys_lifted_object": ("int32", ("M",)),
    "phys_seed": ("int64", ("M",)),
    "phys_weight": ("float32", ("M",)),
}
ALL_ARRAYS = {**GRID_ARRAYS, **SCENE_ARRAYS, **PHYS_ARRAYS}


@dataclass(frozen=True, eq=False)
class SceneLabels:
    """Every array of one scene's labels.npz (see the module docstring for names, units and frames)."""

    views: np.ndarray
    angles: np.ndarray
    depths: np.ndarray
    R_object_grasp: np.ndarray
    analytic_friction: np.ndarray
    physics_friction: np.ndarray
    grasp_height: np.ndarray
    object_pose: np.ndarray
    object_point_offsets: np.ndarray
    point_object_id: np.ndarray
    points_object: np.ndarray
    points_world: np.ndarray
    fc_score: np.ndarray
    width: np.ndarray
    flags: np.ndarray
    phys_cell: np.ndarray
    phys_outcome: np.ndarray
    phys_reason: np.ndarray
    phys_score: np.ndarray
    phys_tested: np.ndarray
    phys_trials: np.ndarray
    phys_lifted_height: np.ndarray
    phys_slip_distance: np.ndarray
    phys_slip_angle: np.ndarray
    phys_lifted_object: np.ndarray
    phys_seed: np.ndarray
    phys_weight: np.ndarray

    def __post_init__(self) -> None:
        # Cast to the schema's dtypes and check every shape against the others.
        for name, (dtype, _shape) in ALL_ARRAYS.items():
            a = np.asarray(getattr(self, name)).astype(dtype, copy=False)
            object.__setattr__(self, name, a if a.flags.c_contiguous else a.copy())  # (keeps 0-d arrays 0-d)
        sizes = {"V": len(self.views), "A": len(self.angles), "D": len(self.depths),
                 "Fa": len(self.analytic_friction), "Fp": len(self.physics_friction),
                 "O": len(self.object_pose), "O+1": len(self.object_pose) + 1,
                 "P": len(self.point_object_id), "M": len(self.phys_cell)}
        for name, (_dtype, shape) in ALL_ARRAYS.items():
            want = tuple(sizes[s] if isinstance(s, str) else s for s in shape)
            got = getattr(self, name).shape
            if got != want:
                raise InputError(f"SceneLabels.{name} has shape {got}, expected {want} ({shape})")
        off = self.object_point_offsets
        if off[0] != 0 or off[-1] != sizes["P"] or np.any(np.diff(off) < 0):
            raise InputError("SceneLabels.object_point_offsets must rise from 0 to P (points per object)")
        if len(self.phys_cell) and (np.any(np.diff(self.phys_cell) <= 0) or self.phys_cell[0] < 0
                                    or self.phys_cell[-1] >= self.n_cells):
            raise InputError("SceneLabels.phys_cell must be distinct flat cell indices in ascending order")

    # --- shape and masks ---------------------------------------------------------------------------

    @property
    def grid_shape(self) -> tuple[int, int, int, int]:
        """(P, V, A, D) of the dense arrays."""
        p, v, a, d = self.flags.shape
        return p, v, a, d

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.flags.shape))

    @property
    def n_objects(self) -> int:
        return len(self.object_pose)

    @property
    def valid(self) -> np.ndarray:
        """(P,V,A,D) bool: cells with no FLAG_* bit (collision-free, not empty, in contact, not too wide)."""
        return np.asarray((self.flags & INVALID_FLAGS) == 0)

    @property
    def collision_free(self) -> np.ndarray:
        return np.asarray((self.flags & (FLAG_COLLIDES | FLAG_COLLIDES_PATH)) == 0)

    def cell_indices(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(point, view, angle, depth) indices of flat cell indices."""
        return np.unravel_index(np.asarray(cells, dtype=np.int64), self.grid_shape)  # type: ignore[return-value]

    def physical_score_dense(self) -> np.ndarray:
        """(P,V,A,D) float32: phys_score where verified, NaN elsewhere (use `verified_dense` to tell apart)."""
        out = np.full(self.n_cells, np.nan, dtype=np.float32)
        out[self.phys_cell] = self.phys_score
        return out.reshape(self.grid_shape)

    def verified_dense(self) -> np.ndarray:
        out = np.zeros(self.n_cells, dtype=bool)
        out[self.phys_cell] = True
        return out.reshape(self.grid_shape)

    # --- poses -------------------------------------------------------------------------------------

    def cell_poses(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R_world_grasp (N,3,3), t_world (N,3), depth (N,)) float64 of flat cell indices.

        t is the grasp point (GraspNet: the fingers reach `depth` past it along the approach x axis).
        """
        p, v, a, d = self.cell_indices(cells)
        obj = self.point_object_id[p]
        T = self.object_pose[obj]
        R = np.einsum("nij,njk->nik", T[:, :3, :3], self.R_object_grasp[v, a])
        t = np.einsum("nij,nj->ni", T[:, :3, :3], self.points_object[p].astype(np.float64)) + T[:, :3, 3]
        return R, t, self.depths[d].astype(np.float64)

    def to_graspset(self, cells: np.ndarray, score: np.ndarray) -> GraspSet:
        """The cells as a GraspSet (GraspGroup rows) with the given (N,) scores."""
        cells = np.asarray(cells, dtype=np.int64)
        R, t, depth = self.cell_poses(cells)
        n = len(cells)
        return GraspSet(score=np.asarray(score, dtype=np.float64),
                        width=self.width.reshape(-1)[cells].astype(np.float64),
                        height=np.full(n, float(self.grasp_height)), depth=depth, rotation=R, translation=t,
                        object_id=self.point_object_id[self.cell_indices(cells)[0]].astype(np.int64))

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True, eq=False)
class LabelTable:
    """One row per valid cell of a scene, ascending `cell` (the row order overlays align with).

    `score` is `score_physical` or `score_analytic`, as asked. Scores are friction coefficients mu
    (smaller is a better grasp, GraspNet's semantics); NaN: no mu of the list succeeds, and for
    `score_physical` also "not verified" (tell the two apart with `verified`).
    """

    cell: np.ndarray  # (N,) int64 flat cell index
    object_id: np.ndarray  # (N,) int32 scene object id
    point_index: np.ndarray  # (N,) int32 scene-wide grasp point index
    view_index: np.ndarray  # (N,) int16
    angle_index: np.ndarray  # (N,) int16
    depth_index: np.ndarray  # (N,) int16
    width: np.ndarray  # (N,) float32 m
    score_analytic: np.ndarray  # (N,) float32 mu of force closure, NaN none
    score_physical: np.ndarray  # (N,) float32 mu of physical success, NaN none or unverified
    verified: np.ndarray  # (N,) bool
    score: np.ndarray  # (N,) float32, one of the two above
    score_source: str = "physical"

    def __len__(self) -> int:
        return len(self.cell)

    def columns(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "score_source"}


def make_label_table(labels: SceneLabels, score: str = "physical") -> LabelTable:
    """The label table of one scene's labels (see `LabelTable`)."""
    if score not in ("physical", "analytic"):
        raise InputError(f'label_table: score = {score!r}; use "physical" or "analytic"')
    cells = np.flatnonzero(labels.valid)
    p, v, a, d = labels.cell_indices(cells)
    phys = labels.physical_score_dense().reshape(-1)[cells]
    ana = labels.fc_score.reshape(-1)[cells]
    return LabelTable(
        cell=cells.astype(np.int64), object_id=labels.point_object_id[p].astype(np.int32),
        point_index=p.astype(np.int32), view_index=v.astype(np.int16), angle_index=a.astype(np.int16),
        depth_index=d.astype(np.int16), width=labels.width.reshape(-1)[cells].astype(np.float32),
        score_analytic=ana.astype(np.float32), score_physical=phys.astype(np.float32),
        verified=labels.verified_dense().reshape(-1)[cells],
        score=(phys if score == "physical" else ana).astype(np.float32),
        score_source=score,
    )


# --- writing -----------------------------------------------------------------------------------------


def labels_npz_bytes(labels: SceneLabels) -> bytes:
    """labels.npz content: compressed, deterministic (see `simgrasp.io.atomic.npz_bytes`)."""
    return npz_bytes(labels.arrays())


def write_scene_labels(shard: Path, labels: SceneLabels, record: dict[str, Any]) -> str:
    """Write labels.json, then labels.npz (both atomic) into a scene shard; returns the npz sha256.

    labels.json records the sha256 of the labels.npz that belongs to it, so a kill between the two
    writes (a new labels.json beside an old or no labels.npz) leaves a scene that is not complete
    (`scene_labels_complete(..., verify=True)`): the stage redoes it and readers refuse it.
    """
    shard = Path(shard)
    data = labels_npz_bytes(labels)
    digest = sha256_bytes(data)
    doc = {"kind": "scene-labels", "label_schema_version": LABELS_SCHEMA_VERSION,
           "label_semantics": dict(LABEL_SEMANTICS), **record, "labels_npz_sha256": digest}
    atomic_write_json(shard / LABELS_JSON, doc)
    crash_point("labels:json-written")
    atomic_write_bytes(shard / LABELS_NPZ, data)
    for name in (LABELS_JSON, LABELS_NPZ):  # mkstemp makes owner-only files; datasets are shared read-only
        (shard / name).chmod(0o644)
    return digest


def label_fix(dataset: Path) -> str:
    """What rewrites the damaged labels of a scene of `dataset` (for error messages)."""
    return f"rerun `simgrasp label {dataset}` (it relabels scenes whose files are damaged or stale)"


# --- reading -----------------------------------------------------------------------------------------


def read_scene_labels(shard: Path) -> SceneLabels:
    """Read one shard's labels.npz (numpy only), checked against the sha256 labels.json records."""
    shard = Path(shard)
    p = shard / LABELS_NPZ
    dataset = shard.parent.parent
    if not p.is_file():
        raise DatasetError(f"{p} missing: label this dataset with `simgrasp label {dataset}`")
    rec = read_scene_record(shard)
    digest = rec.get("labels_npz_sha256") if rec else None
    z = load_npz(p, digest, label_fix(dataset), manifest=str(shard / LABELS_JSON))
    missing = sorted(set(ALL_ARRAYS) - set(z))
    if missing:
        raise DatasetError(f"{p}: arrays {missing} missing; relabel with this simgrasp version")
    return SceneLabels(**{k: z[k] for k in ALL_ARRAYS})


def read_scene_record(shard: Path) -> dict[str, Any] | None:
    """labels.json of a shard, or None if absent or unreadable."""
    try:
        rec = read_json(Path(shard) / LABELS_JSON)
    except DamagedFileError:
        return None
    return rec if isinstance(rec, dict) else None


def label_versions_differ(doc: dict[str, Any]) -> bool:
    """True if a labels.json record was written by a simgrasp whose label versions differ from this one's."""
    return doc.get("label_schema_version") != LABELS_SCHEMA_VERSION or doc.get("label_semantics") != LABEL_SEMANTICS


def check_label_versions(doc: dict[str, Any], root: Path, where: Path) -> None:
    """Refuse a label record made by another simgrasp version, with the command that relabels."""
    if label_versions_differ(doc):
        raise DatasetError(
            f"{where}: labels made by another simgrasp (label schema {doc.get('label_schema_version')}, "
            f"{doc.get('label_semantics') or 'physics engine 1'}; this one reads schema {LABELS_SCHEMA_VERSION}, "
            f"{LABEL_SEMANTICS}): relabel with `simgrasp label {root} --overwrite`"
        )


def scene_labels_complete(shard: Path, config_hash: str | None = None, verify: bool = False) -> bool:
    """True if the shard has labels.npz and labels.json of this simgrasp's label versions (and, if given,
    made with `config_hash`; with `verify` also labels.npz's sha256 must be the one labels.json records). Labels
    of other versions are not complete: the label stage redoes them."""
    shard = Path(shard)
    if not (shard / LABELS_NPZ).is_file():
        return False
    rec = read_scene_record(shard)
    if rec is None or label_versions_differ(rec):
        return False
    if config_hash is not None and rec.get("config_hash") != config_hash:
        return False
    return not verify or sha256_file(shard / LABELS_NPZ) == rec.get("labels_npz_sha256")


def _checked_complete(shard: Path, root: Path) -> bool:
    """`scene_labels_complete`, but labels of another simgrasp version, and a labels.json that is missing,
    unreadable or not a label record beside a labels.npz, are refused (readers' check)."""
    shard = Path(shard)
    if not (shard / LABELS_NPZ).is_file():
        return False
    rec = read_json(shard / LABELS_JSON, fix=label_fix(root))
    if not isinstance(rec, dict) or not isinstance(rec.get("labels_npz_sha256"), str):
        raise DamagedFileError(f"{shard / LABELS_JSON} is damaged (no label record with the sha256 of "
                               f"{LABELS_NPZ}); {label_fix(root)}")
    check_label_versions(rec, root, shard / LABELS_JSON)
    return scene_labels_complete(shard)


def read_labels_meta(root: Path) -> dict[str, Any]:
    """labels_meta.json of a dataset, checked for kind and label schema."""
    root = Path(root)
    if not root.exists():
        raise DatasetError(f"{root} does not exist; check the path (a labelled dataset is made by "
                           "`simgrasp generate` or `simgrasp scenes` + `simgrasp label`)")
    if not root.is_dir():
        raise DatasetError(f"{root} is a file, not a dataset folder")
    p = root / LABELS_META
    if not p.is_file():
        raise DatasetError(f"{root} has no labels ({LABELS_META} missing); run `simgrasp label {root}`")
    meta = read_json(p, fix=label_fix(root))
    meta = meta if isinstance(meta, dict) else {}
    if meta.get("kind") != LABELS_KIND or meta.get("schema_version") != LABELS_SCHEMA_VERSION:
        raise DatasetError(
            f"{p}: kind {meta.get('kind')!r}, label schema {meta.get('schema_version')}; this simgrasp reads "
            f"{LABELS_KIND!r} schema {LABELS_SCHEMA_VERSION}: relabel with `simgrasp label {root} --overwrite`"
        )
    return meta


def _shard(root: Path, scene_id: int) -> Path:
    return Path(root) / "scenes" / scene_dir_name(scene_id)


def labeled_scene_ids(root: Path) -> list[int]:
    """Ids of the scenes of a dataset whose labels are complete, ascending; labels made by another
    simgrasp version are refused (a DatasetError naming the command that relabels)."""
    if not Path(root).is_dir():
        what = "is a file, not a dataset folder" if Path(root).exists() else "does not exist; check the path"
        raise DatasetError(f"{root} {what}")
    sdir = Path(root) / "scenes"
    if not sdir.is_dir():
        return []
    out = []
    for p in sdir.iterdir():
        sid = scene_id_of(p.name)
        if sid is not None and _checked_complete(p, Path(root)):
            out.append(sid)
    return sorted(out)


def load_scene_labels(dataset: str | Path, scene_id: int) -> SceneLabels:
    """The labels of scene `scene_id` of a dataset directory."""
    shard = _shard(Path(dataset), scene_id)
    if not _checked_complete(shard, Path(dataset)):
        raise DatasetError(
            f"{dataset}: scene {scene_id} has no complete labels (labeled: {labeled_scene_ids(Path(dataset))[:5]}...); "
            f"run `simgrasp label {dataset}`"
        )
    return read_scene_labels(shard)


def label_table(dataset: str | Path, scene_id: int, score: str = "physical") -> LabelTable:
    """The label table of one scene of a dataset (see `LabelTable`); numpy only."""
    return make_label_table(load_scene_labels(dataset, scene_id), score)


class LabelDataset:
    """Read-only view of a dataset's labels (numpy and json only: safe on the training side)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.meta = read_labels_meta(self.root)

    @property
    def scene_ids(self) -> list[int]:
        return labeled_scene_ids(self.root)

    def __len__(self) -> int:
        return len(self.scene_ids)

    def labels(self, scene_id: int) -> SceneLabels:
        return load_scene_labels(self.root, scene_id)

    def record(self, scene_id: int) -> dict[str, Any]:
        rec = read_scene_record(_shard(self.root, scene_id))
        if rec is None:
            raise DatasetError(f"{self.root}: scene {scene_id} has no labels.json")
        return rec

    def label_table(self, scene_id: int, score: str = "physical") -> LabelTable:
        return make_label_table(self.labels(scene_id), score)
