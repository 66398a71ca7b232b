"""Paths that come out of files: the one check that a name read from a manifest, scene, export or dump
file stays inside the folder it is relative to.

A library manifest, a shard.json, an export's `simgrasp_export.json` or a dump folder is data a user may
have been handed; a name in it such as `/etc/passwd`, `../outside/x` or a symlink pointing out of the
folder would make a reader read (and an exporter copy) a file the data has no business naming.
`inside(root, name, what)` is the only way such a name becomes a path: it refuses absolute names, `..`
parts, empty names and names whose resolved location (symlinks followed) leaves `root`, with one
`InputError` that names the file it came from.
"""

from __future__ import annotations

import os
from pathlib import Path, PurePosixPath

from simgrasp.core.errors import InputError


def inside(root: str | Path, name: object, what: str, fix: str | None = None) -> Path:
    """`root / name`, refused (an InputError naming `what`, the file the name comes from) unless `name` is a
    relative path without `..` whose resolved location (symlinks followed) stays under `root`."""
    hint = f"; {fix}" if fix else "; a name in it must be a relative path inside its folder"
    if not isinstance(name, str) or not name or "\0" in name:
        raise InputError(f"{what}: {name!r} is not a file name{hint}")
    pure = PurePosixPath(name)
    if pure.is_absolute() or name.startswith("\\") or (len(name) > 1 and name[1] == ":"):
        raise InputError(f"{what}: {name!r} is an absolute path, outside {root}{hint}")
    if ".." in pure.parts:
        raise InputError(f"{what}: {name!r} leaves {root} (a '..' part){hint}")
    base = Path(root)
    path = base / pure
    real_root = os.path.realpath(base)
    real = os.path.realpath(path)
    if real != real_root and not real.startswith(real_root.rstrip(os.sep) + os.sep):
        raise InputError(f"{what}: {name!r} resolves to {real}, outside {root} (a symbolic link){hint}")
    return path


def safe_name(name: object, what: str) -> str:
    """`name` if it is one plain path component (no separator, not `.` or `..`), else an InputError."""
    if not isinstance(name, str) or not name or name in (".", "..") or "/" in name or "\\" in name \
            or "\0" in name:
        raise InputError(f"{what}: {name!r} is not a plain file or folder name")
    return name
