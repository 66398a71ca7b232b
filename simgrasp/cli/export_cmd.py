"""`simgrasp export`: parses into `simgrasp.stages.export` and prints what was written.

* `export DATASET --format graspnet1b --out DIR [--overlay NAME] [--split S] [--score S]` (docs/interop.md);
* `export DATASET --scene I --out OUT.npy [--ply OUT.ply]` (`--format graspgroup`, the default);
* `export EXPORT_DIR --format graspnet1b-dump --dump DUMP --out FOLDER [--source DATASET]`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.export import ExportConfig, ExportInputs


@dataclass(frozen=True)
class ExportCommand:
    """a dataset as GraspNet-1Billion (--format graspnet1b) or a scene as GraspGroup .npy

    --format graspnet1b: the labelled scenes in GraspNet-1Billion's directory layout (graspnet-baseline's
    GraspNetDataset and graspnetAPI read it; docs/interop.md). Several datasets (train, test splits) can be
    exported into one --out. --format graspgroup: one scene's labelled grasps as GraspGroup rows (N, 17).
    """

    inputs: Annotated[ExportInputs, OmitArgPrefixes]
    out: Path
    ("graspgroup: the GraspGroup .npy (N, 17) to write; graspnet1b: the export directory (created, or added "
     "to); graspnet1b-dump: the grasps folder to write")
    config: Annotated[ExportConfig, OmitArgPrefixes] = field(default_factory=ExportConfig)
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


def _run(c: ExportCommand) -> int:
    from simgrasp.stages.export import run_export

    print("\n".join(run_export(c.config, c.inputs, c.out).lines))
    return 0


def _graspgroup(c: ExportCommand) -> bool:
    return c.config.format == "graspgroup"


COMMANDS = (Command("export", ExportCommand, _run, (
    Output(lambda c: c.out if _graspgroup(c) else None, "file", "--out"),
    Output(lambda c: c.config.ply, "file", "--ply"),
    Output(lambda c: None if _graspgroup(c) else c.out, "dir", "--out"))),)
