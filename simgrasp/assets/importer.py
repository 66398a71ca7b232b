"""Import of users' meshes into an object library (`simgrasp assets import`): the run.

This module owns one import run: it finds the inputs (`sources.discover`), gives every source its
object name up front (so names do not depend on which worker finishes first), makes each object in
a worker (`prepare.prepare_source`: units, size, convex pieces, repair; then `objects.write_object`:
recentring, mass, hulls through CoACD with a time limit and fallback), and writes what the workers
return (each object's files as bytes) with the atomic writers into the library, then the manifest.
The other modules: `sources` (finding and naming), `meshio` (reading files), `urdf`, `repair`,
`prepare` (the unit rule), `decompose` (CoACD), `import_config` (`ImportConfig`).

Every input ends as imported or rejected with a one-line reason; a bad file never stops the batch.
Workers: `workers` processes or Ray tasks (`simgrasp.runtime.parallel.parallel_map`); the workers only
read the inputs and return bytes, so the library needs no shared filesystem, and the bytes written do
not depend on the backend or the worker count.

Resume: every finished object is installed whole (its folder, with `object.json`, appears in one
rename) the moment it arrives, so a killed run loses only the objects in flight; a rerun adopts the
installed objects the manifest does not list yet, and skips every source whose file, settings and
name are unchanged since it was imported ("unchanged").
"""

from __future__ import annotations

import json
import logging
import shutil
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.assets.import_config import REPAIR_MODES, ImportConfig
from simgrasp.assets.library import MANIFEST, Library, ObjectRecord, write_manifest
from simgrasp.assets.names import sanitize
from simgrasp.assets.objects import write_object
from simgrasp.assets.prepare import detect_scale, prepare_source
from simgrasp.assets.sources import Source, discover, object_name
from simgrasp.assets.urdf import resolve_urdf_filename, urdf_object_name
from simgrasp.core.errors import DatasetError, InputError, MeshError
from simgrasp.core.progress import stage_bar
from simgrasp.io.atomic import (
    TMP_MARK,
    atomic_write_bytes,
    canonical_json,
    crash_point,
    recover_library,
    remove_temporaries,
    replace_directory,
)
from simgrasp.io.hashing import sha256_file, sha256_json
from simgrasp.io.meta import package_versions
from simgrasp.io.paths import inside
from simgrasp.runtime.parallel import check_backend, parallel_map

log = logging.getLogger(__name__)

OBJECT_RECORD = "object.json"  # in each imported object's folder: its record (what a resumed run adopts)
# Back-compatible names (tests and users imported them from here).
_resolve_urdf_filename = resolve_urdf_filename
__all__ = ["ImportConfig", "ImportItem", "ImportReport", "detect_scale", "discover", "import_meshes", "object_name"]


@dataclass
class ImportItem:
    """The outcome of one input (a mesh file, a URDF, or a path that yielded nothing)."""

    path: Path
    ok: bool
    message: str  # one line: what was made, or why the input was rejected
    name: str | None = None  # the library object created, if any
    record: ObjectRecord | None = None
    seconds: float = 0.0
    # Seconds per stage: load, repair, write (includes coacd), coacd (0 when cached or convex); cpu: CPU
    # seconds of the item (worker and CoACD child processes).
    timings: dict[str, float] = field(default_factory=dict)
    unchanged: bool = False  # skipped: imported before from the same file with the same settings


@dataclass
class ImportReport:
    """All items of one `import_meshes` run, in input order."""

    items: list[ImportItem]
    library: Path

    @property
    def n_imported(self) -> int:
        return sum(1 for i in self.items if i.ok)

    @property
    def n_rejected(self) -> int:
        return sum(1 for i in self.items if not i.ok)


@dataclass(frozen=True)
class _Task:
    """One source and the object name it was given."""

    src: Source
    name: str
    source_key: str


def settings_hash(cfg: ImportConfig) -> str:
    """Hash of the settings that shape an object (not the cache folder or the progress bar)."""
    d = cfg.record()
    for k in ("cache_dir", "progress"):
        d.pop(k, None)
    return sha256_json(d)


def _check_config(cfg: ImportConfig) -> None:
    if cfg.max_hulls == 0 or cfg.max_hulls < -1:
        raise InputError(f"max_hulls {cfg.max_hulls}: use a positive hull budget (or -1 for unlimited)")
    if isinstance(cfg.scale, str) and cfg.scale != "auto":
        raise InputError(f"scale {cfg.scale!r}: pass 'auto' or metres per file unit (0.001 for mm)")
    scale = cfg.metres_per_unit
    if scale is not None and not (np.isfinite(scale) and scale > 0):
        raise InputError(f"scale {scale}: pass a positive number of metres per file unit (0.001 for mm)")
    if not cfg.density > 0:
        raise InputError(f"density {cfg.density}: use a positive density in kg/m^3")
    if cfg.repair not in REPAIR_MODES:
        raise InputError(f"repair {cfg.repair!r}: choose one of {', '.join(REPAIR_MODES)}")
    if not cfg.time_limit >= 0:
        raise InputError(f"time limit {cfg.time_limit}: give a positive number of seconds (0: none)")


# --- the library before the run ------------------------------------------------------------------


def _adopt_orphans(out: Path, objects: dict[str, ObjectRecord]) -> int:
    """Add objects a killed run installed (folder with object.json) but did not list; returns how many."""
    n = 0
    for rec_path in sorted(out.glob(f"*/{OBJECT_RECORD}")):
        name = rec_path.parent.name
        if name in objects or TMP_MARK in name:
            continue
        try:
            rec = ObjectRecord.from_json(json.loads(rec_path.read_text()))
        except (ValueError, KeyError, TypeError):
            continue
        if rec.name == name and all(inside(out, r, str(rec_path)).is_file() for r in rec.files()):
            objects[name] = rec
            n += 1
    return n


def _load_existing(out: Path) -> tuple[dict[str, ObjectRecord], dict[str, Any]]:
    objects: dict[str, ObjectRecord] = {}
    meta: dict[str, Any] = {}
    if (out / MANIFEST).is_file():
        try:
            lib = Library.load(out)
        except (DatasetError, ValueError, KeyError, TypeError) as exc:
            raise InputError(f"--out {out} holds a {MANIFEST} simgrasp cannot extend ({exc}); "
                             "choose another --out") from exc
        missing = [rel for o in lib.objects for rel in (o.visual_mesh, o.collision_mesh, *o.hulls)
                   if not lib.path(rel, check=False).is_file()]
        if missing:
            raise InputError(f"library {out} is incomplete ({len(missing)} files missing, e.g. {missing[0]}); "
                             "rebuild it or choose another --out")
        objects = {o.name: o for o in lib.objects}
        meta = {k: v for k, v in lib.meta.items() if k not in ("kind", "schema_version")}
    n = _adopt_orphans(out, objects)
    if n:
        log.info("%s: adopted %d object(s) installed by an interrupted import", out, n)
    return objects, meta


def _base_name(src: Source) -> str:
    if src.base_name:
        return src.base_name
    try:
        return urdf_object_name(src.path)
    except MeshError:  # unparsable: rejected when imported, under its file's name
        return sanitize(src.path.stem)


def _plan(sources: list[Source], existing: dict[str, ObjectRecord]) -> list[_Task | Source]:
    """A task (with its final name) per importable source; rejected sources stay as they are."""
    by_source = {o.source: o for o in existing.values() if o.source}
    taken = set(existing)
    planned: list[_Task | Source] = []
    for src in sources:
        if src.kind == "reject":
            planned.append(src)
            continue
        key = str(src.path.resolve())
        previous = by_source.get(key)
        if previous is not None:
            name = previous.name  # re-import of the same file replaces its object
            by_source.pop(key)
        else:
            base = _base_name(src)
            name, k = base, 2
            while name in taken:
                name, k = f"{base}_{k}", k + 1
        taken.add(name)
        planned.append(_Task(src, name, key))
    return planned


def _unchanged(task: _Task, existing: dict[str, ObjectRecord], shash: str) -> ObjectRecord | None:
    rec = existing.get(task.name)
    if rec is None or rec.source != task.source_key or rec.extra.get("settings_sha256") != shash:
        return None
    try:
        same = rec.extra.get("source_sha256") == sha256_file(task.src.path)
    except OSError:
        return None
    return rec if same else None


# --- one object (runs in a worker) -----------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def _init_worker(cfg: ImportConfig) -> None:
    _WORKER["cfg"] = cfg


def _make_object(task: _Task) -> tuple[ImportItem, dict[str, bytes]]:
    """Make one object in a private folder; returns its item and files (relative path -> bytes)."""
    cfg: ImportConfig = _WORKER["cfg"]
    t0, c0 = time.perf_counter(), time.process_time()
    timings: dict[str, float] = {}
    src = task.src
    try:
        prep = prepare_source(src, cfg, timings)
        t1 = time.perf_counter()
        stats: dict[str, float] = {}
        extra: dict[str, Any] = {"source_sha256": sha256_file(src.path), "settings_sha256": settings_hash(cfg),
                                 "repairs": prep.notes}
        if src.alternatives:
            extra["alternatives"] = [str(p) for p in src.alternatives]
        with tempfile.TemporaryDirectory(prefix="simgrasp-import-") as tmp:
            record = write_object(Path(tmp), task.name, family="imported", split=cfg.split, params=prep.params, seed=0,
                                  collision=prep.collision, density_kg_m3=cfg.density, friction=cfg.friction,
                                  visual=prep.visual, decomposition=cfg.decomposition, cache_dir=cfg.cache_dir,
                                  source=task.source_key, extra=extra, stats=stats, pieces=prep.pieces,
                                  time_limit_s=cfg.time_limit_s, report_hulls=True)
            folder = Path(tmp) / task.name
            (folder / OBJECT_RECORD).write_text(canonical_json(record.to_json()))
            files = {p.relative_to(tmp).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}
        timings["write"] = time.perf_counter() - t1
        timings["coacd"] = float(stats.get("coacd_s", 0.0))
        # CPU of this worker and of its CoACD child processes: what the item costs on a free core.
        timings["cpu"] = time.process_time() - c0 + float(stats.get("coacd_child_cpu_s", 0.0))
    except Exception as exc:
        text = " ".join(str(exc).split())
        if not isinstance(exc, (MeshError, InputError)):
            text = f"unexpected error ({type(exc).__name__}: {text}); please report it with this file"
        log.debug("rejected %s", src.path, exc_info=True)
        return ImportItem(src.path, False, text, seconds=time.perf_counter() - t0, timings=timings), {}
    msg = _message(task, record, prep.params, prep.notes, stats, timings)
    return ImportItem(src.path, True, msg, name=task.name, record=record, seconds=time.perf_counter() - t0,
                      timings=timings), files


def _message(task: _Task, record: ObjectRecord, params: dict[str, Any], notes: list[str], stats: dict[str, float],
             timings: dict[str, float]) -> str:
    ext = record.extents_m
    msg = (f"-> {task.name}: {params['units']} x{params['scale']:g}, {100 * ext[0]:.1f} x {100 * ext[1]:.1f} x "
           f"{100 * ext[2]:.1f} cm, {1000 * record.mass_kg:.1f} g, {record.n_hulls} hulls")
    hulls = record.extra.get("hulls", {})
    if hulls.get("used") in ("coacd-coarse", "convex-hull"):
        msg += f" ({hulls['used']} after a CoACD time-out)"
    if stats.get("cache_misses"):
        msg += f" (CoACD {timings['coacd']:.1f} s)"
    elif stats.get("cache_hits"):
        msg += " (CoACD cached)"
    if notes:
        msg += "; " + "; ".join(notes)
    src = task.src
    if src.alternatives:
        base = src.path.parent.parent
        shown = [p.relative_to(base).as_posix() if p.is_relative_to(base) else p.name for p in src.alternatives]
        msg += f"; {len(shown)} alternative file(s) of the same object not imported: " + ", ".join(shown)
    return msg


# --- the run -----------------------------------------------------------------------------------------


def _install(out: Path, staging: Path, name: str, files: dict[str, bytes]) -> None:
    """Write one object's files with the atomic writers and move its folder into place in one step; an
    older folder stays as NAME.tmp-old until the manifest names the new one (`recover_library`)."""
    for rel, data in files.items():
        atomic_write_bytes(staging / rel, data)
    replace_directory(staging / name, out / name, keep_backup=True)
    crash_point("import:installed")


def import_meshes(paths: Sequence[Path], out: Path, config: ImportConfig = ImportConfig(),  # noqa: B008 - frozen
                  *, workers: int | None = 1, backend: str = "process", address: str | None = None) -> ImportReport:
    """Import mesh files, URDFs and folder trees into the library at `out` (created, extended or resumed).

    Each input ends as one item, imported or rejected with a one-line reason; no bad file stops the
    batch. Re-importing a file replaces the object made from it earlier (or keeps it, "unchanged", when
    file and settings are the same). The manifest is rewritten at the end with every object (old and
    new) and the run's config, versions and rejections. `workers` / `backend` / `address`: see
    `simgrasp.runtime.parallel.parallel_map`.
    """
    out = Path(out)
    _check_config(config)
    check_backend(backend, workers, address)
    out.mkdir(parents=True, exist_ok=True)
    recover_library(out)  # a killed import: the versions its manifest names are put back
    existing, meta = _load_existing(out)
    sources = discover([Path(p) for p in paths], exclude=[out / n for n in existing] + [out / MANIFEST])
    planned = _plan(sources, existing)
    shash = settings_hash(config)
    results: dict[int, ImportItem] = {}
    todo: list[tuple[int, _Task]] = []
    for k, entry in enumerate(planned):
        if isinstance(entry, Source):
            results[k] = ImportItem(entry.path, False, entry.reason)
        elif (rec := _unchanged(entry, existing, shash)) is not None:
            results[k] = ImportItem(entry.src.path, True, f"-> {rec.name}: unchanged since its import (kept)",
                                    name=rec.name, record=rec, unchanged=True)
        else:
            todo.append((k, entry))
    new_records = _run(out, todo, config, results, existing, workers, backend, address)
    objects = {**existing, **new_records}
    items = [results[k] for k in range(len(planned))]
    meta["last_import"] = {
        "config": config.record(),
        "versions": package_versions(),
        "inputs": [str(Path(p)) for p in paths],
        "n_imported": sum(i.ok for i in items),
        "n_rejected": sum(not i.ok for i in items),
        "rejected": [{"path": str(i.path), "reason": i.message} for i in items if not i.ok],
    }
    write_manifest(out, list(objects.values()), **meta)
    remove_temporaries(out)  # the manifest names the new versions: drop the old ones
    return ImportReport(items=items, library=out)


def _run(out: Path, todo: list[tuple[int, _Task]], config: ImportConfig, results: dict[int, ImportItem],
         existing: dict[str, ObjectRecord], workers: int | None, backend: str,
         address: str | None) -> dict[str, ObjectRecord]:
    """Make the objects of `todo` in workers and install each as it arrives; returns the new records."""
    
    index = {task.name: (k, task) for k, task in todo}
    new_records: dict[str, ObjectRecord] = {}
    staging = Path(tempfile.mkdtemp(prefix="import" + TMP_MARK, dir=out))
    bar = stage_bar(len(results) + len(todo), "import", "file", config.progress, initial=len(results))
    try:
        n = workers if len(todo) > 1 or backend == "ray" else 1
        for name, item, files in parallel_map(_make_object_by_name, [t.name for _, t in todo], workers=n,
                                        backend=backend, address=address, initializer=_init_worker_tasks,
                                        initargs=(config, {t.name: t for _, t in todo})):
            k, task = index[name]
            if item.ok and item.record is not None:
                _install(out, staging, task.name, files)
                new_records[task.name] = item.record
            elif task.name in existing:
                item.message += f" (object {task.name} imported earlier from this file is kept)"
            results[k] = item
            bar.set_postfix_str(task.src.path.name, refresh=False)
            bar.update(1)
    finally:
        bar.close()
        shutil.rmtree(staging, ignore_errors=True)
    return new_records


def _init_worker_tasks(cfg: ImportConfig, tasks: dict[str, _Task]) -> None:
    _init_worker(cfg)
    _WORKER["tasks"] = tasks


def _make_object_by_name(name: str) -> tuple[str, ImportItem, dict[str, bytes]]:
    """Worker entry point: the item is sent by name (the tasks travel once, with the initializer)."""
    return (name, *_make_object(_WORKER["tasks"][name]))
