"""Content hashes of files, directories and config objects (sha256, hex), and the checked readers.

The readers are the one place where a file simgrasp wrote comes back in: a missing, truncated or
altered file (its content differs from the sha256 its manifest records) becomes a `DamagedFileError`
that names the file and the command that rewrites it, never a bare `BadZipFile` or `JSONDecodeError`.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.core.errors import DamagedFileError


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


def sha256_tree(root: Path, exclude: tuple[str, ...] = ()) -> str:
    """Hash of a directory: relative paths and file contents, in sorted order (names in `exclude` skipped)."""
    root = Path(root)
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if not p.is_file() or p.name in exclude or ".tmp-" in p.name:
            continue
        rel = p.relative_to(root).as_posix()
        h.update(rel.encode() + b"\0" + sha256_file(p).encode() + b"\n")
    return h.hexdigest()


def sha256_json(obj: Any) -> str:
    """Hash of a JSON-serialisable object in canonical form."""
    return sha256_bytes(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode())


# --- checked reads -----------------------------------------------------------------------------------


def _fix(fix: str | None) -> str:
    return f"; {fix}" if fix else ""


def read_checked(
    path: Path, sha256: str | None = None, fix: str | None = None, manifest: str = "its manifest"
) -> bytes:
    """The bytes of `path`, checked against `sha256` when given (a DamagedFileError naming the file and
    `fix`, the command that rewrites it, when missing, unreadable or altered)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise DamagedFileError(f"{p} is missing{_fix(fix)}") from None
    except IsADirectoryError:
        raise DamagedFileError(f"{p} is a directory, not a file{_fix(fix)}") from None
    except OSError as exc:
        raise DamagedFileError(f"{p} cannot be read ({exc.strerror or exc}){_fix(fix)}") from None
    if sha256 is not None and sha256_bytes(data) != sha256:
        raise DamagedFileError(
            f"{p} is damaged: its content ({len(data)} bytes) differs from the sha256 recorded "
            f"in {manifest}{_fix(fix)}"
        )
    return data


def load_npz(
    path: Path,
    sha256: str | None = None,
    fix: str | None = None,
    keys: Sequence[str] | None = None,
    manifest: str = "its manifest",
) -> dict[str, np.ndarray]:
    """The arrays of an `.npz` file (only `keys` when given), never unpickling; damage is a
    DamagedFileError naming the file and `fix`."""
    p = Path(path)
    data = read_checked(p, sha256, fix, manifest)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            if not hasattr(z, "files"):
                raise ValueError("a single .npy array, not an .npz archive")
            names = list(z.files) if keys is None else list(keys)
            missing = [k for k in names if k not in z.files]
            if missing:
                raise KeyError(f"arrays {missing} missing")
            return {k: z[k] for k in names}
    except (zipfile.BadZipFile, ValueError, KeyError, EOFError, OSError, zipfile.LargeZipFile) as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise DamagedFileError(f"{p} is damaged (not a readable .npz archive: {text}){_fix(fix)}") from None


def read_json(path: Path, fix: str | None = None, missing: str | None = None) -> Any:
    """A JSON document; a missing file is a DamagedFileError with `missing` (or `fix`), an unreadable one
    names the file and `fix`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DamagedFileError(f"{p} is missing{_fix(missing or fix)}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DamagedFileError(
            f"{p} cannot be read ({getattr(exc, 'strerror', None) or exc}){_fix(fix)}"
        ) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise DamagedFileError(
            f"{p} is damaged (not valid JSON: {exc.msg} at line {exc.lineno}){_fix(fix)}"
        ) from None
    except RecursionError:
        raise DamagedFileError(f"{p} is damaged (JSON nested too deeply to be simgrasp's){_fix(fix)}") from None
