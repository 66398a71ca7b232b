"""The export stage: `run_export(config, inputs, out) -> ExportReport`, a dataset in other tools' formats
(`simgrasp.export`):

* `graspnet1b`: GraspNet-1Billion's layout (graspnet-baseline, graspnetAPI; docs/interop.md);
* `graspgroup` (default): one scene's labelled grasps as a graspnetAPI GraspGroup array (N, 17), its fused
  point cloud as PLY;
* `graspnet1b-dump`: graspnet-baseline's test.py predictions on an export, back as a `--planner grasps:FOLDER`
  for `simgrasp evaluate`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from tyro.conf import Positional

from simgrasp.core.errors import InputError
from simgrasp.stages.base import StageReport, int_list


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
class ExportOutputs:
    """Where the export stage writes (which, by format)."""

    out: Path | None = None
    """graspnet1b: export directory (created, or added to); graspnet1b-dump: the grasps folder to write"""
    grasps: Path | None = None
    """graspgroup: output GraspGroup .npy (N, 17)"""
    ply: Path | None = None
    """graspgroup: output PLY of the scene's fused point cloud"""


@dataclass(frozen=True)
class ExportConfig:
    """The format and what of the dataset goes into it."""

    format: Literal["graspgroup", "graspnet1b", "graspnet1b-dump"] = "graspgroup"
    ("graspgroup: one scene's grasps; graspnet1b: the dataset in GraspNet-1Billion's layout; "
     "graspnet1b-dump: DATASET is an export dir, --dump graspnet-baseline's test.py --dump_dir, --out the "
     "grasps folder to write")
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
    scenes: str | None = None
    """graspnet1b: comma-separated simgrasp scene ids (default: every labelled scene)"""
    size: Literal["any", "graspnet"] = "any"
    ("graspnet1b: graspnet: check that graspnet-baseline reads the export unmodified (256 images of 1280 x 720, "
     "the 300 x 12 x 4 grid, scene ids inside its blocks, label files 000..087 without 018)")
    no_progress: bool = False
    """graspnet1b: no progress bar"""
    scene: int | None = None
    """graspgroup: scene id"""
    score: Literal["physical", "analytic", "hybrid"] | None = None
    ("graspgroup: physical (default; verified grasps) or analytic; graspnet1b: analytic (default, GraspNet's "
     "semantics), physical or hybrid (physical where verified, else analytic)")

    def check(self) -> None:
        int_list(self.scenes, "--scenes")


@dataclass(frozen=True)
class ExportReport(StageReport):
    """What was written: `lines` as the command prints them, `figures` the export's own summary."""

    lines: tuple[str, ...]
    figures: dict[str, Any] = field(default_factory=dict)


def run_export(config: ExportConfig, inputs: ExportInputs, out: ExportOutputs) -> ExportReport:
    """Export `inputs.dataset` in `config.format` to `out`."""
    import json

    if config.format == "graspgroup":
        if config.scene is None or out.grasps is None:
            raise InputError("--format graspgroup needs --scene I and --grasps OUT.npy (or pass --format graspnet1b "
                             "--out DIR)")
        from simgrasp.export.graspgroup import export_graspgroup

        r = export_graspgroup(inputs.dataset, config.scene, out.grasps, score=config.score or "physical", ply=out.ply)
        lines = [f"{r['grasps']}: {r['n']} grasps ({r['positive']} positive), score = {r['score']}"]
        if "ply" in r:
            lines.append(f"{r['ply']}: {r['points']} points (all views fused, world frame)")
        return ExportReport(lines=tuple(lines), figures=dict(r))
    if out.out is None:
        raise InputError(f"--format {config.format} needs --out DIR")
    if config.format == "graspnet1b-dump":
        if inputs.dump is None:
            raise InputError("--format graspnet1b-dump needs --dump DUMP_DIR (graspnet-baseline test.py's --dump_dir)")
        from simgrasp.export.graspnet_dump import dump_to_folder

        doc = dump_to_folder(inputs.dataset, inputs.dump, out.out, dataset=inputs.source, camera=config.camera)
        return ExportReport(lines=(json.dumps(doc),), figures=dict(doc))
    from simgrasp.export import GraspNet1BConfig, export_graspnet1b

    cfg = GraspNet1BConfig(split=config.split, overlay=config.overlay, score=config.score or "analytic",
                           labels=config.labels, camera=config.camera, rgb=not config.no_rgb,
                           factor_depth=config.factor_depth, first_id=config.first_id,
                           scene_ids=int_list(config.scenes, "--scenes"), size=config.size)
    full = export_graspnet1b(inputs.dataset, out.out, cfg, progress=not config.no_progress)
    doc = {"out": str(out.out), "label_mode": full["layout"]["label_mode"], "splits": full["splits"],
           "objects": len(full["objects"]), "grid": full["layout"]["grid"], "graspnet_blocks": full["graspnet_blocks"]}
    return ExportReport(lines=(json.dumps(doc, indent=2),), figures=doc)
