"""`simgrasp assets build|import|list`: parse into `simgrasp.stages.assets` and print what was done."""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.assets import BuildStageConfig, ImportInputs, ImportStageConfig, ListConfig, ListInputs


@dataclass(frozen=True)
class BuildCommand:
    """rebuild the built-in procedural library deterministically"""

    out: Path | None = None
    """library directory (default: the built-in assets/library)"""
    config: Annotated[BuildStageConfig, OmitArgPrefixes] = field(default_factory=BuildStageConfig)


@dataclass(frozen=True)
class ImportCommand:
    """import users' meshes (OBJ, STL, PLY, GLB/GLTF, OFF, URDF) into a library"""

    inputs: Annotated[ImportInputs, OmitArgPrefixes]
    out: Path
    """library directory to write (created or extended)"""
    config: Annotated[ImportStageConfig, OmitArgPrefixes] = field(default_factory=ImportStageConfig)
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


@dataclass(frozen=True)
class ListCommand:
    """print the objects of a library"""

    inputs: Annotated[ListInputs, OmitArgPrefixes] = field(default_factory=ListInputs)
    config: Annotated[ListConfig, OmitArgPrefixes] = field(default_factory=ListConfig)
    json: bool = False
    """one JSON array of objects"""


def _library_out(c: Any) -> Path:
    from simgrasp.assets.library import default_library_dir

    return Path(c.out) if c.out is not None else default_library_dir()


def _build(c: BuildCommand) -> int:
    from simgrasp.stages.assets import run_assets_build

    print(json.dumps(run_assets_build(c.config, None, _library_out(c)).to_json(), indent=2))
    return 0


def _import(c: ImportCommand) -> int:
    from simgrasp.stages.assets import run_assets_import

    rep = run_assets_import(c.config, c.inputs, c.out)
    print("\n".join(rep.lines))
    return 0 if rep.rejected == 0 else 1


def _list(c: ListCommand) -> int:
    from simgrasp.stages.assets import run_assets_list

    rep = run_assets_list(c.config, c.inputs)
    if c.json:
        json.dump(rep.to_json()["objects"], sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    print(f"{'name':28s} {'family':14s} {'split':8s} {'extents (cm)':20s} {'mass (g)':>9s} {'hulls':>5s}")
    for o in rep.objects:
        ext = " x ".join(f"{100 * x:.1f}" for x in o.extents_m)
        print(f"{o.name:28s} {o.family:14s} {o.split:8s} {ext:20s} {1000 * o.mass_kg:9.1f} {o.n_hulls:5d}")
    print(f"{len(rep.objects)} objects ({', '.join(f'{s}: {n}' for s, n in rep.splits.items())}) in {rep.root}")
    return 0


COMMANDS = (
    Command("assets build", BuildCommand, _build, (Output(_library_out, "whole", "--out"),)),
    Command("assets import", ImportCommand, _import, (Output(lambda c: c.out, "dir", "--out"),)),
    Command("assets list", ListCommand, _list),
)
