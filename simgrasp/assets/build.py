"""The built-in library's catalogue and its deterministic build (`simgrasp assets build`).

This module owns *which* objects the built-in library holds: `BuildConfig` is the catalogue (base seed,
density and friction ranges, the CoACD hull budget, and per split and family how many objects and which
parameter ranges), `plan_objects` turns it into one `ObjectJob` per object (name, family, params, seed,
density, friction; all derived from the base seed with `derive_seed`), and `build_library` makes every
object through `objects.write_object` and writes the manifest.

Splits (GraspNet-1Billion style):
- seen: 10 families (primitives, superquadrics, convex blobs, bottles, cups, L prisms) whose
  parameters lie inside the training ranges below;
- similar: the same 10 families, each object with at least one parameter outside its seen range
  (checked when the config is made);
- novel: 7 families never in seen: mug (handle), torus (hole), bowl (wide, thin-walled), t/u/star
  prisms (new outlines) and non-convex blobs (organic lobes).
Sizes target a parallel-jaw gripper with a 10 cm opening and 2 cm fingers: most objects have some width
between 1.5 and 8 cm; bowls, long boxes and big ellipsoids are deliberately too wide in some directions.

Same config, same files: every object depends only on its own job, so the bytes do not depend on
`workers` or on the order in which workers finish.
"""

from __future__ import annotations

import logging
import os
import sys
import time
import zlib
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.assets.decompose import DecompositionConfig
from simgrasp.assets.families import FAMILIES, make_shape
from simgrasp.assets.library import Library, ObjectRecord, default_library_dir, write_manifest
from simgrasp.assets.objects import write_object
from simgrasp.core.errors import ConfigError, MeshError, SimgraspError
from simgrasp.core.rng import derive_seed, make_rng
from simgrasp.io.atomic import atomic_directory
from simgrasp.io.meta import config_to_dict, package_versions

log = logging.getLogger(__name__)

SPLITS = ("seen", "similar", "novel")
PARAM_DECIMALS = 4  # lengths rounded to 0.1 mm, so manifests read cleanly and params replay exactly


# ----------------------------------------------------------------------------------------------- catalogue


@dataclass(frozen=True)
class ParamRange:
    """A parameter drawn uniformly from a union of closed intervals (one picked in proportion to length)."""

    name: str
    intervals: tuple[tuple[float, float], ...]
    integer: bool = False

    def contains(self, value: float) -> bool:
        return any(lo <= value <= hi for lo, hi in self.intervals)

    def sample(self, rng: np.random.Generator) -> float | int:
        if self.integer:
            sizes = np.array([hi - lo + 1 for lo, hi in self.intervals], dtype=np.float64)
            k = int(rng.choice(len(self.intervals), p=sizes / sizes.sum()))
            lo, hi = self.intervals[k]
            return int(rng.integers(int(lo), int(hi) + 1))
        sizes = np.array([hi - lo for lo, hi in self.intervals], dtype=np.float64)
        k = int(rng.choice(len(self.intervals), p=sizes / sizes.sum())) if sizes.sum() > 0 else 0
        lo, hi = self.intervals[k]
        return round(float(rng.uniform(lo, hi)), PARAM_DECIMALS)


def R(name: str, lo: float, hi: float, *more: tuple[float, float], integer: bool = False) -> ParamRange:
    """Shorthand: `R("radius", 0.01, 0.02)` or `R("x", 0.008, 0.015, (0.08, 0.12))` for a union."""
    return ParamRange(name, ((lo, hi), *more), integer)


@dataclass(frozen=True)
class FamilySpec:
    """`count` objects of `family` in `split`, with parameters drawn from `params`."""

    split: str
    family: str
    count: int
    params: tuple[ParamRange, ...]


# fmt: off
SEEN: tuple[FamilySpec, ...] = (
    FamilySpec("seen", "box", 5, (R("x", 0.025, 0.07), R("y", 0.025, 0.07), R("z", 0.02, 0.09))),
    FamilySpec("seen", "sphere", 5, (R("radius", 0.018, 0.035),)),
    FamilySpec("seen", "ellipsoid", 5, (R("a", 0.02, 0.04), R("b", 0.015, 0.035), R("c", 0.012, 0.03))),
    FamilySpec("seen", "capsule", 5, (R("radius", 0.012, 0.025), R("length", 0.03, 0.08))),
    FamilySpec("seen", "cylinder", 5, (R("radius", 0.015, 0.035), R("height", 0.04, 0.12))),
    FamilySpec("seen", "superquadric", 5, (R("a", 0.015, 0.035), R("b", 0.015, 0.035), R("c", 0.015, 0.035),
                                           R("e1", 0.3, 1.0), R("e2", 0.3, 1.0))),
    FamilySpec("seen", "convex_blob", 5, (R("n_points", 10, 30, integer=True), R("a", 0.015, 0.04),
                                          R("b", 0.015, 0.035), R("c", 0.015, 0.03), R("jitter", 0.0, 0.3))),
    FamilySpec("seen", "bottle", 5, (R("radius", 0.022, 0.035), R("body_height", 0.07, 0.13),
                                     R("shoulder_height", 0.015, 0.03), R("neck_ratio", 0.3, 0.45),
                                     R("neck_height", 0.02, 0.04))),
    FamilySpec("seen", "cup", 5, (R("radius_top", 0.03, 0.042), R("taper", 0.7, 0.95), R("height", 0.06, 0.1),
                                  R("wall", 0.003, 0.005), R("base", 0.004, 0.008))),
    FamilySpec("seen", "l_prism", 5, (R("length_a", 0.05, 0.09), R("length_b", 0.04, 0.07), R("bar", 0.015, 0.03),
                                      R("height", 0.02, 0.04))),
)

# Each similar spec has at least one parameter whose intervals avoid the seen range entirely.
SIMILAR: tuple[FamilySpec, ...] = (
    FamilySpec("similar", "box", 2, (R("x", 0.008, 0.018, (0.08, 0.12)), R("y", 0.03, 0.06), R("z", 0.02, 0.06))),
    FamilySpec("similar", "sphere", 2, (R("radius", 0.01, 0.015, (0.038, 0.045)),)),
    FamilySpec("similar", "ellipsoid", 2, (R("a", 0.045, 0.06), R("b", 0.015, 0.03), R("c", 0.007, 0.011))),
    FamilySpec("similar", "capsule", 2, (R("radius", 0.007, 0.01, (0.028, 0.034)), R("length", 0.02, 0.1))),
    FamilySpec("similar", "cylinder", 2, (R("radius", 0.008, 0.013, (0.038, 0.045)), R("height", 0.02, 0.15))),
    FamilySpec("similar", "superquadric", 2, (R("a", 0.015, 0.035), R("b", 0.015, 0.035), R("c", 0.015, 0.035),
                                              R("e1", 0.12, 0.25, (1.2, 1.8)), R("e2", 1.2, 1.8))),
    FamilySpec("similar", "convex_blob", 2, (R("n_points", 5, 8, integer=True), R("a", 0.045, 0.06),
                                             R("b", 0.015, 0.03), R("c", 0.015, 0.03), R("jitter", 0.0, 0.3))),
    FamilySpec("similar", "bottle", 2, (R("radius", 0.014, 0.019, (0.038, 0.045)), R("body_height", 0.05, 0.15),
                                        R("shoulder_height", 0.015, 0.03), R("neck_ratio", 0.5, 0.65),
                                        R("neck_height", 0.02, 0.04))),
    FamilySpec("similar", "cup", 2, (R("radius_top", 0.02, 0.027, (0.045, 0.05)), R("taper", 0.55, 0.68),
                                     R("height", 0.04, 0.12), R("wall", 0.003, 0.005), R("base", 0.004, 0.008))),
    FamilySpec("similar", "l_prism", 2, (R("length_a", 0.05, 0.09), R("length_b", 0.05, 0.07),
                                         R("bar", 0.008, 0.013, (0.032, 0.038)), R("height", 0.045, 0.06))),
)

NOVEL: tuple[FamilySpec, ...] = (
    FamilySpec("novel", "mug", 3, (R("radius", 0.03, 0.042), R("height", 0.075, 0.1), R("wall", 0.003, 0.005),
                                   R("base", 0.005, 0.008), R("handle_radius", 0.018, 0.026),
                                   R("handle_thickness", 0.004, 0.006))),
    FamilySpec("novel", "torus", 3, (R("major_radius", 0.025, 0.04), R("minor_radius", 0.006, 0.012))),
    FamilySpec("novel", "bowl", 3, (R("radius", 0.05, 0.075), R("height", 0.035, 0.06), R("foot_ratio", 0.35, 0.5),
                                    R("wall", 0.004, 0.006))),
    FamilySpec("novel", "t_prism", 3, (R("length_a", 0.06, 0.09), R("length_b", 0.045, 0.07), R("bar", 0.015, 0.025),
                                       R("height", 0.02, 0.04))),
    FamilySpec("novel", "u_prism", 3, (R("width", 0.06, 0.09), R("length", 0.04, 0.07), R("bar", 0.012, 0.022),
                                       R("height", 0.02, 0.04))),
    FamilySpec("novel", "star_prism", 3, (R("n_points", 4, 7, integer=True), R("radius", 0.03, 0.05),
                                          R("inner_ratio", 0.4, 0.6), R("irregularity", 0.0, 0.15),
                                          R("height", 0.015, 0.035))),
    FamilySpec("novel", "nonconvex_blob", 3, (R("n_lobes", 2, 4, integer=True), R("radius", 0.015, 0.028),
                                              R("spread", 1.0, 1.6))),
)
# fmt: on

DEFAULT_CATALOGUE: tuple[FamilySpec, ...] = SEEN + SIMILAR + NOVEL


@dataclass(frozen=True)
class BuildConfig:
    """The built-in library's catalogue and build settings (defaults: the shipped library)."""

    seed: int = 20250601
    density_range_kg_m3: tuple[float, float] = (400.0, 1000.0)
    friction_range: tuple[float, float] = (0.5, 1.0)
    max_hulls: int = 12  # CoACD hull budget per non-convex object
    coacd_threshold: float = 0.06  # CoACD concavity tolerance (lower: finer, slower, more hulls)
    coacd_resolution: int = 2000
    max_hull_vertices: int = 48
    catalogue: tuple[FamilySpec, ...] = field(default=DEFAULT_CATALOGUE)

    def __post_init__(self) -> None:
        for name in ("density_range_kg_m3", "friction_range"):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi):
                raise ConfigError(f"BuildConfig.{name}={(lo, hi)}: give 0 < low <= high")
        if self.max_hulls < 1 and self.max_hulls != -1:
            raise ConfigError(f"BuildConfig.max_hulls={self.max_hulls}: give a positive hull budget (or -1: unlimited)")
        seen_ranges: dict[str, dict[str, ParamRange]] = {}
        keys = set()
        for spec in self.catalogue:
            where = f"BuildConfig.catalogue entry ({spec.split}, {spec.family})"
            if spec.family not in FAMILIES:
                raise ConfigError(f"{where}: unknown family; choose one of {', '.join(FAMILIES)}")
            if (spec.split, spec.family) in keys:
                raise ConfigError(f"{where}: appears twice; merge the two entries")
            keys.add((spec.split, spec.family))
            if spec.count < 0:
                raise ConfigError(f"{where}: count={spec.count} must be >= 0")
            for p in spec.params:
                if not p.intervals or any(lo > hi for lo, hi in p.intervals):
                    raise ConfigError(f"{where}: parameter {p.name!r} needs intervals with low <= high")
            if spec.split == "seen":
                seen_ranges[spec.family] = {p.name: p for p in spec.params}
        for spec in self.catalogue:
            where = f"BuildConfig.catalogue entry ({spec.split}, {spec.family})"
            if spec.split == "similar":
                if spec.family not in seen_ranges:
                    raise ConfigError(f"{where}: a similar family must also be in seen; add a seen entry")
                if not any(_outside(p, seen_ranges[spec.family].get(p.name)) for p in spec.params):
                    raise ConfigError(
                        f"{where}: no parameter lies entirely outside its seen range; move one parameter's "
                        "intervals out of the seen interval"
                    )
            if spec.split == "novel" and spec.family in seen_ranges:
                raise ConfigError(f"{where}: a novel family must not be in seen; pick another family")

    @property
    def decomposition(self) -> DecompositionConfig:
        return DecompositionConfig(
            threshold=self.coacd_threshold,
            max_hulls=self.max_hulls,
            resolution=self.coacd_resolution,
            max_hull_vertices=self.max_hull_vertices,
        )


def _outside(p: ParamRange, seen: ParamRange | None) -> bool:
    """True when every interval of `p` avoids the hull of the seen intervals."""
    if seen is None:
        return False
    s_lo = min(lo for lo, _ in seen.intervals)
    s_hi = max(hi for _, hi in seen.intervals)
    return all(hi < s_lo or lo > s_hi for lo, hi in p.intervals)


@dataclass(frozen=True)
class ObjectJob:
    """Everything that determines one object (picklable, for worker processes)."""

    name: str
    split: str
    family: str
    index: int
    seed: int
    params: dict[str, Any]
    density_kg_m3: float
    friction: float


def _code(text: str) -> int:
    """A stable non-negative integer for a name (seed paths must be integers)."""
    return zlib.crc32(text.encode("utf-8"))


def plan_objects(config: BuildConfig) -> list[ObjectJob]:
    """One job per object of the catalogue, in catalogue order.

    An object's seed is `derive_seed(config.seed, code(split), code(family), index)`, so adding or
    reordering catalogue entries leaves the other objects unchanged. Parameters, density and friction
    are drawn from `make_rng(seed, 0)`; the family's own randomness uses `seed` itself.
    """
    jobs = []
    for spec in config.catalogue:
        for i in range(spec.count):
            seed = derive_seed(config.seed, _code(spec.split), _code(spec.family), i)
            rng = make_rng(seed, 0)
            params = {p.name: p.sample(rng) for p in spec.params}
            density = round(float(rng.uniform(*config.density_range_kg_m3)), 1)
            friction = round(float(rng.uniform(*config.friction_range)), 3)
            jobs.append(
                ObjectJob(f"{spec.split}_{spec.family}_{i:02d}", spec.split, spec.family, i, seed, params, density,
                          friction)
            )
    return jobs


# ----------------------------------------------------------------------------------------------- build


def build_object(
    job: ObjectJob, root: Path, decomposition: DecompositionConfig, cache_dir: Path | None = None
) -> tuple[ObjectRecord, dict[str, float]]:
    """Generate and write one object; returns its record and timings (`total_s`, `coacd_s`, cache counts)."""
    t0 = time.perf_counter()
    stats: dict[str, float] = {"coacd_s": 0.0, "cache_hits": 0.0, "cache_misses": 0.0}
    shape = make_shape(job.family, job.params, job.seed)
    stats["shape_s"] = time.perf_counter() - t0
    record = write_object(
        root,
        job.name,
        job.family,
        job.split,
        job.params,
        job.seed,
        shape.collision,
        job.density_kg_m3,
        job.friction,
        visual=shape.visual,
        primitive=shape.primitive,
        decomposition=decomposition,
        cache_dir=cache_dir,
        extra={"n_faces": len(shape.collision.faces)},
        stats=stats,
    )
    stats["total_s"] = time.perf_counter() - t0
    return record, stats


def _build_one(args: tuple[ObjectJob, Path, DecompositionConfig, Path | None]):
    """Worker entry point: never raises for a bad object, returns the error text instead."""
    job, root, decomposition, cache_dir = args
    try:
        return job.name, *build_object(job, root, decomposition, cache_dir), None
    except SimgraspError as exc:
        return job.name, None, None, str(exc)


def build_library(
    config: BuildConfig = BuildConfig(),
    out: Path | None = None,
    workers: int = 1,
    cache_dir: Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Build the library of `config` into `out` (default: the built-in `assets/library`).

    The directory is built under a temporary name and swapped in only when every object succeeded, so a
    failed or interrupted build leaves the previous library intact (a rerun is fast: CoACD results are
    cached in `cache_dir`, default `decompose.default_cache_dir()`). Returns a summary: counts per split
    and family, library hash and size, and timings including CoACD's share.
    """
    from tqdm import tqdm

    out = Path(out) if out is not None else default_library_dir()
    if workers < 1:
        raise ConfigError(f"workers={workers}: give at least 1 process")
    jobs = plan_objects(config)
    decomposition = config.decomposition
    t0 = time.perf_counter()
    records: dict[str, ObjectRecord] = {}
    timings: dict[str, dict[str, float]] = {}
    failed: dict[str, str] = {}
    with atomic_directory(out) as tmp:
        tasks = [(job, tmp, decomposition, cache_dir) for job in jobs]
        bar = tqdm(total=len(jobs), desc="building objects", unit="obj", file=sys.stderr, disable=not progress)
        if workers == 1:
            results = (_build_one(t) for t in tasks)
            _collect(results, records, timings, failed, bar)
        else:
            # spawn, not fork: CoACD and BLAS keep threads that a forked child must not inherit.
            with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
                futures = [pool.submit(_build_one, t) for t in tasks]
                _collect((f.result() for f in as_completed(futures)), records, timings, failed, bar)
        bar.close()
        if failed:
            lines = "; ".join(f"{k}: {v}" for k, v in sorted(failed.items()))
            raise MeshError(f"{len(failed)} of {len(jobs)} objects failed to build ({lines}); "
                            "fix the catalogue entries")
        ordered = [records[j.name] for j in jobs]
        write_manifest(
            tmp,
            ordered,
            builder="simgrasp.assets.build",
            config=config_to_dict(config),
            seed=config.seed,
            parent_hash=None,
            versions=package_versions(),
        )
        # The atomic writers create owner-only temp files; a shipped library is for every user to read.
        for p in tmp.rglob("*"):
            os.chmod(p, 0o755 if p.is_dir() else 0o644)
        os.chmod(tmp, 0o755)
    wall = time.perf_counter() - t0
    lib = Library.load(out)
    total_obj = sum(t["total_s"] for t in timings.values())
    coacd = sum(t["coacd_s"] for t in timings.values())
    return {
        "library": str(out),
        "hash": lib.hash,
        "size_bytes": sum(p.stat().st_size for p in out.rglob("*") if p.is_file()),
        "n_objects": len(lib),
        "splits": dict(sorted(Counter(o.split for o in lib.objects).items())),
        "families": {
            s: dict(sorted(Counter(o.family for o in lib.objects if o.split == s).items())) for s in SPLITS
        },
        "n_hulls": sum(o.n_hulls for o in lib.objects),
        "timings": {
            "wall_s": round(wall, 3),
            "workers": workers,
            "object_s_total": round(total_obj, 3),
            "object_s_mean": round(total_obj / max(len(timings), 1), 4),
            "coacd_s": round(coacd, 3),
            "coacd_share": round(coacd / total_obj, 4) if total_obj > 0 else 0.0,
            "coacd_runs": int(sum(t["cache_misses"] for t in timings.values())),
            "coacd_cache_hits": int(sum(t["cache_hits"] for t in timings.values())),
        },
    }


def _collect(results, records, timings, failed, bar) -> None:
    for name, record, stats, error in results:
        if error is not None:
            log.error("object %s failed: %s", name, error)
            failed[name] = error
        else:
            records[name] = record
            timings[name] = stats
        bar.update(1)

