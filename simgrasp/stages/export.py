"""The export stage: `run_export(config, inputs, out) -> ExportReport`, a dataset in other tools' formats
(`simgrasp.export`):

* `graspnet1b`: GraspNet-1Billion's layout (graspnet-baseline, graspnetAPI; docs/interop.md);
* `graspgroup` (default): one scene's labelled grasps as a graspnetAPI GraspGroup array (N, 17), its fused
  point cloud as PLY;
* `graspnet1b-dump`: graspnet-baseline's test.py predictions on an export, back as a `--planner grasps:FOLDER`
  for `simgrasp evaluate`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

from tyro.conf import OmitArgPrefixes, Positional

from simgrasp.core.errors import InputError
from simgrasp.export.graspnet1b import GraspNet1BConfig
from simgrasp.stages.base import StageReport


@dataclass(frozen=True)
class ExportInputs:
    """What the export stage reads."""

    dataset: Positional[Path]
    """the dataset (graspnet1b-dump: the export directory)"""
    dump: Path | None = None
    """graspnet1b-dump: graspnet-baseline test.py's --dump_dir"""
    source: Path | None = None
    """graspnet1b-dump: the simgrasp dataset whose exported scenes to convert"""


@dataclass(frozen=True)
class ExportConfig:
    """The format and what of the dataset goes into it (graspnet1b: `simgrasp.export.GraspNet1BConfig`)."""

    format: Literal["graspgroup", "graspnet1b", "graspnet1b-dump"] = "graspgroup"
    ("graspgroup: one scene's grasps; graspnet1b: the dataset in GraspNet-1Billion's layout; "
     "graspnet1b-dump: DATASET is an export dir, --dump graspnet-baseline's test.py --dump_dir, --out the "
     "grasps folder to write")
    graspnet1b: Annotated[GraspNet1BConfig, OmitArgPrefixes] = field(default_factory=GraspNet1BConfig)
    no_progress: bool = False
    """graspnet1b: no progress bar"""
    scene: int | None = None
    """graspgroup: scene id"""
    score: Literal["physical", "analytic", "hybrid"] | None = None
    ("graspgroup: physical (default; verified grasps) or analytic; graspnet1b: analytic (default, GraspNet's "
     "semantics), physical or hybrid (physical where verified, else analytic)")
    ply: Path | None = None
    """graspgroup: also write the scene's fused point cloud as PLY to this file"""

    def __post_init__(self) -> None:
        if self.ply is not None and self.format != "graspgroup":
            raise InputError(f"--ply: only --format graspgroup writes a cloud; drop it for --format {self.format}")


@dataclass(frozen=True)
class ExportReport(StageReport):
    """What was written: `lines` as the command prints them, and per format its figures (the others None)."""

    lines: tuple[str, ...]
    graspgroup: GraspGroupWritten | None = None
    graspnet1b: GraspNetExported | None = None
    dump: DumpConverted | None = None


@dataclass(frozen=True)
class GraspGroupWritten:
    """--format graspgroup: the GraspGroup file (rows, positive rows, score source) and the PLY (points)."""

    grasps: str
    n: int
    positive: int
    score: str
    ply: str | None = None
    points: int | None = None


@dataclass(frozen=True)
class GraspNetExported:
    """--format graspnet1b: the export folder, its label mode, GraspNet scene ids per split, object count,
    candidate grid and the graspnet-baseline blocks the ids fall in."""

    out: str
    label_mode: str
    splits: Mapping[str, tuple[int, ...]]
    objects: int
    grid: Mapping[str, int | tuple[float, ...]] | None  # views, angles, depths (m); None: nothing exported
    graspnet_blocks: Mapping[str, Mapping[str, int]]  # per split: scenes exported, of the block's size


@dataclass(frozen=True)
class DumpConverted:
    """--format graspnet1b-dump: the grasps folder written, the scenes and views converted, the grasps."""

    out: str
    scenes: int
    views: int
    grasps: int


def run_export(config: ExportConfig, inputs: ExportInputs, out: Path) -> ExportReport:
    """Export `inputs.dataset` in `config.format` to `out` (graspgroup: the .npy file; graspnet1b: the
    export folder; graspnet1b-dump: the grasps folder)."""
    import json

    if config.format == "graspgroup":
        if config.scene is None:
            raise InputError("--format graspgroup needs --scene I (or pass --format graspnet1b for the dataset)")
        from simgrasp.export.graspgroup import export_graspgroup

        r = export_graspgroup(inputs.dataset, config.scene, out, score=config.score or "physical", ply=config.ply)
        lines = [f"{r['grasps']}: {r['n']} grasps ({r['positive']} positive), score = {r['score']}"]
        if "ply" in r:
            lines.append(f"{r['ply']}: {r['points']} points (all views fused, world frame)")
        return ExportReport(lines=tuple(lines), graspgroup=GraspGroupWritten(
            grasps=str(r["grasps"]), n=int(r["n"]), positive=int(r["positive"]), score=str(r["score"]),
            ply=None if "ply" not in r else str(r["ply"]), points=None if "points" not in r else int(r["points"])))
    if config.format == "graspnet1b-dump":
        if inputs.dump is None:
            raise InputError("--format graspnet1b-dump needs --dump DUMP_DIR (graspnet-baseline test.py's --dump_dir)")
        from simgrasp.export.graspnet_dump import dump_to_folder

        doc = dump_to_folder(inputs.dataset, inputs.dump, out, dataset=inputs.source, camera=config.graspnet1b.camera)
        return ExportReport(lines=(json.dumps(doc),), dump=DumpConverted(
            out=str(out), scenes=int(doc["scenes"]), views=int(doc["views"]), grasps=int(doc["grasps"])))
    from simgrasp.export import export_graspnet1b

    cfg = dataclasses.replace(config.graspnet1b, score=config.score or "analytic")
    full = export_graspnet1b(inputs.dataset, out, cfg, progress=not config.no_progress)
    grid = full["layout"]["grid"]
    doc = {"out": str(out), "label_mode": full["layout"]["label_mode"], "splits": full["splits"],
           "objects": len(full["objects"]), "grid": full["layout"]["grid"], "graspnet_blocks": full["graspnet_blocks"]}
    return ExportReport(lines=(json.dumps(doc, indent=2),), graspnet1b=GraspNetExported(
        out=str(out), label_mode=str(doc["label_mode"]), splits={k: tuple(v) for k, v in full["splits"].items()},
        objects=int(doc["objects"]), graspnet_blocks={k: dict(v) for k, v in full["graspnet_blocks"].items()},
        grid=None if grid is None else {k: tuple(v) if isinstance(v, list) else int(v) for k, v in grid.items()}))
