"""The scenes dataset on disk: layout, shard writer and a reader that needs neither mujoco nor open3d.

Layout (see docs and docs/design.md §5)::

    DATASET/meta.json                   # artifact metadata: schema, config, versions, seed, library hash, counts
    DATASET/meshes/<sha256>.obj         # every mesh the scene MJCFs use, once, named by content
    DATASET/scenes/scene_00000/
        shard.json                      # status ("accepted" | "failed"), seed, attempts, file hashes
        scene.json                      # the settled SceneSpec (plain JSON, incl. its seed)
        scene.xml                       # MJCF; `python -m mujoco.viewer --mjcf=scenes/scene_00000/scene.xml`
        views.npz                       # depth (V,H,W) float32 m, segmentation (V,H,W) int16, K (3,3),
                                        # T_world_camera (V,4,4); depth_noisy when the noise model is on
        clouds.npz                      # points (N,3) float32 world frame, object_id (N,) int16,
                                        # view_offsets (V+1,) int64: view v is points[off[v]:off[v+1]]
        cloud_00.ply ...                # per view: xyz + colour by object + int property object_id

This module owns the shard writer (`write_scene_shard`, `write_failed_shard`; the scenes stage in
`simgrasp.sensing.scene_job` hands it the content) and the readers. A shard is written under a temporary
name and moved into place in one step (`simgrasp.io.atomic.atomic_directory`), so a directory named
`scene_XXXXX` is complete when its files match the sha256 its shard.json records; leftovers of a killed
run carry `.tmp-` in their name and are recovered or removed on resume (`clean_partial_shards`), and a
damaged shard is removed and redone (`remove_damaged_shards`). Readers check every file against
shard.json and name a damaged one with the command that rewrites it. A failed scene (every resampling
attempt rejected) gets a shard with status "failed" and no data, so its reasons are counted and a
resume does not redo it.

Location independence: meta.json names the object library as `library_ref`, "builtin" or a path
relative to the dataset, never an absolute path, so the same commit and config give the same bytes
(and the same hashes downstream) in any checkout. `read_meta` adds the resolved `library_root`.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.core.errors import DamagedFileError, DatasetError, InputError
from simgrasp.core.vocabulary import scene_dir_name, scene_id_of
from simgrasp.io.atomic import (
    atomic_directory,
    atomic_write_json,
    canonical_json,
    is_temporary,
    npz_bytes,
    recover_directories,
    remove_temporaries,
)
from simgrasp.io.hashing import load_npz, read_checked, read_json, sha256_file
from simgrasp.io.meta import SCHEMA_VERSION
from simgrasp.io.paths import inside

DATASET_KIND = "scenes-dataset"
META = "meta.json"
SCENES_DIR = "scenes"
MESHES_DIR = "meshes"
SHARD_FILE = "shard.json"
SCENE_JSON = "scene.json"
SCENE_XML = "scene.xml"
VIEWS_NPZ = "views.npz"
CLOUDS_NPZ = "clouds.npz"
STATUS_ACCEPTED = "accepted"
STATUS_FAILED = "failed"
BUILTIN_LIBRARY = "builtin"
# Relative path from a shard directory to the dataset's mesh folder (scene.xml's meshdir).
MESH_DIR_FROM_SHARD = "../../meshes"


def shard_dir(root: Path, scene_id: int) -> Path:
    return Path(root) / SCENES_DIR / scene_dir_name(scene_id)


def _shard_id(name: str) -> int | None:
    return None if is_temporary(Path(name)) else scene_id_of(name)


def scenes_fix(root: Path) -> str:
    """What rewrites a damaged scene of dataset `root` (for error messages)."""
    return (
        f"rerun the `simgrasp scenes` (or `generate`) command that made {root} with the same options: it "
        "rewrites damaged scenes"
    )


# --- shards: completeness and recovery --------------------------------------------------------------------


def shard_problems(root: Path, scene_id: int, record: dict[str, Any]) -> list[str]:
    """Files of a shard that are missing or differ from its shard.json, and meshes it uses that are
    missing from DATASET/meshes (empty: the shard is intact)."""
    d = shard_dir(root, scene_id)
    bad = []
    for name, digest in sorted(record.get("files", {}).items()):
        p = inside(d, name, str(d / SHARD_FILE), scenes_fix(root))
        if not p.is_file() or sha256_file(p) != digest:
            bad.append(name)
    mdir = Path(root) / MESHES_DIR
    bad += [f"{MESHES_DIR}/{m}" for m in record.get("meshes", [])
            if not inside(mdir, m, str(d / SHARD_FILE), scenes_fix(root)).is_file()]
    return bad


def _shard_record(root: Path, path: Path) -> dict[str, Any]:
    """A shard.json checked for its shape (a DamagedFileError naming it and the rerun command)."""
    rec = read_json(path, fix=scenes_fix(root))
    files = rec.get("files") if isinstance(rec, dict) else None
    meshes = rec.get("meshes", []) if isinstance(rec, dict) else None
    if not isinstance(files, dict) or not all(isinstance(v, str) for v in files.values()) \
            or not isinstance(meshes, list) or rec.get("status") not in (STATUS_ACCEPTED, STATUS_FAILED):
        raise DamagedFileError(f"{path} is damaged (not a shard record: status, files and meshes expected); "
                               f"{scenes_fix(root)}")
    for name in files:
        inside(path.parent, name, str(path), scenes_fix(root))
    for m in meshes:
        inside(Path(root) / MESHES_DIR, m, str(path), scenes_fix(root))
    out: dict[str, Any] = rec
    return out


def complete_shards(root: Path, verify: bool = False, strict: bool = False) -> dict[int, dict[str, Any]]:
    """{scene_id: shard.json} of every complete shard (accepted or failed) under `root`; with `verify`
    only those whose files match the hashes shard.json records. The writer skips a shard whose shard.json
    is missing or unreadable (it redoes it); a reader (`strict`) refuses it with a DamagedFileError."""
    out: dict[int, dict[str, Any]] = {}
    sdir = Path(root) / SCENES_DIR
    if not sdir.is_dir():
        return out
    for p in sorted(sdir.iterdir()):
        i = _shard_id(p.name)
        if i is None:
            continue
        if not (p / SHARD_FILE).is_file():
            if strict and p.is_dir():
                raise DamagedFileError(f"{p / SHARD_FILE} is missing (the shard is incomplete); {scenes_fix(root)}")
            continue
        try:
            rec = _shard_record(Path(root), p / SHARD_FILE)
        except (DamagedFileError, InputError):
            if strict:
                raise
            continue  # unreadable: treated as partial and redone
        if not isinstance(rec, dict) or (verify and shard_problems(root, i, rec)):
            continue
        out[i] = rec
    return out


def _remove_damaged_meshes(root: Path) -> int:
    """Delete mesh files whose content is not the sha256 in their name (a resume rewrites them)."""
    n = 0
    mdir = Path(root) / MESHES_DIR
    if mdir.is_dir():
        for p in mdir.iterdir():
            if p.suffix == ".obj" and not is_temporary(p) and sha256_file(p) != p.stem:
                p.unlink()
                n += 1
    return n


def clean_partial_shards(root: Path) -> int:
    """Recover and remove leftovers of killed writes in DATASET (meta.json's), DATASET/scenes and
    DATASET/meshes (temporaries, shards without shard.json, mesh files whose content is not their name)."""
    sdir = Path(root) / SCENES_DIR
    n = remove_temporaries(root)
    if sdir.is_dir():
        n += sum(1 for p in sdir.iterdir() if is_temporary(p))
        recover_directories(sdir)
        for p in sdir.iterdir():
            if p.is_dir() and _shard_id(p.name) is not None and not (p / SHARD_FILE).is_file():
                shutil.rmtree(p, ignore_errors=True)
                n += 1
    mdir = Path(root) / MESHES_DIR
    if mdir.is_dir():
        n += sum(1 for p in mdir.iterdir() if is_temporary(p))
        recover_directories(mdir)
    return n + _remove_damaged_meshes(root)


def remove_damaged_shards(root: Path) -> dict[int, list[str]]:
    """Remove every shard whose files differ from its shard.json (a resume redoes it, byte-identical);
    returns {scene_id: damaged files}."""
    out: dict[int, list[str]] = {}
    for i, rec in complete_shards(root).items():
        bad = shard_problems(root, i, rec)
        if bad:
            shutil.rmtree(shard_dir(root, i))
            out[i] = bad
    return out


# --- the shard writer ------------------------------------------------------------------------------


@contextmanager
def shard_writer(root: Path, scene_id: int, record: dict[str, Any]) -> Iterator[Path]:
    """Yield a temporary shard directory to fill; on success write shard.json (with the hashes of the
    files written) and move the directory into place atomically."""
    final = shard_dir(root, scene_id)
    with atomic_directory(final) as tmp:
        yield tmp
        files = {p.name: sha256_file(p) for p in sorted(tmp.iterdir()) if p.is_file()}
        doc = {"scene_id": int(scene_id), "schema_version": SCHEMA_VERSION, **record, "files": files}
        (tmp / SHARD_FILE).write_text(canonical_json(doc))
        # mkdtemp / mkstemp create owner-only entries; a dataset is meant to be shared read-only.
        tmp.chmod(0o755)
        for p in tmp.iterdir():
            p.chmod(0o644)


def write_failed_shard(root: Path, scene_id: int, record: dict[str, Any]) -> Path:
    """The shard of a scene whose every attempt was rejected: shard.json only (status "failed")."""
    with shard_writer(root, scene_id, {**record, "status": STATUS_FAILED}):
        pass
    return shard_dir(root, scene_id)


def cloud_arrays(clouds: Sequence[tuple[np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
    """clouds.npz arrays of per-view (points (N,3) float32, object ids (N,) int16) clouds."""
    off = np.cumsum([0] + [len(p) for p, _ in clouds]).astype(np.int64)
    pts = (
        np.concatenate([p for p, _ in clouds]).astype(np.float32) if clouds else np.zeros((0, 3), np.float32)
    )
    ids = np.concatenate([i for _, i in clouds]).astype(np.int16) if clouds else np.zeros(0, np.int16)
    return {"points": pts, "object_id": ids, "view_offsets": off}


def write_scene_shard(
    root: Path,
    scene_id: int,
    record: dict[str, Any],
    *,
    scene: dict[str, Any],
    scene_xml: Callable[[Path], str],
    views: dict[str, np.ndarray],
    clouds: Sequence[tuple[np.ndarray, np.ndarray]] | None = None,
    meshes: Sequence[str] = (),
    extra: Callable[[Path], None] | None = None,
) -> Path:
    """Write the shard of an accepted scene in one atomic step; returns its directory.

    scene: scene.json (a SceneSpec as JSON). scene_xml(directory): the MJCF text for a file in
    `directory` (the temporary twin of the shard, at the same depth, so `MESH_DIR_FROM_SHARD` resolves).
    views: views.npz arrays. clouds: per-view clouds for clouds.npz (None: not written). meshes: the
    DATASET/meshes files the MJCF uses (recorded, so a missing one makes the shard incomplete).
    extra(directory): writes further files (per-view PLY) that shard.json then hashes too.
    """
    rec = {**record, "status": STATUS_ACCEPTED, "meshes": sorted(meshes)}
    with shard_writer(root, scene_id, rec) as tmp:
        (tmp / SCENE_JSON).write_text(canonical_json(scene))
        (tmp / SCENE_XML).write_text(scene_xml(tmp))
        (tmp / VIEWS_NPZ).write_bytes(npz_bytes(views))
        if clouds is not None:
            (tmp / CLOUDS_NPZ).write_bytes(npz_bytes(cloud_arrays(clouds)))
        if extra is not None:
            extra(tmp)
    return shard_dir(root, scene_id)


# --- meta.json and the library reference ------------------------------------------------------------------


def library_ref(library_root: Path, dataset_root: Path, builtin: bool) -> str:
    """How meta.json names a library: "builtin", or its path relative to the dataset (posix)."""
    if builtin:
        return BUILTIN_LIBRARY
    rel = os.path.relpath(os.path.abspath(library_root), os.path.abspath(dataset_root))
    return Path(rel).as_posix()


def content_meta(meta: dict[str, Any]) -> dict[str, Any]:
    """meta.json without where the library lies (`library_ref`, `library_root`, `config.library`): what
    dataset hashes cover. `library_hash` names the library, so a dataset copied or moved away from its
    custom library keeps its hash."""
    out = {k: v for k, v in meta.items() if k not in ("library_ref", "library_root")}
    if isinstance(out.get("config"), dict):
        out["config"] = {k: v for k, v in out["config"].items() if k != "library"}
    return out


def resolve_library_ref(meta: dict[str, Any], root: Path) -> str | None:
    """The library directory a dataset names (None: the built-in library)."""
    ref = meta.get("library_ref")
    if ref is None:
        return meta.get("library_root")  # datasets written before library_ref: an absolute path
    if ref == BUILTIN_LIBRARY:
        return None
    return os.path.normpath(os.path.join(os.path.abspath(root), ref))


def write_meta(root: Path, meta: dict[str, Any]) -> None:
    atomic_write_json(Path(root) / META, meta)


def read_meta(root: Path, resolve: bool = True) -> dict[str, Any]:
    """meta.json of a scenes dataset, checked for kind and schema; `resolve` adds "library_root" (the
    library's directory, None for the built-in one) from its location-free `library_ref`."""
    root = Path(root)
    if not root.exists():
        raise DatasetError(
            f"{root} does not exist; check the path, or create a dataset there with "
            "`simgrasp scenes --out` or `simgrasp generate --out`"
        )
    if not root.is_dir():
        raise DatasetError(f"{root} is a file, not a dataset folder")
    p = root / META
    if not p.is_file():
        raise DatasetError(f"{root} is not a scenes dataset (no {META}); create one with `simgrasp scenes`")
    meta = read_json(p, fix=scenes_fix(root))
    if not isinstance(meta, dict) or meta.get("kind") != DATASET_KIND:
        kind = meta.get("kind") if isinstance(meta, dict) else type(meta).__name__
        raise DatasetError(f"{p}: kind {kind!r} is not {DATASET_KIND!r}")
    if meta.get("schema_version") != SCHEMA_VERSION:
        raise DatasetError(
            f"{p}: schema version {meta.get('schema_version')} but this simgrasp reads {SCHEMA_VERSION}; "
            "regenerate the dataset with this version"
        )
    if resolve and "library_ref" in meta:
        meta = {**meta, "library_root": resolve_library_ref(meta, root)}
    return meta


def _checked_json(root: Path, p: Path, digest: str | None) -> dict[str, Any]:
    import json

    if digest is None:
        raise DamagedFileError(f"{p.parent / SHARD_FILE} records no sha256 of {p.name}; {scenes_fix(root)}")
    data = read_checked(p, digest, scenes_fix(root), manifest=str(p.parent / SHARD_FILE))
    try:
        doc = json.loads(data)
    except (ValueError, RecursionError) as exc:
        raise DamagedFileError(f"{p} is damaged (not valid JSON: {exc}); {scenes_fix(root)}") from None
    if not isinstance(doc, dict):
        raise DamagedFileError(f"{p} is damaged (not a JSON object); {scenes_fix(root)}")
    return doc


def read_scene_json(root: Path, scene_id: int) -> dict[str, Any]:
    """scene.json of one accepted scene, checked against the sha256 its shard.json records (for a worker
    that handles one scene without opening the whole dataset)."""
    d = shard_dir(root, scene_id)
    rec = _shard_record(Path(root), d / SHARD_FILE)
    if rec.get("status") != STATUS_ACCEPTED:
        raise DatasetError(f"{d}: scene {scene_id} is not an accepted scene")
    return _checked_json(Path(root), d / SCENE_JSON, rec["files"].get(SCENE_JSON))


class SceneDataset:
    """Read-only view of a scenes dataset (numpy and json only: safe on the training side).

    Every file read is checked against the sha256 its shard.json records; a damaged one is a
    DamagedFileError naming it and the command that rewrites it.
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.meta = read_meta(self.root)
        self.shards = complete_shards(self.root, strict=True)

    @property
    def scene_ids(self) -> list[int]:
        """Ids of the accepted scenes, ascending."""
        return sorted(i for i, s in self.shards.items() if s.get("status") == STATUS_ACCEPTED)

    @property
    def failed_ids(self) -> list[int]:
        return sorted(i for i, s in self.shards.items() if s.get("status") == STATUS_FAILED)

    @property
    def library_root(self) -> str | None:
        """The library this dataset was made with (None: the built-in one)."""
        return self.meta.get("library_root")

    def __len__(self) -> int:
        return len(self.scene_ids)

    def _shard(self, scene_id: int) -> Path:
        rec = self.shards.get(int(scene_id))
        if rec is None or rec.get("status") != STATUS_ACCEPTED:
            have = self.scene_ids
            raise DatasetError(
                f"{self.root}: scene {scene_id} is not an accepted scene of this dataset "
                f"(accepted: {have[:5]}{'...' if len(have) > 5 else ''}, {len(have)} in all)"
            )
        return shard_dir(self.root, scene_id)

    def _file(self, scene_id: int, name: str) -> tuple[Path, str | None]:
        d = self._shard(scene_id)
        return d / name, self.shards[int(scene_id)].get("files", {}).get(name)

    def _npz(self, scene_id: int, name: str, keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        p, digest = self._file(scene_id, name)
        return load_npz(p, digest, scenes_fix(self.root), keys=keys, manifest=f"{p.parent / SHARD_FILE}")

    def scene_json(self, scene_id: int) -> dict[str, Any]:
        """scene.json (a SceneSpec as JSON; `simgrasp.scenes.spec.SceneSpec.from_json` reads it)."""
        p, digest = self._file(scene_id, SCENE_JSON)
        return _checked_json(self.root, p, digest)

    def views(self, scene_id: int, keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """views.npz arrays: depth, segmentation, K, T_world_camera (and depth_noisy if written); only
        `keys` when given (the others are not decompressed)."""
        return self._npz(scene_id, VIEWS_NPZ, keys)

    def camera_poses(self, scene_id: int) -> np.ndarray:
        """(V, 4, 4) T_world_camera of a scene (the depth images are not decompressed)."""
        return self.views(scene_id, keys=("T_world_camera",))["T_world_camera"]

    def cloud(self, scene_id: int, view: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(points (N,3) float32 world frame, object ids (N,) int16) of one view, or of all views fused."""
        p, _ = self._file(scene_id, CLOUDS_NPZ)
        if CLOUDS_NPZ not in self.shards[int(scene_id)].get("files", {CLOUDS_NPZ: None}):
            raise DatasetError(f"{p} missing: this dataset was written with point_clouds = false")
        z = self._npz(scene_id, CLOUDS_NPZ, ("points", "object_id", "view_offsets"))
        pts, ids, off = z["points"], z["object_id"], z["view_offsets"]
        if view is None:
            return pts, ids
        if not 0 <= view < len(off) - 1:
            raise DatasetError(f"scene {scene_id}: view {view} out of range (0..{len(off) - 2})")
        return pts[off[view] : off[view + 1]], ids[off[view] : off[view + 1]]

    def verify(self, scene_id: int) -> list[str]:
        """Files of a shard whose content differs from shard.json (empty: intact)."""
        return shard_problems(self.root, scene_id, self.shards[int(scene_id)])
