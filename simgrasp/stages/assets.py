"""The asset stages, the object library: `run_assets_build` rebuilds the built-in procedural library
deterministically (`simgrasp.assets.build.build_library`), `run_assets_import` imports users' meshes (OBJ,
STL, PLY, GLB/GLTF, OFF, URDF) into a library (`simgrasp.assets.importer.import_meshes`) and
`run_assets_list` lists a library's objects."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from tyro.conf import OmitArgPrefixes, Positional

from simgrasp.assets.import_config import ImportConfig
from simgrasp.runtime.ranges import check_range
from simgrasp.stages.base import ParallelOptions, StageReport


@dataclass(frozen=True)
class BuildStageConfig:
    """How the build runs (the catalogue is `simgrasp.assets.build.BuildConfig`'s)."""

    workers: int = 1
    """processes for mesh generation and CoACD"""


@dataclass(frozen=True)
class BuildReport(StageReport):
    """The library built: where, its hash and size, counts per split and family, timings."""

    library: str
    hash: str
    size_bytes: int
    n_objects: int
    splits: Mapping[str, int]
    families: Mapping[str, Mapping[str, int]]
    n_hulls: int
    timings: Mapping[str, float]


def run_assets_build(config: BuildStageConfig, inputs: None, out: Path) -> BuildReport:
    """Rebuild the built-in library into `out` (the shipped one: `simgrasp.assets.library.default_library_dir()`)."""
    from simgrasp.assets.build import BuildConfig, build_library

    s = build_library(BuildConfig(), out=out, workers=config.workers)
    return BuildReport(library=s["library"], hash=s["hash"], size_bytes=s["size_bytes"], n_objects=s["n_objects"],
                       splits=s["splits"], families=s["families"], n_hulls=s["n_hulls"], timings=s["timings"])


@dataclass(frozen=True)
class ImportInputs:
    """What an import reads."""

    paths: Positional[tuple[Path, ...]]
    """files or folders (searched recursively)"""


@dataclass(frozen=True)
class ImportStageConfig:
    """The import settings (`simgrasp.assets.import_config.ImportConfig`) and how the run goes."""

    settings: Annotated[ImportConfig, OmitArgPrefixes] = field(default_factory=ImportConfig)
    no_progress: bool = False
    """no progress bar"""
    parallel: Annotated[ParallelOptions, OmitArgPrefixes] = field(default_factory=ParallelOptions)

    def import_config(self) -> ImportConfig:
        """The settings the importer runs with (this run's progress bar)."""
        return dataclasses.replace(self.settings, progress=not self.no_progress)

    def check(self) -> None:
        from simgrasp.io.paths import safe_name

        s = self.settings
        safe_name(s.split, "--split")
        check_range("--scale", s.metres_per_unit, 0.0, 1000.0, lo_open=True)
        check_range("--time-limit", s.time_limit, 0.0, 86_400.0)
        check_range("--density", s.density, 0.0, 100_000.0, lo_open=True)
        check_range("--max-hulls", s.max_hulls, 1, 256, integer=True)
        check_range("--coacd-threshold", s.coacd_threshold, 0.0, 1.0, lo_open=True)


@dataclass(frozen=True)
class ImportStageReport(StageReport):
    lines: tuple[str, ...]
    imported: int
    rejected: int


def run_assets_import(config: ImportStageConfig, inputs: ImportInputs, out: Path) -> ImportStageReport:
    """Import `inputs.paths` into library `out` (created, extended or resumed)."""
    from simgrasp.assets.importer import import_meshes

    p = config.parallel
    report = import_meshes(list(inputs.paths), out, config.import_config(), workers=p.worker_count(),
                           backend=p.backend, address=p.address)
    lines = [f"{'unchanged' if i.unchanged else ('imported' if i.ok else 'rejected'):9s} {i.path}  {i.message}"
             for i in report.items]
    lines.append(f"{report.n_imported} imported, {report.n_rejected} rejected -> {out}")
    return ImportStageReport(lines=tuple(lines), imported=report.n_imported, rejected=report.n_rejected)


@dataclass(frozen=True)
class ListInputs:
    library: Path | None = None
    """library directory (default: built-in)"""


@dataclass(frozen=True)
class ListConfig:
    split: str | None = None
    """only this split (seen, similar, novel, ...)"""


@dataclass(frozen=True)
class LibraryObjectRow:
    """One object of a library listing."""

    name: str
    family: str
    split: str
    extents_m: tuple[float, float, float]
    mass_kg: float
    n_hulls: int
    primitive: str | None
    """the exact primitive type (box, cylinder, ...), None for a mesh"""
    friction: float


@dataclass(frozen=True)
class ListReport(StageReport):
    objects: tuple[LibraryObjectRow, ...]
    splits: Mapping[str, int]
    root: str


def run_assets_list(config: ListConfig, inputs: ListInputs, out: None = None) -> ListReport:
    """The objects of a library (of one split)."""
    from simgrasp.assets.library import Library

    lib = Library.load(inputs.library)
    rows = tuple(LibraryObjectRow(name=o.name, family=o.family, split=o.split,
                                  extents_m=(float(o.extents_m[0]), float(o.extents_m[1]), float(o.extents_m[2])),
                                  mass_kg=o.mass_kg, n_hulls=o.n_hulls,
                                  primitive=o.primitive["type"] if o.primitive else None, friction=o.friction)
                 for o in lib.by_split(config.split))
    return ListReport(objects=rows, splits={s: len(lib.by_split(s)) for s in lib.splits}, root=str(lib.root))
