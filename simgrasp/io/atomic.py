"""Atomic file and directory writes, directory replacement with recovery, and the crash-point hook.

Files: written to a temporary sibling (`NAME.tmp-XXXX`), flushed and fsynced, renamed over the target,
then the parent directory is fsynced; a reader sees the old complete file or the new one, never a mix.

Directories (scene shards, overlays, library objects, whole libraries) are built under a temporary
sibling name and moved into place by `replace_directory`:

* no target yet: one rename;
* a target: the two are exchanged in one step (Linux `renameat2(RENAME_EXCHANGE)`), so the target name
  always holds a complete version; the old one, now under the temporary name, is removed, or kept as
  `NAME.tmp-old` (`keep_backup`) until the caller's manifest names the new one. Where the exchange is
  not supported the old version is renamed to `NAME.tmp-old` first and the new one put in its place.

Every version of a destination lives beside it under `NAME.tmp-*`, so after a kill at any line
`recover_directory` finds them: without a manifest the target wins, or `NAME.tmp-old` when the target
is missing; with the file table of the caller's manifest (`expected`) the version whose files match it
wins. Everything else under `NAME.tmp-*` is removed. Writers run recovery (under their output lock,
`simgrasp.io.lock`) before they write.

`crash_point(name)` is the fault-injection hook of the tests in `tests/fault`: when the environment
variable SIMGRASP_CRASH_AT names the point (`name` or `name@N`, the N-th pass), the process exits at
once with status 86, as a kill there would leave it.
"""

from __future__ import annotations

import ctypes
import errno
import io
import json
import os
import secrets
import shutil
import sys
import tempfile
import zipfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.io.lock import check_fences

TMP_MARK = ".tmp-"
BACKUP_SUFFIX = TMP_MARK + "old"
CRASH_ENV = "SIMGRASP_CRASH_AT"
CRASH_EXIT_CODE = 86
# The two-step writes of simgrasp, by the name `crash_point` knows them (docs/reliability.md).
CRASH_POINTS = {
    "file:before-rename": "a file's temporary is complete and fsynced, the rename not done",
    "directory:before-replace": "a directory is complete under its temporary name, not yet in place",
    "replace:exchanged": "the new directory is in place, the old one still under the temporary name",
    "replace:moved-aside": "(no exchange) the old directory is NAME.tmp-old, the new one not yet in place",
    "replace:installed": "(no exchange) the new directory is in place, NAME.tmp-old not yet removed",
    "replace:backup-kept": "the new directory is in place, the old one kept as NAME.tmp-old",
    "labels:json-written": "labels.json of a scene is written, labels.npz not yet",
    "import:installed": "an imported object is in place, the library manifest not yet rewritten",
}
_UMASK = os.umask(0)
os.umask(_UMASK)
_hits: dict[str, int] = {}


def crash_point(name: str) -> None:
    """Exit at once (status 86, no cleanup) when $SIMGRASP_CRASH_AT is `name` or `name@N` (N-th pass)."""
    spec = os.environ.get(CRASH_ENV)
    if not spec:
        return
    want, _, nth = spec.partition("@")
    if want != name:
        return
    _hits[name] = _hits.get(name, 0) + 1
    if _hits[name] >= int(nth or 1):
        os._exit(CRASH_EXIT_CODE)


def fsync_dir(path: Path) -> None:
    """Make the entries of a directory (renames, new files) durable; a no-op where refused."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some filesystems do not fsync directories
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write `data` to `path` atomically (temp file in the same directory, fsync, rename, fsync dir)."""
    path = Path(path)
    check_fences()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + TMP_MARK, dir=path.parent)
    try:
        # mkstemp creates 0600 files; give the usual permissions (0666 less the umask).
        os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        crash_point("file:before-rename")
        check_fences()
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename is None and exc.errno is not None:
            raise OSError(exc.errno, exc.strerror, str(path)) from None  # name the file the error is about
        raise
    fsync_dir(path.parent)


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def canonical_json(obj: Any) -> str:
    """Deterministic JSON text (sorted keys, fixed separators, trailing newline)."""
    return json.dumps(obj, sort_keys=True, indent=2, ensure_ascii=False, allow_nan=False) + "\n"


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, canonical_json(obj))


def atomic_save_npy(path: Path, array: np.ndarray) -> None:
    buf = io.BytesIO()
    np.save(buf, np.asarray(array), allow_pickle=False)
    atomic_write_bytes(path, buf.getvalue())


def atomic_save_npz(path: Path, **arrays: np.ndarray) -> None:
    """Write an uncompressed `.npz` atomically; byte-identical for identical arrays.

    numpy's zip writer stamps entries with a fixed date, so the bytes depend only on the arrays.
    """
    buf = io.BytesIO()
    # Values typed Any: numpy's stub would match a **dict of arrays against savez's `allow_pickle: bool`.
    named: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}
    np.savez(buf, **named)
    atomic_write_bytes(path, buf.getvalue())


def npz_bytes(arrays: dict[str, np.ndarray], compresslevel: int = 1) -> bytes:
    """Deterministic compressed `.npz` bytes (`np.load` reads them).

    Written like `np.savez_compressed` (zip entries carry zipfile's fixed 1980 date, so the bytes depend
    only on the arrays) but at deflate level 1 by default: compression dominated the write time of scene
    shards and overlays (figures: docs/benchmarks.md, "Scenes" and "Corruption").
    """
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=compresslevel) as zf:
        for name, a in arrays.items():
            with zf.open(name + ".npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(a), allow_pickle=False)
    return buf.getvalue()


def atomic_save_npz_compressed(path: Path, **arrays: np.ndarray) -> None:
    atomic_write_bytes(path, npz_bytes(arrays))


@contextmanager
def atomic_directory(path: Path, keep_backup: bool = False) -> Iterator[Path]:
    """Build a directory under a temporary name and move it to `path` when the block succeeds.

    An existing `path` is replaced (`replace_directory`; `keep_backup` keeps the old one as
    `NAME.tmp-old`). On error the temporary directory is removed; after a kill `recover_directory`
    cleans up.
    """
    path = Path(path)
    check_fences()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=path.name + TMP_MARK, dir=path.parent))
    os.chmod(tmp, 0o777 & ~_UMASK)
    try:
        yield tmp
        for root, _dirs, files in os.walk(tmp):
            for name in files:
                with open(os.path.join(root, name), "rb") as f:
                    os.fsync(f.fileno())
            fsync_dir(Path(root))
        crash_point("directory:before-replace")
        replace_directory(tmp, path, keep_backup=keep_backup)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


# --- replacing and recovering directories --------------------------------------------------------------

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100
_NO_EXCHANGE = {errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV}


def _exchange(a: Path, b: Path) -> bool:
    """Swap the entries `a` and `b` in one step; False where this system or filesystem cannot."""
    if not sys.platform.startswith("linux") or os.environ.get("SIMGRASP_NO_RENAME_EXCHANGE"):
        return False
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    if fn(_AT_FDCWD, os.fsencode(str(a)), _AT_FDCWD, os.fsencode(str(b)), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in _NO_EXCHANGE:
        return False
    raise OSError(err, os.strerror(err), str(b))


def backup_path(dest: Path) -> Path:
    """Where `replace_directory` keeps the previous version of `dest` (`NAME.tmp-old`)."""
    dest = Path(dest)
    return dest.with_name(dest.name + BACKUP_SUFFIX)


def base_name(path: Path) -> str:
    """The destination a temporary belongs to: `scene_00001` for `scene_00001.tmp-old`."""
    return Path(path).name.split(TMP_MARK, 1)[0]


def _sibling_temp(dest: Path, tag: str) -> Path:
    return dest.with_name(f"{dest.name}{TMP_MARK}{tag}-{secrets.token_hex(4)}")


def _remove(path: Path) -> None:
    """Delete a temporary: renamed to a `.tmp-del-` name first, so a half-deleted tree is never taken
    for a version."""
    path = Path(path)
    if not os.path.lexists(path):
        return
    if path.is_dir() and not path.is_symlink():
        trash = (
            path
            if TMP_MARK + "del-" in path.name
            else _sibling_temp(Path(path.parent) / base_name(path), "del")
        )
        if trash != path:
            os.replace(path, trash)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def replace_directory(staged: Path, dest: Path, keep_backup: bool = False) -> Path | None:
    """Move the finished directory `staged` to `dest`; `dest`'s name always holds a complete version.

    keep_backup: keep the old version as `NAME.tmp-old` (returned) until the caller's manifest names
    the new one; `recover_directory(dest, expected)` then picks the version the manifest names.
    """
    staged, dest = Path(staged), Path(dest)
    check_fences()  # a distributed run's task whose driver died stops here
    if staged.parent.resolve() != dest.parent.resolve():
        # Every version of a destination stays beside it, where recovery looks.
        sib = _sibling_temp(dest, "new")
        os.replace(staged, sib)
        staged = sib
    backup = backup_path(dest)
    if not os.path.lexists(dest):
        os.replace(staged, dest)
        fsync_dir(dest.parent)
        return None
    if _exchange(staged, dest):
        crash_point("replace:exchanged")
        old = staged
    else:
        _remove(backup)
        os.replace(dest, backup)
        crash_point("replace:moved-aside")
        os.replace(staged, dest)
        crash_point("replace:installed")
        old = backup
    fsync_dir(dest.parent)
    if not keep_backup:
        _remove(old)
        return None
    if old != backup:
        _remove(backup)
        os.replace(old, backup)
        fsync_dir(dest.parent)
    crash_point("replace:backup-kept")
    return backup


def verify_tree(root: Path, expected: Mapping[str, str]) -> list[str]:
    """Relative paths of `expected` ({relpath: sha256}) whose file under `root` is missing or differs."""
    from simgrasp.core.errors import InputError
    from simgrasp.io.hashing import sha256_file
    from simgrasp.io.paths import inside

    root = Path(root)
    bad = []
    for rel, digest in sorted(expected.items()):
        try:
            p = inside(root, rel, "manifest")
        except InputError:
            bad.append(rel)  # a name outside the folder is never read: the version does not match
            continue
        if not p.is_file() or sha256_file(p) != digest:
            bad.append(rel)
    return bad


def temporaries_of(dest: Path) -> list[Path]:
    """The `NAME.tmp-*` entries beside `dest`, sorted (`NAME.tmp-old` first)."""
    dest = Path(dest)
    if not dest.parent.is_dir():
        return []
    prefix = dest.name + TMP_MARK
    found = [p for p in dest.parent.iterdir() if p.name.startswith(prefix)]
    return sorted(found, key=lambda p: (p.name != dest.name + BACKUP_SUFFIX, p.name))


def recover_directory(dest: Path, expected: Mapping[str, str] | None = None) -> str | None:
    """Bring `dest` back to a complete version after a killed write; remove its other temporaries.

    expected: {path inside dest: sha256} of the version the caller's manifest names; the version beside
    `dest` whose files all match it is put in place. Without it (or when none matches) `dest` is kept,
    or restored from `NAME.tmp-old` when missing. Returns what was restored, or None.
    """
    dest = Path(dest)
    temps = temporaries_of(dest)
    if not temps:
        return None
    action = None
    present = os.path.lexists(dest)
    if expected and (not present or verify_tree(dest, expected)):
        for cand in temps:
            if cand.is_dir() and TMP_MARK + "del-" not in cand.name and not verify_tree(cand, expected):
                if present:
                    aside = _sibling_temp(dest, "del")
                    os.replace(dest, aside)
                    temps.append(aside)
                os.replace(cand, dest)
                temps.remove(cand)
                action = f"{dest} restored from {cand.name} (the version its manifest names)"
                present = True
                break
    backup = backup_path(dest)
    if not present and backup in temps and backup.is_dir():
        os.replace(backup, dest)
        temps.remove(backup)
        action = f"{dest} restored from {backup.name}"
    for p in temps:
        _remove(p)
    fsync_dir(dest.parent)
    return action


def recover_directories(parent: Path, files: Mapping[str, str] | None = None) -> list[str]:
    """`recover_directory` for every destination in `parent` that has temporaries.

    files: a manifest's file table {"NAME/relpath": sha256} (e.g. a library's); each NAME's entries are
    its `expected`. Returns the restorations made.
    """
    parent = Path(parent)
    if not parent.is_dir():
        return []
    names = sorted({base_name(p) for p in parent.iterdir() if TMP_MARK in p.name})
    actions = []
    for name in names:
        expected = None
        if files:
            pre = name + "/"
            expected = {k[len(pre) :]: v for k, v in files.items() if k.startswith(pre)} or None
        done = recover_directory(parent / name, expected)
        if done:
            actions.append(done)
    return actions


def recover_library(root: Path, manifest: str = "manifest.json") -> list[str]:
    """`recover_directories` for a folder of directories indexed by a JSON manifest whose "files" table
    ({"NAME/relpath": sha256}) names the current version of each (an object library): after a killed
    replacement the version the manifest names is put back. Returns the restorations made."""
    root = Path(root)
    files = None
    try:
        doc = json.loads((root / manifest).read_text())
        files = doc.get("files") if isinstance(doc, dict) else None
    except (OSError, ValueError):
        files = None  # no or unreadable manifest: plain recovery (the caller reports the manifest)
    return recover_directories(root, files if isinstance(files, dict) else None)


def is_temporary(path: Path) -> bool:
    """True for the temporary files/directories the atomic writers leave behind when killed."""
    return TMP_MARK in Path(path).name


def remove_temporaries(directory: Path) -> int:
    """Recover and clean the leftovers of killed writes directly inside `directory`; returns how many
    temporaries there were (a `NAME.tmp-old` whose NAME is missing is restored, not deleted). A lock
    file no live process holds is removed too."""
    from simgrasp.io.lock import remove_stale_lock

    directory = Path(directory)
    if not directory.is_dir():
        return 0
    n = sum(1 for p in directory.iterdir() if is_temporary(p))
    if n:
        recover_directories(directory)
    remove_stale_lock(directory)  # a killed run's lock file (not counted: it holds no data)
    return n
