"""One exclusive lock per output, and the destination check every writing command runs first.

    with output_lock(out):            # a folder written in place: the lock is OUT/.simgrasp.lock
        ...
    with output_lock(path, beside=True):   # a file or a folder replaced whole: .NAME.simgrasp.lock beside it
        ...

The lock is `fcntl.flock` on the lock file, so the kernel releases it when its process dies: a lock
left by a killed run is taken over by the next one (the file names the previous holder, and the
take-over is logged). A second writer gets an `OutputLockedError` at once, one line naming the
holder's PID and command. Locks are re-entrant within a process (`generate` holds its dataset's lock
while the scenes and labels stages take it again). The lock file is removed on release; the inode is
checked after locking, so a holder that removes the file while another process opens it never gives
two holders.

`check_destination(path)` creates the folder (or a file's parent) and writes, fsyncs and removes a
probe file, so a read-only, full or impossible destination is a one-line `DestinationError` before
any long work starts, not an `OSError` at its end. A lock file left by a killed run is removed by the
next writer's sweep (`simgrasp.io.atomic.remove_temporaries` calls `remove_stale_lock`).
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import socket
import sys
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

from simgrasp.core.errors import DestinationError, OutputLockedError, OutputLockLostError
from simgrasp.runtime.parallel import register_task_context

log = logging.getLogger(__name__)

LOCK_NAME = ".simgrasp.lock"
_HELD: dict[str, list[int]] = {}  # realpath of a lock file -> [fd, depth]
_TOKENS: dict[str, str] = {}  # realpath of a lock file this process holds -> the token written into it
_FENCES: dict[str, str] = {}  # in a distributed run's worker: lock file -> token of the driver that holds it


def lock_file(path: Path, beside: bool = False) -> Path:
    """The lock file of output `path`: inside a folder, or beside a file / a replaced-whole folder."""
    path = Path(os.path.abspath(path))
    return path.parent / f".{path.name}{LOCK_NAME}" if beside else path / LOCK_NAME


def _describe_os_error(exc: OSError) -> str:
    return exc.strerror or str(exc)


def check_destination(path: Path, what: str = "output", directory: bool = True) -> Path:
    """Make sure `path` (a folder, or a file when `directory` is False) can be written; returns it.

    Creates the folder (or the file's parent folder). A DestinationError names `what`, the path and
    the reason (read-only, no space, not a directory, permission).
    """
    path = Path(path)
    folder = path if directory else path.parent
    if directory and path.exists() and not path.is_dir():
        raise DestinationError(
            f"{what} {path} is a file, not a folder; pass a folder path (or remove the file)"
        )
    if not directory and path.is_dir():
        raise DestinationError(f"{what} {path} is a folder; pass a file path")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise DestinationError(
            f"{what} {path}: {_first_file(folder)} is a file, not a folder; choose another path"
        ) from None
    except OSError as exc:
        raise DestinationError(
            f"cannot create {what} {folder}: {_describe_os_error(exc)}; choose a writable location"
        ) from None
    probe = folder / f".simgrasp-probe-{os.getpid()}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            os.write(fd, b"simgrasp write probe\n")
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        raise DestinationError(
            f"cannot write to {what} {folder}: {_describe_os_error(exc)}; choose a writable "
            "location with free space"
        ) from None
    finally:
        try:
            os.unlink(probe)
        except OSError:
            pass
    return path


def _first_file(folder: Path) -> Path:
    p = Path(os.path.abspath(folder))
    for q in [p, *p.parents]:
        if q.exists() and not q.is_dir():
            return q
    return p


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _holder(fd: int) -> dict[str, Any]:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        doc: dict[str, Any] = json.loads(os.read(fd, 4096).decode() or "{}")
        return doc
    except (OSError, ValueError):
        return {}


def _flock_briefly_retried(fd: int) -> None:
    """flock LOCK_EX, retried for a moment: a distributed run's worker checks a lock by taking it shared
    for an instant (`check_fences`), which must not look like a second writer."""
    for attempt in range(20):
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            if attempt == 19:
                raise
            time.sleep(0.01)


def _open_locked(path: Path, lf: Path, what: str) -> int:
    """Open and flock `lf` (retrying if a releasing holder unlinked it meanwhile); returns the fd."""
    while True:
        try:
            fd = os.open(lf, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise DestinationError(
                f"cannot write to {what} {path}: {_describe_os_error(exc)}; choose a writable location"
            ) from None
        try:
            _flock_briefly_retried(fd)
        except BlockingIOError:
            info = _holder(fd)
            os.close(fd)
            pid = info.get("pid", "?")
            cmd = info.get("command") or "simgrasp"
            raise OutputLockedError(
                f"{what} {path} is being written by another process (PID {pid}: {cmd}); wait for it to "
                "finish or choose another output"
            ) from None
        except OSError as exc:
            os.close(fd)
            raise DestinationError(f"cannot lock {what} {path}: {_describe_os_error(exc)}") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lf).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the previous holder removed the file after we opened it: lock the new one


@contextmanager
def output_lock(path: str | Path, what: str = "output", beside: bool = False) -> Iterator[Path]:
    """Hold the exclusive lock of output `path` for the block (see the module docstring).

    Creates the folder (`beside`: its parent). An OutputLockedError when another live process holds
    it; a DestinationError when it cannot be created or written. Yields the lock file's path.
    """
    path = Path(path)
    lf = lock_file(path, beside)
    key = os.path.realpath(lf)
    held = _HELD.get(key)
    if held is not None:
        held[1] += 1
        try:
            yield lf
        finally:
            held[1] -= 1
        return
    check_destination(lf.parent, what if not beside else f"folder of {what}")
    fd = _open_locked(path, lf, what)
    previous = _holder(fd)
    pid = previous.get("pid")
    if isinstance(pid, int) and pid != os.getpid():
        state = "not running" if not _alive(pid) else "its lock released"
        log.info("%s: took over the lock left by PID %s (%s)", path, pid, state)
    token = uuid.uuid4().hex
    doc = {
        "pid": os.getpid(),
        "token": token,
        "command": " ".join(os.path.basename(a) if i == 0 else a for i, a in enumerate(sys.argv))[:300],
        "host": socket.gethostname(),
        "since": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    try:
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, (json.dumps(doc) + "\n").encode())
        os.fsync(fd)
    except OSError as exc:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
        raise DestinationError(
            f"cannot write to {what} {path}: {_describe_os_error(exc)}; choose a writable "
            "location with free space"
        ) from None
    _HELD[key] = [fd, 1]
    _TOKENS[key] = token
    try:
        yield lf
    finally:
        del _HELD[key]
        _TOKENS.pop(key, None)
        try:
            os.unlink(lf)
        except OSError:
            pass
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def remove_stale_lock(folder: Path) -> bool:
    """Remove `folder`'s lock file if no live process holds it (a killed run's); True if removed.

    Safe against a process that is just taking the lock: it rechecks the inode after locking and
    retries on a new file (see `_open_locked`).
    """
    lf = Path(folder) / LOCK_NAME
    try:
        fd = os.open(lf, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False  # held (by another process, or by this one through another descriptor)
        try:
            if os.fstat(fd).st_ino != os.stat(lf).st_ino:
                return False
            os.unlink(lf)
            return True
        except OSError:
            return False
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def is_locked(path: str | Path, beside: bool = False) -> int | None:
    """PID of the live process holding the lock of `path`, or None when it is free (for status output)."""
    lf = lock_file(Path(path), beside)
    try:
        fd = os.open(lf, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _holder(fd).get("pid")
            return int(pid) if isinstance(pid, int) else -1
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


# --- fences: a distributed run's workers write only while their driver holds the lock ------------------


def held_tokens() -> dict[str, str]:
    """{lock file: token} of every output lock this process holds (what a remote task checks)."""
    return dict(_TOKENS)


def install_fences(tokens: dict[str, str]) -> None:
    """In a worker of a distributed run: write only while the driver still holds these locks (checked now
    and by `check_fences` before every rename of the atomic writers)."""
    _FENCES.clear()
    _FENCES.update({k: v for k, v in tokens.items() if k not in _TOKENS})
    check_fences()


def check_fences() -> None:
    """An OutputLockLostError if a lock this worker's driver held is released (its process died: the
    kernel released the flock) or taken by another run (another token); a no-op outside such workers."""
    for lf, token in _FENCES.items():
        try:
            fd = os.open(lf, os.O_RDONLY | os.O_CLOEXEC)
        except OSError:
            _lost(lf, "its lock file is gone")
        try:
            holder = _holder(fd)
            if holder.get("token") != token:
                _lost(lf, "another run holds its lock now")
            if holder.get("host") != socket.gethostname():
                continue  # flock may not reach across hosts (network filesystems): the token check only
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                continue  # held exclusively: the driver is alive
            fcntl.flock(fd, fcntl.LOCK_UN)
            _lost(lf, "no process holds its lock (the driver died)")
        finally:
            os.close(fd)


def _lost(lf: str, why: str) -> NoReturn:
    out = Path(lf).parent if Path(lf).name == LOCK_NAME else Path(lf)
    raise OutputLockLostError(f"the run writing {out} is gone ({why}); this task stops without writing; rerun "
                              "the command to resume")


register_task_context(held_tokens, install_fences)
