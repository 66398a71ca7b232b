"""Convex decomposition of non-convex meshes with CoACD, cached by content hash, with a time limit.

MuJoCo collides convex hulls only, so a non-convex object is split into convex pieces. The cache key
is the hash of the input mesh's vertices and faces plus the decomposition settings, so a second
decomposition (or import) of the same mesh is instant. CoACD is deterministic for a fixed seed.

`decompose_with_fallback` is the importer's path: CoACD with the chosen settings, run in a child
process so that a time limit (CPU seconds of that process) can stop it (and a crash of CoACD's C++ on a
bad mesh is one file's
fallback, not a dead worker); past the limit, coarser settings under the same limit; past that, the
mesh's single convex hull. Which rung produced the hulls is returned for the manifest. A time-out is
remembered in the cache (per mesh, settings and limit), so a rerun goes straight to the next rung.
A time limit makes the result depend on the machine's speed: the manifest says which rung was used,
and `time_limit_s=None` (`--time-limit 0`) gives results that depend on the settings alone.
"""

from __future__ import annotations

import hashlib
import io
import multiprocessing as mp
import os
import time
import zipfile
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from simgrasp.io.atomic import atomic_write_bytes, atomic_write_text
from simgrasp.runtime.process import single_threaded_worker

# Fields added after caches were first written enter the key only when set away from their default
# (the default is what CoACD used before), so existing caches stay valid.
_KEY_FIELDS_V1 = ("threshold", "max_hulls", "resolution", "preprocess_resolution", "max_hull_vertices", "seed")


@dataclass(frozen=True)
class DecompositionConfig:
    """CoACD settings (see coacd.run_coacd); `max_hulls` is the hull budget (-1 = unlimited)."""

    threshold: float = 0.05  # concavity tolerance; lower = finer and more hulls
    max_hulls: int = 16
    resolution: int = 2000  # surface samples for the concavity metric
    preprocess_resolution: int = 50  # voxel resolution of CoACD's manifold preprocessing
    max_hull_vertices: int = 64
    seed: int = 0
    mcts_iterations: int = 150  # CoACD's cutting-plane search: iterations, depth and nodes per level
    mcts_max_depth: int = 3
    mcts_nodes: int = 20

    def coarse(self) -> DecompositionConfig:
        """The fallback after a time-out: twice the tolerance, a third of the search, half the samples."""
        return replace(self, threshold=min(1.0, 2 * self.threshold), mcts_iterations=max(10, self.mcts_iterations // 3),
                       mcts_max_depth=min(self.mcts_max_depth, 2), resolution=max(500, self.resolution // 2))


def default_cache_dir() -> Path:
    env = os.environ.get("SIMGRASP_CACHE")
    base = Path(env) if env else Path.home() / ".cache" / "simgrasp"
    return base / "coacd"


def mesh_key(mesh: trimesh.Trimesh, config: DecompositionConfig) -> str:
    """Content hash of a mesh (float64 vertices, int64 faces) and the decomposition settings."""
    defaults = DecompositionConfig()
    settings = {f.name: getattr(config, f.name) for f in fields(config)
                if f.name in _KEY_FIELDS_V1 or getattr(config, f.name) != getattr(defaults, f.name)}
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    h.update(repr(sorted(settings.items())).encode())
    return h.hexdigest()


def _coacd_parts(vertices: np.ndarray, faces: np.ndarray,
                 config: DecompositionConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)),
        threshold=config.threshold,
        max_convex_hull=config.max_hulls,
        resolution=config.resolution,
        preprocess_resolution=config.preprocess_resolution,
        max_ch_vertex=config.max_hull_vertices,
        mcts_iterations=config.mcts_iterations,
        mcts_max_depth=config.mcts_max_depth,
        mcts_nodes=config.mcts_nodes,
        seed=config.seed,
    )
    return [(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in parts]


def _child(conn: Any, vertices: np.ndarray, faces: np.ndarray, config: DecompositionConfig) -> None:
    """Child-process entry point: CoACD's parts down the pipe (or the error's text)."""
    single_threaded_worker()
    try:
        parts = _coacd_parts(vertices, faces, config)
        conn.send(("ok", (parts, time.process_time())))
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which falls back
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


class DecompositionTimeout(Exception):
    """CoACD did not finish within the time limit (or died): the caller falls back."""


def _cpu_seconds(pid: int) -> float | None:
    """CPU seconds (user + system) a live process has used, from /proc (None where there is none)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def _coacd_limited(mesh: trimesh.Trimesh, config: DecompositionConfig, limit_s: float,
                   stats: dict[str, float] | None) -> list[tuple[np.ndarray, np.ndarray]]:
    """CoACD in a child process, stopped once it has used `limit_s` CPU seconds (wall seconds where the
    CPU time cannot be read; at most 10 x `limit_s` wall seconds in any case, against a starved machine).
    A CPU-time limit gives the same rung on a loaded machine as on a quiet one. The child's CPU seconds
    go to `stats["coacd_child_cpu_s"]`."""
    ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
    recv, send = ctx.Pipe(duplex=False)
    # mp.get_context() returns a concrete context with Process
    proc = ctx.Process(  # type: ignore[attr-defined]
        target=_child, args=(send, np.asarray(mesh.vertices), np.asarray(mesh.faces), config), daemon=True)
    t0 = time.monotonic()
    proc.start()
    send.close()
    used = 0.0
    try:
        while not recv.poll(0.2):
            cpu = _cpu_seconds(proc.pid) if proc.pid is not None else None
            used = cpu if cpu is not None else time.monotonic() - t0
            if used >= limit_s or time.monotonic() - t0 >= 10 * limit_s:
                raise DecompositionTimeout(f"CoACD still running after {limit_s:g} s")
        status, payload = recv.recv()
    except EOFError:
        raise DecompositionTimeout(f"CoACD died (exit code {proc.exitcode})") from None
    except DecompositionTimeout:
        if stats is not None:
            stats["coacd_child_cpu_s"] = stats.get("coacd_child_cpu_s", 0.0) + used
        raise
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join()
        recv.close()
    if status != "ok":
        raise DecompositionTimeout(f"CoACD failed ({payload})")
    parts, cpu = payload
    if stats is not None:
        stats["coacd_child_cpu_s"] = stats.get("coacd_child_cpu_s", 0.0) + cpu
    return parts


def _hulls_of(parts: list[tuple[np.ndarray, np.ndarray]]) -> list[trimesh.Trimesh]:
    # Re-hull each piece so every stored part is exactly convex and consistently oriented.
    hulls = [trimesh.Trimesh(v, f).convex_hull for v, f in parts]
    # Stable order (by centroid) so outputs do not depend on CoACD's internal ordering.
    hulls.sort(key=lambda m: tuple(np.round(m.vertices.mean(axis=0), 9)))
    return hulls


def _save(cpath: Path, hulls: list[trimesh.Trimesh]) -> None:
    arrays: dict[str, np.ndarray] = {"n": np.array(len(hulls))}
    for i, h in enumerate(hulls):
        arrays[f"v{i}"] = np.asarray(h.vertices, dtype=np.float64)
        arrays[f"f{i}"] = np.asarray(h.faces, dtype=np.int64)
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]  # numpy's stub matches a **dict of arrays against savez's allow_pickle
    atomic_write_bytes(cpath, buf.getvalue())


def convex_decomposition(
    mesh: trimesh.Trimesh,
    config: DecompositionConfig = DecompositionConfig(),
    cache_dir: Path | None = None,
    stats: dict[str, float] | None = None,
    time_limit_s: float | None = None,
) -> list[trimesh.Trimesh]:
    """Convex pieces of `mesh` (CoACD), read from the cache when this mesh and config were seen before.

    `stats`, if given, accumulates `coacd_s` (seconds spent in CoACD, 0 on a cache hit) and counts
    `cache_hits` / `cache_misses`, so builders can report the decomposition's share of their time.
    `time_limit_s`: run CoACD in a child process and raise DecompositionTimeout past the limit (or if it
    dies); None runs it in this process, unlimited.
    """
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    key = mesh_key(mesh, config)
    cpath = cache_dir / f"{key}.npz"
    if stats is not None:
        for k in ("coacd_s", "cache_hits", "cache_misses"):
            stats.setdefault(k, 0.0)
    if cpath.is_file():
        try:
            with np.load(cpath, allow_pickle=False) as data:
                n = int(data["n"])
                parts = [trimesh.Trimesh(data[f"v{i}"], data[f"f{i}"], process=False) for i in range(n)]
            if stats is not None:
                stats["cache_hits"] += 1
            return parts
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            pass  # a truncated or foreign cache file is recomputed and replaced, never trusted
    marker = cache_dir / f"{key}.timeout-{time_limit_s:g}s" if time_limit_s is not None else None
    if marker is not None and marker.is_file():
        raise DecompositionTimeout(f"CoACD timed out after {time_limit_s:g} s before (cached)")
    t0 = time.perf_counter()
    try:
        if time_limit_s is None:
            parts = _coacd_parts(np.asarray(mesh.vertices), np.asarray(mesh.faces), config)  # type: ignore[assignment]  # parts are (vertices, faces) pairs until _hulls_of makes meshes
        else:
            parts = _coacd_limited(mesh, config, time_limit_s, stats)  # type: ignore[assignment]  # parts are (vertices, faces) pairs until _hulls_of makes meshes
    except DecompositionTimeout as exc:
        if marker is not None and "still running" in str(exc):
            atomic_write_text(marker, f"{exc}\n")
        raise
    finally:
        if stats is not None:
            stats["coacd_s"] += time.perf_counter() - t0
    if stats is not None:
        stats["cache_misses"] += 1
    hulls = _hulls_of(parts)  # type: ignore[arg-type]  # parts are (vertices, faces) pairs until _hulls_of makes meshes
    _save(cpath, hulls)
    return hulls


def decompose_with_fallback(
    mesh: trimesh.Trimesh,
    config: DecompositionConfig,
    cache_dir: Path | None = None,
    stats: dict[str, float] | None = None,
    time_limit_s: float | None = None,
) -> tuple[list[trimesh.Trimesh], dict[str, Any]]:
    """(hulls, report): CoACD at `config`, else at `config.coarse()`, else the single convex hull.

    The report says which rung produced the hulls (`"coacd"`, `"coacd-coarse"`, `"convex-hull"`) and,
    per attempt, its settings, seconds and outcome; it goes into the object's manifest entry.
    """
    attempts: list[dict[str, Any]] = []  # no timings here: the report is part of the manifest's bytes
    rungs = [("coacd", config)] + ([("coacd-coarse", config.coarse())] if time_limit_s is not None else [])
    for name, cfg in rungs:
        try:
            hulls = convex_decomposition(mesh, cfg, cache_dir=cache_dir, stats=stats, time_limit_s=time_limit_s)
        except DecompositionTimeout as exc:
            attempts.append({"rung": name, "settings": _settings(cfg), "outcome": str(exc)})
            continue
        if hulls:
            attempts.append({"rung": name, "settings": _settings(cfg), "outcome": "ok"})
            return hulls, {"used": name, "attempts": attempts}
        attempts.append({"rung": name, "settings": _settings(cfg), "outcome": "no hulls"})
    return [mesh.convex_hull], {"used": "convex-hull", "attempts": attempts}


def _settings(cfg: DecompositionConfig) -> dict[str, Any]:
    return {k: v for k, v in asdict(cfg).items() if k != "seed"}
