"""Finding import inputs and naming them (`simgrasp assets import PATH...`).

`discover` expands the paths a user gives (single files, or folder trees shaped like YCB,
GraspNet-1Billion's `models/`, ShapeNet or pybullet-style URDF folders) into `Source`s in a stable
order: URDFs are sources and the meshes they reference are not; generic-named variants of one object
(YCB `textured.obj` / `nontextured.ply` / other resolutions) give one source; files of formats
simgrasp cannot read become rejected sources, so nothing is silently skipped. `object_name` gives a
mesh file its name from the file or, for generic file names, from the folders above it.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from simgrasp.assets.meshio import MESH_EXTENSIONS
from simgrasp.assets.names import sanitize
from simgrasp.assets.urdf import urdf_referenced_files
from simgrasp.io.atomic import TMP_MARK

log = logging.getLogger(__name__)

URDF_EXTENSIONS = (".urdf",)
# Mesh formats users may have in their folders that we cannot read: reported, never silently skipped.
UNSUPPORTED_MESH_EXTENSIONS = (
    ".fbx",
    ".3ds",
    ".blend",
    ".x3d",
    ".wrl",
    ".step",
    ".stp",
    ".iges",
    ".igs",
    ".usd",
    ".usdz",
)
# File stems that name a format variant rather than an object (YCB, GraspNet-1Billion, ShapeNet): such
# a file takes its object's name from the folders above it, and several of them in one object folder
# are alternatives of the same object (only the preferred one is imported). Order = preference.
_GENERIC_STEMS = (
    "textured",
    "textured_simple",
    "nontextured",
    "model_normalized",
    "model",
    "mesh",
    "nontextured_simplified",
)
# Folders that hold one variant of an object rather than the object (YCB resolutions, ShapeNet's `models`).
_VARIANT_DIRS = ("google_16k", "google_64k", "poisson", "tsdf", "google_512k", "models", "meshes", "mesh")
_EXT_PREFERENCE = (".obj", ".ply", ".glb", ".gltf", ".stl", ".off", ".dae")



@dataclass(frozen=True)
class Source:
    """One import input: a mesh file, a URDF, or a path rejected at discovery (with its reason)."""

    path: Path  # the file to import (mesh or URDF); for an input that yielded nothing, that input
    kind: str  # "mesh", "urdf" or "reject"
    base_name: str
    reason: str = ""  # for kind == "reject"
    alternatives: tuple[Path, ...] = ()  # same-object files not imported separately (said in the message)


def object_name(path: Path) -> str:
    """The object name a file gets from its folder structure (before making it unique).

    YCB `002_master_chef_can/google_16k/textured.obj` -> `002_master_chef_can`; GraspNet-1Billion
    `models/000/nontextured.ply` -> `graspnet_000`; ShapeNet `<id>/models/model_normalized.obj` -> `<id>`;
    any other file -> its stem. URDFs are named by `urdf.urdf_object_name`.
    """
    path = Path(path)
    if path.stem.lower() not in _GENERIC_STEMS:
        return sanitize(path.stem)
    folder = path.parent
    if folder.name.lower() in _VARIANT_DIRS and folder.parent.name:
        folder = folder.parent
    if folder.name.isdigit():
        parent = folder.parent.name
        # GraspNet-1Billion's objects are models/000 .. models/087: users know them by that index.
        prefix = "graspnet" if parent.lower() == "models" else (parent or "object")
        return sanitize(f"{prefix}_{folder.name}")
    return sanitize(folder.name or path.stem)


def _alternative_group(path: Path) -> tuple[Path, tuple[int, int, int]]:
    """(object folder or the file itself, preference rank) for grouping same-object files."""
    stem = path.stem.lower()
    ext = path.suffix.lower()
    ext_rank = _EXT_PREFERENCE.index(ext) if ext in _EXT_PREFERENCE else len(_EXT_PREFERENCE)
    if stem not in _GENERIC_STEMS:
        return path, (0, 0, ext_rank)
    folder = path.parent
    variant_rank = len(_VARIANT_DIRS)
    if folder.name.lower() in _VARIANT_DIRS and folder.parent.name:
        variant_rank = _VARIANT_DIRS.index(folder.name.lower())
        folder = folder.parent
    return folder, (variant_rank, _GENERIC_STEMS.index(stem), ext_rank)


def _suffix(path: Path) -> str:
    return path.suffix.lower()


def _unsupported(path: Path, formats: tuple[str, ...]) -> Source:
    ext = _suffix(path) or "(no extension)"
    return Source(path, "reject", "",
                  reason=f"unsupported format {ext}: convert {path.name} to one of {', '.join(formats)}")


def _discover_file(given: Path) -> Source:
    ext = _suffix(given)
    if ext in URDF_EXTENSIONS:
        return Source(given, "urdf", "")
    if ext in MESH_EXTENSIONS:
        return Source(given, "mesh", object_name(given))
    return _unsupported(given, MESH_EXTENSIONS + URDF_EXTENSIONS)


def _discover_folder(given: Path, excluded: list[Path]) -> list[Source]:
    files = sorted(p for p in given.rglob("*") if p.is_file() and TMP_MARK not in p.name)
    if excluded:
        files = [p for p in files if not any(p.resolve().is_relative_to(e) for e in excluded)]
    referenced: set[Path] = set()
    for u in (p for p in files if _suffix(p) in URDF_EXTENSIONS):
        try:
            referenced.update(p.resolve() for p in urdf_referenced_files(u))
        except Exception as exc:  # noqa: BLE001 - an unparsable URDF is rejected when imported
            log.debug("%s: not parsed for referenced meshes: %s", u, exc)
    sources: list[Source] = []
    groups: dict[Path, list[tuple[tuple[int, int, int], Path]]] = {}
    found = 0
    for p in files:
        ext = _suffix(p)
        if ext in URDF_EXTENSIONS:
            sources.append(Source(p, "urdf", ""))
        elif ext in MESH_EXTENSIONS:
            if p.resolve() not in referenced:
                key, rank = _alternative_group(p)
                groups.setdefault(key, []).append((rank, p))
        elif ext in UNSUPPORTED_MESH_EXTENSIONS:
            sources.append(_unsupported(p, MESH_EXTENSIONS))
        else:
            continue
        found += 1
    for members in groups.values():
        members.sort()
        best = members[0][1]
        sources.append(Source(best, "mesh", object_name(best), alternatives=tuple(m for _, m in members[1:])))
    if found == 0:
        formats = ", ".join(MESH_EXTENSIONS + URDF_EXTENSIONS)
        sources.append(Source(given, "reject", "", reason=f"folder {given} holds no mesh or URDF files ({formats})"))
    return sources


def discover(paths: Sequence[Path], exclude: Sequence[Path] = ()) -> list[Source]:
    """Expand files and folders into import sources (deterministic order, nothing silently dropped).

    Files under `exclude` (the output library's object folders) are ignored, so a library inside the
    input tree does not import itself.
    """
    sources: list[Source] = []
    excluded = [Path(e).resolve() for e in exclude]
    for given in map(Path, paths):
        if not given.exists():
            sources.append(Source(given, "reject", "", reason=f"{given} does not exist; check the path"))
        elif given.is_file():
            sources.append(_discover_file(given))
        else:
            sources.extend(_discover_folder(given, excluded))
    # Stable order by path (folders may have been given in any order); rejects keep their place too.
    sources.sort(key=lambda s: str(s.path))
    return sources
