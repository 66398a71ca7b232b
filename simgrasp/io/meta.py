"""Artifact metadata: every artifact on disk carries schema version, resolved config, package
versions, seed and the hash of its parent artifact (docs/design.md §3)."""

from __future__ import annotations

import dataclasses
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

SCHEMA_VERSION = 1

_TRACKED_PACKAGES = ("simgrasp", "numpy", "scipy", "mujoco", "trimesh", "python-fcl", "coacd", "open3d", "torch")


def package_versions(packages: tuple[str, ...] = _TRACKED_PACKAGES) -> dict[str, str]:
    """Installed versions of the packages that can change simgrasp's outputs."""
    out = {"python": platform.python_version()}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not-installed"
    return out


def config_to_dict(config: Any) -> Any:
    """A JSON-ready dict of a (frozen) config dataclass, recursively; Paths become strings."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {f.name: config_to_dict(getattr(config, f.name)) for f in dataclasses.fields(config)}
    if isinstance(config, dict):
        return {str(k): config_to_dict(v) for k, v in config.items()}
    if isinstance(config, (list, tuple)):
        return [config_to_dict(v) for v in config]
    if isinstance(config, Path):
        return str(config)
    return config


def artifact_meta(
    kind: str,
    config: Any,
    seed: int | None,
    parent_hash: str | None,
    schema_version: int = SCHEMA_VERSION,
    **extra: Any,
) -> dict[str, Any]:
    """The metadata block every artifact writes (kind names what it is: dataset, overlay, ...).

    It holds no timestamps or host names, so identical inputs give identical bytes.
    """
    meta = {
        "kind": kind,
        "schema_version": schema_version,
        "config": config_to_dict(config),
        "seed": seed,
        "parent_hash": parent_hash,
        "versions": package_versions(),
    }
    meta.update(extra)
    return meta
