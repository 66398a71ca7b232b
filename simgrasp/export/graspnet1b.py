"""`export_graspnet1b`: a labelled simgrasp dataset in GraspNet-1Billion's layout (docs/design.md §13).

What graspnet-baseline's `GraspNetDataset` / `load_grasp_labels` and graspnetAPI's `GraspNet` read::

    OUT/scenes/scene_NNNN/object_id_list.txt          # GraspNet object ids of the scene, one a line
    OUT/scenes/scene_NNNN/<camera>/rgb/VVVV.png       # (H, W, 3) uint8, MuJoCo render, same camera
                                  /depth/VVVV.png     # (H, W) uint16, metres * factor_depth (0: no return)
                                  /label/VVVV.png     # (H, W) object id + 1, 0 table and background
                                  /meta/VVVV.mat      # cls_indexes, poses (3, 4, n), intrinsic_matrix, factor_depth
                                  /annotations/VVVV.xml  # object poses in this camera's frame (graspnetAPI)
                                  /camera_poses.npy   # (V, 4, 4) T_cam0_camV
                                  /cam0_wrt_table.npy # (4, 4) T_table_cam0 (table frame = simgrasp's world)
                                  /camK.npy           # (3, 3) intrinsics
    OUT/scenes/scene_NNNN/simgrasp.json               # source dataset, scene, overlay (written last)
    OUT/grasp_label/OOO_labels.npz                    # points (Np, 3), offsets (Np, V, A, D, 3), scores (Np, V, A, D)
    OUT/tolerance/OOO_tolerance.npy                   # (Np, V, A, D), generate_tolerance_label.py's rule
    OUT/collision_label/scene_NNNN/collision_labels.npz  # arr_i (Np, V, A, D) bool per object i of the scene
    OUT/scene_label/scene_NNNN/labels.npz             # per-scene labels (scene label mode only, below)
    OUT/models/OOO/nontextured.ply, textured.obj, textured.sdf  # the collision mesh the labels were computed
                                                      # on: dense cloud, mesh, signed distance (export.models)
    OUT/splits.json, OUT/simgrasp_export.json         # GraspNet scene ids per split; what was exported

Object ids OOO are the object's index in its library's manifest (stable across exports of one library);
scene ids NNNN are laid out per split at graspnet-baseline's offsets (train 0, test_seen 100,
test_similar 130, test_novel 160), continuing past a block when it is full (splits.json says where).

Label modes. GraspNet keeps grasp scores per *object* (scene independent) and only collisions per scene.
simgrasp's analytic labels are exactly that (force closure on the object alone), so a clean analytic
export ("object" mode) is GraspNet's own layout and trains unmodified. Physical and hybrid scores and
corruption overlays differ from scene to scene; they go to `scene_label/scene_NNNN/labels.npz`
("scene" mode: `scores_i`, `offsets_i`, `tolerance_i`, `observed_i` per object i), the object files then
hold `points` only, so that graspnet-baseline unmodified fails loudly instead of training on clean labels.
docs/interop.md gives the lines a user changes.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from tyro.conf import Suppress

from simgrasp.assets.library import Library
from simgrasp.core.errors import DatasetError, InputError
from simgrasp.core.transforms import invert_T
from simgrasp.export import files
from simgrasp.export.labels import (
    SCORE_SOURCES,
    GraspNetArrays,
    clean_grid,
    graspnet_object_arrays,
    overlay_grid,
    tolerance_labels,
)
from simgrasp.io.atomic import atomic_directory, atomic_write_bytes, atomic_write_json, npz_bytes
from simgrasp.io.dataset import SceneDataset
from simgrasp.io.hashing import sha256_bytes
from simgrasp.io.labels import LabelDataset, SceneLabels
from simgrasp.io.lock import LOCK_NAME
from simgrasp.io.meta import artifact_meta

log = logging.getLogger(__name__)

EXPORT_KIND = "graspnet1b-export"
EXPORT_SCHEMA_VERSION = 2
EXPORT_META = "simgrasp_export.json"
SCENE_RECORD = "simgrasp.json"
PLACEHOLDER_KEY = "simgrasp_no_object"  # an empty label file of an id no exported object has (--size graspnet)
# graspnet-baseline's and graspnetAPI's scene id blocks: split -> [first, end)
GRASPNET_SPLITS = {"train": (0, 100), "test_seen": (100, 130), "test_similar": (130, 160), "test_novel": (160, 190)}
AUTO_SPLIT = {"seen": "train", "similar": "test_similar", "novel": "test_novel"}
CAMERAS = ("realsense", "kinect")  # graspnetAPI accepts only these camera names
# What graspnet-baseline hard-codes (dataset/graspnet_dataset.py, train.py, models/graspnet.py): 256 images
# of 1280 x 720 a scene, labels on 300 views x 12 angles x 4 depths, label files 000..087 without 018.
GRASPNET_SIZE: dict[str, Any] = {"views": 256, "width": 1280, "height": 720, "grid": (300, 12, 4), "objects": 88,
                                 "skipped_id": 18}


@dataclass(frozen=True)
class GraspNet1BConfig:
    """What `simgrasp export --format graspnet1b` writes (the fields with a docstring are its flags; `record` is
    the form simgrasp_export.json holds)."""

    overlay: str | None = None
    """graspnet1b: corruption overlay NAME of the dataset (labels per scene)"""
    split: Literal["auto", "train", "test_seen", "test_similar", "test_novel"] = "auto"
    """graspnet1b: GraspNet split of the scenes (auto: seen -> train, similar -> test_similar, novel -> test_novel)"""
    labels: Literal["auto", "object", "scene"] = "auto"
    ("graspnet1b: object: GraspNet's per-object labels (clean analytic only); scene: per-scene labels "
     "(overlays, physical scores); auto: object when possible")
    camera: Literal["realsense", "kinect"] = "realsense"
    """graspnet1b: camera folder name"""
    no_rgb: bool = False
    """graspnet1b: skip the RGB renders (graspnet-baseline reads rgb/ too)"""
    factor_depth: float = 1000.0
    """graspnet1b: depth PNG units per metre (1000: mm)"""
    first_id: int | None = None
    """graspnet1b: first GraspNet scene id (default: the split's next free)"""
    scenes: tuple[int, ...] | Literal["all"] = "all"
    """graspnet1b: simgrasp scene ids (e.g. 0 3), or all: every labelled scene"""
    size: Literal["any", "graspnet"] = "any"
    ("graspnet1b: graspnet: check that graspnet-baseline reads the export unmodified (256 images of 1280 x 720, "
     "the 300 x 12 x 4 grid, scene ids inside its blocks, label files 000..087 without 018)")
    # the export command's --score, shared with its graspgroup format (there physical by default)
    score: Suppress[str] = "analytic"  # clean score source: analytic (GraspNet's semantics), physical, hybrid
    model_spacing: Suppress[float] = 0.001  # m: models/OOO/nontextured.ply holds a surface sample per model_spacing^2
    sdf_dim: Suppress[int] = 100  # models/OOO/textured.sdf cells per axis (dex-net's default)
    mu_thresh: Suppress[float] = 0.55  # tolerance labels: generate_tolerance_label.py's defaults
    pos_ratio_thresh: Suppress[float] = 0.8

    def __post_init__(self) -> None:
        if self.split != "auto" and self.split not in GRASPNET_SPLITS:
            raise InputError(f"--split {self.split!r}: use auto or one of {', '.join(GRASPNET_SPLITS)}")
        if self.score not in SCORE_SOURCES:
            raise InputError(f"--score {self.score!r}: use one of {', '.join(SCORE_SOURCES)}")
        if self.labels not in ("auto", "object", "scene"):
            raise InputError(f"--labels {self.labels!r}: use auto, object or scene")
        if self.labels == "object" and (self.overlay is not None or self.score != "analytic"):
            raise InputError("--labels object holds scene-independent labels only (clean, analytic scores); "
                             "an overlay or a physical/hybrid score needs --labels scene")
        if self.camera not in CAMERAS:
            raise InputError(f"--camera {self.camera!r}: graspnetAPI accepts {' or '.join(CAMERAS)}")
        if self.size not in ("any", "graspnet"):
            raise InputError(f"--size {self.size!r}: use any or graspnet")
        if not self.factor_depth > 0:
            raise InputError(f"--factor-depth {self.factor_depth}: must be > 0 (GraspNet: 1000)")
        if self.scenes != "all" and (not self.scenes or min(self.scenes) < 0):
            raise InputError(f"--scenes {' '.join(map(str, self.scenes))}: give one or more scene ids >= 0, or all")

    @property
    def rgb(self) -> bool:
        """Render RGB images (MuJoCo, headless)."""
        return not self.no_rgb

    @property
    def scene_ids(self) -> tuple[int, ...] | None:
        """The simgrasp scene ids to export (None: every labelled scene)."""
        return None if self.scenes == "all" else self.scenes

    def record(self) -> dict[str, Any]:
        """simgrasp_export.json's record of these settings (JSON-ready)."""
        return {"split": self.split, "overlay": self.overlay, "score": self.score, "labels": self.labels,
                "camera": self.camera, "rgb": self.rgb, "factor_depth": self.factor_depth, "first_id": self.first_id,
                "scene_ids": None if self.scene_ids is None else list(self.scene_ids), "size": self.size,
                "model_spacing": self.model_spacing, "sdf_dim": self.sdf_dim, "mu_thresh": self.mu_thresh,
                "pos_ratio_thresh": self.pos_ratio_thresh}

    @property
    def label_mode(self) -> str:
        if self.labels != "auto":
            return self.labels
        return "object" if self.overlay is None and self.score == "analytic" else "scene"


def graspnet1b_scene_name(graspnet_id: int) -> str:
    """GraspNet-1Billion's own scene folder name (`scene_0100`, four digits), not simgrasp's shard name
    (`simgrasp.core.vocabulary.scene_dir_name`, five digits)."""
    return f"scene_{int(graspnet_id):04d}"


def library_object_ids(library: Library, size: str = "any") -> dict[str, int]:
    """GraspNet object id of every library object: its index in the manifest (sorted by name). At
    `size="graspnet"` the id graspnet-baseline skips (18: `if i == 18: continue`) is left out, so every
    object it loads has labels: index k gets id k + (k >= 18)."""
    skip = GRASPNET_SIZE["skipped_id"] if size == "graspnet" else None
    return {o.name: k + (skip is not None and k >= skip) for k, o in enumerate(library.objects)}


def _check_graspnet_size(dset: SceneDataset, first: SceneLabels | None, specs: dict[int, Any],
                         splits: dict[int, str], obj_ids: dict[str, int], root: Path) -> None:
    """--size graspnet: the dataset has graspnet-baseline's image count, resolution and grid, and every
    object of a training scene has an id its load_grasp_labels reads (0..87)."""
    cam, n_views = dset.meta["config"]["camera"], dset.meta["config"]["views"]["count"]
    want = GRASPNET_SIZE
    if (n_views, cam["width"], cam["height"]) != (want["views"], want["width"], want["height"]):
        raise InputError(f"--size graspnet: {root} has {n_views} images of {cam['width']} x {cam['height']} a scene; "
                         "graspnet-baseline reads 256 of 1280 x 720: generate with --family graspnet")
    if first is not None and (len(first.views), len(first.angles), len(first.depths)) != want["grid"]:
        raise InputError(f"--size graspnet: {root} is labelled on {len(first.views)} x {len(first.angles)} x "
                         f"{len(first.depths)}; graspnet-baseline hard-codes 300 x 12 x 4: label with --grid graspnet")
    for sid, spec in specs.items():
        if splits[sid] != "train":
            continue  # test scenes are read without labels (test.py: load_label=False)
        high = [o.name for o in spec.objects if obj_ids[o.name] >= want["objects"]]
        if high:
            raise InputError(f"--size graspnet: training scene {sid} holds {high[0]} (GraspNet id "
                             f"{obj_ids[high[0]]}); graspnet-baseline loads labels of ids 0..87 only: build the "
                             "library with at most 87 objects, or export without --size graspnet")


def _placeholder_labels(out: Path, grid: dict[str, Any]) -> list[int]:
    """Empty label and tolerance files for the ids 0..87 no exported object has, so that graspnet-baseline's
    load_grasp_labels (which opens every one) runs; no scene holds such an id. Returns the ids written."""
    V, A, D = grid["views"], grid["angles"], len(grid["depths"])
    done = []
    for gid in range(GRASPNET_SIZE["objects"]):
        label_path = out / "grasp_label" / f"{gid:03d}_labels.npz"
        if gid == GRASPNET_SIZE["skipped_id"] or label_path.is_file():
            continue
        atomic_write_bytes(out / "tolerance" / f"{gid:03d}_tolerance.npy",
                           files.npy_bytes(np.zeros((0, V, A, D), dtype=np.float32)))
        atomic_write_bytes(label_path, npz_bytes({
            "points": np.zeros((0, 3), np.float32), "offsets": np.zeros((0, V, A, D, 3), np.float32),
            "scores": np.zeros((0, V, A, D), np.float32), PLACEHOLDER_KEY: np.array(True)}))
        done.append(gid)
    return done


def _is_placeholder(path: Path) -> bool:
    if not path.is_file():
        return False
    with np.load(path, allow_pickle=False) as z:
        return PLACEHOLDER_KEY in z.files


def _write_once(path: Path, data: bytes, what: str) -> None:
    """Write `data` unless `path` already holds exactly it; different bytes are a conflict."""
    if path.is_file():
        if sha256_bytes(path.read_bytes()) != sha256_bytes(data):
            raise DatasetError(f"{path} already holds other {what}; export into a new --out (exports of one "
                               "directory must share library, candidate grid and label mode)")
        return
    atomic_write_bytes(path, data)


def _read_export_meta(out: Path) -> dict[str, Any] | None:
    p = out / EXPORT_META
    if not p.is_file():
        # The command line's output guard holds OUT/.simgrasp.lock while this runs: that file is not content.
        if out.is_dir() and any(p.name != LOCK_NAME for p in out.iterdir()):
            raise DatasetError(f"{out} is not empty and holds no {EXPORT_META}; choose a new --out")
        return None
    meta = json.loads(p.read_text())
    if meta.get("kind") != EXPORT_KIND or meta.get("schema_version") != EXPORT_SCHEMA_VERSION:
        raise DatasetError(f"{p}: kind {meta.get('kind')!r} schema {meta.get('schema_version')}; this simgrasp "
                           f"writes {EXPORT_KIND!r} schema {EXPORT_SCHEMA_VERSION}: export into a new --out")
    return meta


def _check_compatible(meta: dict[str, Any], layout: dict[str, Any], out: Path) -> None:
    for k, v in layout.items():
        if meta["layout"].get(k) != v:
            raise DatasetError(f"{out} was exported with {k} = {meta['layout'].get(k)!r}, this export has {v!r}; "
                               "export into a new --out")


def _assign_ids(meta: dict[str, Any] | None, source: str, scenes: list[tuple[int, str]],
                first_id: int | None, size: str = "any") -> dict[int, int]:
    """GraspNet id of each (simgrasp scene id, split): the id it already has (a rerun), else the next free
    id of its split's block (or from `first_id`). At size "graspnet" an id past the block is refused."""
    used: dict[int, str] = {}
    had: dict[tuple[int, str], int] = {}
    for rec in (meta or {}).get("scenes", {}).values():
        used[int(rec["graspnet_id"])] = rec["split"]
        if rec["source"] == source:
            had[(int(rec["scene_id"]), rec["split"])] = int(rec["graspnet_id"])
    out: dict[int, int] = {}
    for sid, split in scenes:
        if (sid, split) in had:
            out[sid] = had[(sid, split)]
            continue
        gid = GRASPNET_SPLITS[split][0] if first_id is None else first_id
        while gid in used:
            gid += 1
        lo, hi = GRASPNET_SPLITS[split]
        if size == "graspnet" and not lo <= gid < hi:
            raise InputError(f"--size graspnet: split {split} holds GraspNet scenes {lo}..{hi - 1} and this export "
                             f"would put a scene at {gid}; export at most {hi - lo} {split} scenes (--scenes)")
        used[gid] = split
        out[sid] = gid
    return out


def _split_of(config: GraspNet1BConfig, spec_split: str, scene_id: int) -> str:
    if config.split != "auto":
        return config.split
    if spec_split not in AUTO_SPLIT:
        raise InputError(f"scene {scene_id} has split {spec_split!r}; pass --split with one of "
                         f"{', '.join(GRASPNET_SPLITS)}")
    return AUTO_SPLIT[spec_split]


def _camera_arrays(views: dict[str, np.ndarray], spec: Any) -> dict[str, np.ndarray]:
    """Per view: T_camera_object of every object; camera_poses (T_cam0_camV) and cam0_wrt_table."""
    T_wc = np.asarray(views["T_world_camera"], dtype=np.float64)
    T_wo = np.stack([o.T_world_object for o in spec.objects])
    T_cw = np.stack([invert_T(T) for T in T_wc])
    return {"T_camera_object": np.einsum("vij,ojk->voik", T_cw, T_wo),
            "camera_poses": np.einsum("ij,vjk->vik", T_cw[0], T_wc), "cam0_wrt_table": T_wc[0]}


def _render_rgb(spec: Any, library: Library, camera_cfg: dict[str, Any], T_wc: np.ndarray) -> np.ndarray:
    """RGB images (V, H, W, 3) uint8 of the scene from its own cameras (MuJoCo, headless)."""
    from simgrasp.sensing.camera import CameraConfig
    from simgrasp.sensing.render import SceneRenderer, render_model

    cam = CameraConfig(**camera_cfg)
    model, data = render_model(spec, library, cam)
    with SceneRenderer(model, data, cam) as r:
        return np.stack([r.rgb(T) for T in T_wc])


def _object_files(out: Path, gid: int, arrays: GraspNetArrays, mode: str, config: GraspNet1BConfig,
                  library: Library, name: str) -> None:
    """grasp_label, tolerance and model files of one object (written once, identical on every export)."""
    if _is_placeholder(out / "grasp_label" / f"{gid:03d}_labels.npz"):  # an object of this id arrives now
        (out / "tolerance" / f"{gid:03d}_tolerance.npy").unlink(missing_ok=True)
        (out / "grasp_label" / f"{gid:03d}_labels.npz").unlink()
    if mode == "object":
        label = npz_bytes({"points": arrays.points, "offsets": arrays.offsets, "scores": arrays.scores})
        tol_path = out / "tolerance" / f"{gid:03d}_tolerance.npy"
        label_path = out / "grasp_label" / f"{gid:03d}_labels.npz"
        # Tolerance is a function of the label file: written with it, recomputed only when it is new.
        if not (tol_path.is_file() and label_path.is_file() and label_path.read_bytes() == label):
            tol = tolerance_labels(arrays.points, arrays.scores, config.mu_thresh, config.pos_ratio_thresh)
            _write_once(tol_path, files.npy_bytes(tol), f"tolerance of {name}")
    else:  # scene mode: scores live per scene; no `scores` key so an unmodified loader cannot read clean ones
        label = npz_bytes({"points": arrays.points, "simgrasp_scene_labels": np.array(True)})
    _write_once(out / "grasp_label" / f"{gid:03d}_labels.npz", label, f"grasp labels of {name}")
    mdir = out / "models" / f"{gid:03d}"
    if not (mdir / "textured.sdf").is_file():  # written last: its presence means the model folder is whole
        import trimesh

        from simgrasp.export import models

        rec = library.get(name)
        mesh = trimesh.load(library.path(rec.collision_mesh), force="mesh", process=False)
        atomic_write_bytes(mdir / "nontextured.ply", models.model_ply_bytes(mesh, config.model_spacing))
        atomic_write_bytes(mdir / "textured.obj", models.mesh_obj_bytes(mesh))
        atomic_write_bytes(mdir / "textured.sdf", models.sdf_file_bytes(*models.sdf_grid(mesh, config.sdf_dim)))


def _scene_labels(L: SceneLabels, dataset: Path, sid: int, config: GraspNet1BConfig) -> list[GraspNetArrays]:
    grid = (overlay_grid(dataset, sid, config.overlay, L) if config.overlay is not None
            else clean_grid(L, config.score))
    return [graspnet_object_arrays(L, grid, i) for i in range(L.n_objects)]


def _write_scene(out: Path, gid: int, dset: SceneDataset, sid: int, spec: Any, library: Library,
                 arrays: list[GraspNetArrays], ids: list[int], config: GraspNet1BConfig, record: dict[str, Any]
                 ) -> None:
    """Every per-scene file of one scene; the scene folder (with simgrasp.json) is renamed into place last."""
    name = graspnet1b_scene_name(gid)
    atomic_write_bytes(out / "collision_label" / name / "collision_labels.npz",
                       npz_bytes({f"arr_{i}": a.collision for i, a in enumerate(arrays)}))
    if config.label_mode == "scene":
        doc: dict[str, np.ndarray] = {}
        for i, a in enumerate(arrays):
            doc |= {f"scores_{i}": a.scores, f"offsets_{i}": a.offsets, f"observed_{i}": a.observed,
                    f"tolerance_{i}": tolerance_labels(a.points, a.scores, config.mu_thresh, config.pos_ratio_thresh)}
        atomic_write_bytes(out / "scene_label" / name / "labels.npz", npz_bytes(doc))
    views = dset.views(sid)
    depth = views.get("depth_noisy", views["depth"])
    cam = _camera_arrays(views, spec)
    camera_cfg = dset.meta["config"]["camera"]
    rgb = _render_rgb(spec, library, camera_cfg, views["T_world_camera"]) if config.rgb else None
    gids = np.asarray(ids, dtype=np.int64)
    names = [o.name for o in spec.objects]
    record["views"] = len(depth)
    with atomic_directory(out / "scenes" / name) as tmp:
        (tmp / "object_id_list.txt").write_text("".join(f"{g}\n" for g in ids))
        cdir = tmp / config.camera
        for sub in ("rgb", "depth", "label", "meta", "annotations"):
            (cdir / sub).mkdir(parents=True)
        for v in range(len(depth)):
            stem = f"{v:04d}"
            (cdir / "depth" / f"{stem}.png").write_bytes(
                files.png_bytes(files.depth_png(depth[v], config.factor_depth)))
            (cdir / "label" / f"{stem}.png").write_bytes(
                files.png_bytes(files.label_png(views["segmentation"][v], gids)))
            if rgb is not None:
                (cdir / "rgb" / f"{stem}.png").write_bytes(files.png_bytes(rgb[v]))
            (cdir / "meta" / f"{stem}.mat").write_bytes(
                files.meta_mat_bytes(gids + 1, cam["T_camera_object"][v], views["K"], config.factor_depth))
            (cdir / "annotations" / f"{stem}.xml").write_bytes(
                files.annotation_xml_bytes(ids, names, cam["T_camera_object"][v]))
        (cdir / "camera_poses.npy").write_bytes(files.npy_bytes(cam["camera_poses"]))
        (cdir / "cam0_wrt_table.npy").write_bytes(files.npy_bytes(cam["cam0_wrt_table"]))
        (cdir / "camK.npy").write_bytes(files.npy_bytes(np.asarray(views["K"], dtype=np.float64)))
        (tmp / SCENE_RECORD).write_text(json.dumps(record, sort_keys=True, indent=2) + "\n")
        for p in [tmp, *tmp.rglob("*")]:  # mkdtemp makes the folder owner-only; exports are shared read-only
            p.chmod(0o755 if p.is_dir() else 0o644)


def _scene_done(scene_dir: Path, rec: dict[str, Any]) -> bool:
    """True when `scene_dir` (written last, after the scene's labels) holds this very record."""
    p = scene_dir / SCENE_RECORD
    if not p.is_file():
        return False
    have = json.loads(p.read_text())
    return {k: v for k, v in have.items() if k != "views"} == rec


def _export_scene(out: Path, root: Path, dset: SceneDataset, ldset: LabelDataset, sid: int, spec: Any,
                  library: Library, obj_ids: dict[str, int], config: GraspNet1BConfig, first: SceneLabels,
                  rec: dict[str, Any]) -> None:
    """Every file of one scene: object files, collision and scene labels, then the scene folder."""
    names = [o.name for o in spec.objects]
    if len(set(names)) != len(names):
        raise InputError(f"{root}: scene {sid} holds one library object twice; GraspNet's layout names objects "
                         "by id (one instance each): export scenes made with unique_objects = true")
    L = ldset.labels(sid)
    if not np.allclose(L.views, first.views) or len(L.angles) != len(first.angles):
        raise DatasetError(f"{root}: scene {sid} has another candidate grid than the dataset's first scene")
    arrays = _scene_labels(L, root, sid, config)
    ids = [obj_ids[n] for n in names]
    obj_arrays = arrays if config.label_mode == "object" else _scene_labels(
        L, root, sid, dataclasses.replace(config, overlay=None, score="analytic", labels="object"))
    for gid, a, name in zip(ids, obj_arrays, names):
        _object_files(out, gid, a, config.label_mode, config, library, name)
    _write_scene(out, int(rec["graspnet_id"]), dset, sid, spec, library, arrays, ids, config, rec)


def export_graspnet1b(dataset: str | Path, out: str | Path, config: GraspNet1BConfig = GraspNet1BConfig(),
                      progress: bool = False) -> dict[str, Any]:
    """Export the labelled scenes of `dataset` into GraspNet-1Billion directory `out` (created, or added to:
    several datasets, e.g. a train set and test sets, go into one directory). Returns the export record.
    `progress`: a bar of scenes on stderr."""
    from simgrasp.core.progress import stage_bar
    from simgrasp.labels.scene_job import scenes_dataset_hash
    from simgrasp.scenes.spec import SceneSpec

    root, out = Path(dataset), Path(out)
    dset = SceneDataset(root)
    ldset = LabelDataset(root)
    library = Library.load(dset.meta.get("library_root"))
    if dset.meta.get("library_hash") not in (None, library.hash):
        raise DatasetError(f"library {library.root} is not the one {root} was made with; it moved or changed")
    if config.overlay is not None:
        from simgrasp.io.overlays import read_overlay_meta

        read_overlay_meta(root, config.overlay)  # a missing or stale overlay is named before anything is written
    labelled = ldset.scene_ids
    want = labelled if config.scene_ids is None else [int(s) for s in config.scene_ids]
    missing = sorted(set(want) - set(labelled))
    if missing:
        raise InputError(f"{root}: scenes {missing[:5]} have no complete labels; run `simgrasp label {root}` "
                         "or leave them out of --scenes")
    unlabelled = sorted(set(dset.scene_ids) - set(labelled)) if config.scene_ids is None else []
    if unlabelled:
        log.warning("%s: %d accepted scenes without labels are not exported: %s", root, len(unlabelled), unlabelled[:5])
    obj_ids = library_object_ids(library, config.size)
    first = ldset.labels(want[0]) if want else None
    layout = {"library_hash": library.hash, "camera": config.camera, "label_mode": config.label_mode,
              "factor_depth": config.factor_depth,
              "models": {"spacing": config.model_spacing, "sdf_dim": config.sdf_dim}, "size": config.size,
              "grid": None if first is None else {"views": len(first.views), "angles": len(first.angles),
                                                  "depths": [float(d) for d in first.depths]}}
    meta = _read_export_meta(out)
    if meta is not None:
        _check_compatible(meta, layout, out)
    source = scenes_dataset_hash(root)
    specs = {sid: SceneSpec.from_json(dset.scene_json(sid)) for sid in want}
    splits = {sid: _split_of(config, specs[sid].split, sid) for sid in want}
    if config.size == "graspnet":
        _check_graspnet_size(dset, first, specs, splits, obj_ids, root)
    gids = _assign_ids(meta, source, [(sid, splits[sid]) for sid in want], config.first_id, config.size)
    out.mkdir(parents=True, exist_ok=True)
    records = dict((meta or {}).get("scenes", {}))
    doc = None
    if meta is None:  # claim the directory first: a kill before the first scene leaves it resumable
        meta = _write_export_meta(out, None, {}, layout, config, root, source, 0)
        meta["exports"] = []
    bar = stage_bar(len(want), "export", "scene", progress)
    for sid in want:
        name = graspnet1b_scene_name(gids[sid])
        rec = {"source": source, "dataset": str(root.resolve()), "scene_id": int(sid), "graspnet_id": gids[sid],
               "split": splits[sid], "simgrasp_split": specs[sid].split, "overlay": config.overlay,
               "score": config.score, "rgb": config.rgb,
               "objects": {str(obj_ids[o.name]): o.name for o in specs[sid].objects}}
        if _scene_done(out / "scenes" / name, rec):  # a rerun after a kill resumes here
            records[name] = json.loads((out / "scenes" / name / SCENE_RECORD).read_text())
            bar.update(1)
            continue
        _export_scene(out, root, dset, ldset, sid, specs[sid], library, obj_ids, config, first, rec)  # type: ignore[arg-type]  # labels are read for every exported scene (ldset is set)
        records[name] = rec
        # The directory's record after every scene: a killed export leaves a consistent, resumable directory.
        doc = _write_export_meta(out, meta, records, layout, config, root, source, len(want))
        log.info("exported scene %d of %s as %s (%s)", sid, root, name, splits[sid])
        bar.update(1)
    bar.close()
    if config.size == "graspnet" and first is not None:
        _placeholder_labels(out, {"views": len(first.views), "angles": len(first.angles), "depths": first.depths})
    return doc if doc is not None else _write_export_meta(out, meta, records, layout, config, root, source, len(want))


def _write_export_meta(out: Path, meta: dict[str, Any] | None, records: dict[str, Any], layout: dict[str, Any],
                       config: GraspNet1BConfig, root: Path, source: str, n_scenes: int) -> dict[str, Any]:
    """splits.json and simgrasp_export.json of the directory after this export; returns the latter."""
    by_split: dict[str, list[int]] = {}
    for rec in records.values():
        by_split.setdefault(rec["split"], []).append(int(rec["graspnet_id"]))
    split_doc = {s: sorted(v) for s, v in sorted(by_split.items())}
    # how full each of graspnet-baseline's fixed scene blocks is (its loaders open every id of a block)
    blocks = {s: {"scenes": sum(lo <= g < hi for g in split_doc.get(s, [])), "of": hi - lo}
              for s, (lo, hi) in GRASPNET_SPLITS.items()}
    atomic_write_json(out / "splits.json", split_doc)
    objects = dict((meta or {}).get("objects", {}))
    for rec in records.values():
        objects.update(rec["objects"])
    this = {"dataset": str(root.resolve()), "source": source, "config": config.record(), "scenes": n_scenes}
    exports = [e for e in (meta or {}).get("exports", []) if e != this] + [this]  # a rerun is listed once
    doc = artifact_meta(EXPORT_KIND, config.record(), None, source, schema_version=EXPORT_SCHEMA_VERSION,
                        layout=layout, scenes=dict(sorted(records.items())), splits=split_doc, graspnet_blocks=blocks,
                        objects=dict(sorted(objects.items(), key=lambda kv: int(kv[0]))), exports=exports)
    atomic_write_json(out / EXPORT_META, doc)
    return doc
