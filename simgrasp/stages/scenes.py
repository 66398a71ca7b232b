"""The scenes stage: `run_scenes(config, inputs, out) -> ScenesReport` samples, settles and renders
scenes of a family into dataset directory `out`, one shard per scene (`simgrasp.sensing.scene_job`), then
writes `meta.json` with the totals.

Rerunning into the same directory resumes: complete shards are kept; temporaries, partial and damaged
shards are recovered or redone. The output does not depend on the worker count or backend (scene i is
seeded by `derive_seed(seed, i)` alone). The run holds the exclusive lock of its output folder
(`simgrasp.io.lock`).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from tyro.conf import OmitArgPrefixes

from simgrasp.core.errors import ConfigError
from simgrasp.runtime.ranges import LIMITS, check_range
from simgrasp.stages.base import ParallelOptions, StageReport, elapsed

if TYPE_CHECKING:
    from simgrasp.assets.library import Library
    from simgrasp.sensing.scene_job import SceneFamily

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ScenesInputs:
    """What the scenes stage reads."""

    family: Path
    """scene family: a packaged one (pile, packed, bin, graspnet) or a TOML file, e.g. scenes/pile.toml"""
    library: Path | None = None
    """object library directory (default: built-in)"""


@dataclass(frozen=True)
class ScenesConfig:
    """How many scenes, their seed, and what overrides the family file."""

    count: int
    """number of scenes"""
    seed: int = 0
    """base seed; scene i uses derive_seed(seed, i)"""
    views: int | None = None
    """camera views per scene (default: the family's)"""
    split: str | None = None
    """object split of the scenes (default: the family's: seen, similar, novel ...)"""
    n_objects: tuple[int, int] | None = None
    """MIN MAX objects per scene (default: the family's)"""
    ply: bool | None = None
    """also write cloud_XX.ply per view (default: the family's [output] ply)"""
    no_progress: bool = False
    """no progress bar"""
    parallel: Annotated[ParallelOptions, OmitArgPrefixes] = field(default_factory=ParallelOptions)

    def __post_init__(self) -> None:
        check_range("count", self.count, 0, LIMITS["scenes"], integer=True)
        if self.seed < 0:
            raise ConfigError(f"scenes stage: 'seed' must be >= 0, got {self.seed}")

    def family(self, path: Path) -> SceneFamily:
        """The family of file `path` with this config's overrides."""
        from simgrasp.sensing.scene_job import load_family

        fam = load_family(path)
        if self.views is not None:
            fam = dataclasses.replace(fam, views=dataclasses.replace(fam.views, count=int(self.views)))
        scene: dict[str, Any] = {k: v for k, v in (("split", self.split), ("n_objects", self.n_objects))
                                 if v is not None}
        if scene:
            fam = dataclasses.replace(fam, scene=dataclasses.replace(fam.scene, **scene))
        return fam if self.ply is None else dataclasses.replace(fam, ply=self.ply)


@dataclass(frozen=True)
class ScenesReport(StageReport):
    """What the scenes dataset holds after the run, and what this run did."""

    status: str
    scenes_accepted: int
    scenes_failed: int
    attempts_rejected: int
    rejected_reasons: Mapping[str, int]
    out: str
    scenes_written: int = 0
    """scenes made by this run (the rest were already complete)"""
    scenes_damaged_redone: tuple[int, ...] = ()
    timings_mean_s: Mapping[str, float] = field(default_factory=dict)
    time_s: float = 0.0

    @property
    def complete(self) -> bool:
        return self.status == "complete"


def run_scenes(config: ScenesConfig, inputs: ScenesInputs, out: Path) -> ScenesReport:
    """Write (or resume) the scenes dataset `out` of family `inputs.family` with `config`'s overrides."""
    return write_family_scenes(config.family(inputs.family), config, inputs.library, out)


def write_family_scenes(family: SceneFamily, config: ScenesConfig, library: Path | None,
                        out: Path) -> ScenesReport:
    """Write (or resume) the scenes dataset `out` of an already loaded `family` (its overrides applied:
    `config`'s count, seed, progress and parallel options are used, its family overrides are not).

    A resume recovers what a kill left (temporaries, half-replaced shards), removes damaged shards (files
    that differ from their shard.json) and redoes them. With Ray every worker must see `out`.
    """
    from simgrasp.assets.library import Library, default_library_dir
    from simgrasp.io import dataset as ds
    from simgrasp.io.lock import output_lock
    from simgrasp.runtime.parallel import check_backend
    from simgrasp.sensing.scene_job import check_library

    t0 = time.perf_counter()
    out = Path(out)
    p = config.parallel
    check_backend(p.backend, p.worker_count(), p.address)
    lib_dir = str(library.resolve()) if library is not None else None
    lib = Library.load(lib_dir)
    check_library(lib, family.scene.split)
    builtin = Path(lib.root).resolve() == default_library_dir().resolve()
    with output_lock(out, what="dataset"):
        ref = ds.library_ref(lib.root, out, builtin)
        return _run_locked(family, config, out, lib, lib_dir, ref, t0)


def scenes_record(family: SceneFamily, count: int, seed: int, library: str | None) -> dict[str, Any]:
    """meta.json's "config": the family, the count, the seed and the library reference."""
    from simgrasp.io.meta import config_to_dict

    doc: dict[str, Any] = config_to_dict(family)
    return {**doc, "count": count, "seed": seed, "library": library}


def _comparable(cfg_dict: dict[str, Any]) -> dict[str, Any]:
    d = dict(cfg_dict)
    d.pop("count", None)  # a rerun may extend a dataset to more scenes
    d.pop("library", None)  # the library is identified by its content hash, not by where it lies
    return d


_WORKER: dict[str, Any] = {}


def _init_worker(family: SceneFamily, seed: int, library: str | None, out: str) -> None:
    from simgrasp.assets.library import Library

    _WORKER.update(family=family, seed=seed, out=Path(out), library=Library.load(library))


def _work(scene_id: int) -> dict[str, Any]:
    from simgrasp.sensing.scene_job import process_scene

    return process_scene(_WORKER["family"], _WORKER["seed"], _WORKER["library"], _WORKER["out"], scene_id)


def _run_locked(family: SceneFamily, config: ScenesConfig, out: Path, library: Library, lib_dir: str | None,
                lib_ref: str, t0: float) -> ScenesReport:
    from simgrasp.core.errors import DatasetError
    from simgrasp.core.progress import stage_bar
    from simgrasp.io import dataset as ds
    from simgrasp.io.meta import artifact_meta
    from simgrasp.runtime.parallel import parallel_map
    from simgrasp.sensing.scene_job import summarize, timing_summary

    cfg_dict = scenes_record(family, config.count, config.seed, lib_ref)
    if (out / ds.META).exists():
        old = ds.read_meta(out, resolve=False)
        if (
            _comparable(old.get("config", {})) != _comparable(cfg_dict)
            or old.get("library_hash") != library.hash
        ):
            raise DatasetError(
                f"{out} holds a dataset made with another config, seed or library; resume only with the same "
                "family, --seed, --views and --library, or pass a new --out"
            )
    removed = ds.clean_partial_shards(out)
    if removed:
        log.info("removed %d partial shard(s) or temporaries left by an interrupted run", removed)
    damaged = ds.remove_damaged_shards(out)
    for i, files in sorted(damaged.items()):
        log.warning(
            "%s: scene %d was damaged (%s differ from shard.json); it is redone", out, i, ", ".join(files)
        )

    def meta(status: str, extra: dict[str, Any]) -> dict[str, Any]:
        doc = artifact_meta(ds.DATASET_KIND, cfg_dict, config.seed, library.hash, library_hash=library.hash,
                            library_ref=lib_ref, status=status, count=config.count,
                            layout="see simgrasp.io.dataset", **extra)
        doc["config"] = cfg_dict
        return doc

    done = ds.complete_shards(out)
    ds.write_meta(out, meta("incomplete", summarize(out)))
    todo = [i for i in range(config.count) if i not in done]
    bar = stage_bar(config.count, "scenes", "scene", not config.no_progress, initial=config.count - len(todo))
    results = []
    p = config.parallel
    try:
        # Output is per scene and seeded per scene, so any order / worker count / backend writes the same bytes.
        for r in parallel_map(
            _work,
            todo,
            workers=p.worker_count() if len(todo) > 1 or p.backend == "ray" else 1,
            backend=p.backend,
            address=p.address,
            initializer=_init_worker,
            initargs=(family, config.seed, lib_dir, str(out)),
        ):
            results.append(r)
            bar.update(1)
    finally:
        bar.close()
    totals = summarize(out)
    status = "complete" if all(i in ds.complete_shards(out) for i in range(config.count)) else "incomplete"
    ds.write_meta(out, meta(status, totals))
    return ScenesReport(status=status, scenes_accepted=totals["scenes_accepted"],
                        scenes_failed=totals["scenes_failed"], attempts_rejected=totals["attempts_rejected"],
                        rejected_reasons=dict(totals["rejected_reasons"]), out=str(out),
                        scenes_written=len(results), scenes_damaged_redone=tuple(sorted(damaged)),
                        timings_mean_s=timing_summary(results), time_s=elapsed(t0))
