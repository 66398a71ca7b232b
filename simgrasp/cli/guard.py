"""The one error path of the command line, and the output guard every writing command runs first.

`run_guarded(command, fn, outputs, debug)` is what `simgrasp.cli.main` (and any later front end) calls:

* before `fn` does any work, every output of the command is checked (`simgrasp.io.lock.check_destination`:
  created, written and fsynced once) and every output folder is locked (`simgrasp.io.lock.output_lock`),
  so an unwritable or busy destination is a one-line error at once, not after minutes of work;
* any error a user can cause ends as one line on stderr, `simgrasp COMMAND: error: ...`, and a
  non-zero exit: `SimgraspError` (the message names the input and the fix), `OSError` (the path, the
  reason and what to do), a dead worker process, memory; anything else is reported as an internal
  error in one line too. `--debug` (or SIMGRASP_DEBUG=1) shows the traceback instead.

Exit codes: 0 done, 1 done with failed items (the command's own report), 2 an error the user can fix,
70 an internal error, 130 interrupted.
"""

from __future__ import annotations

import errno
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simgrasp.core.errors import SimgraspError

DEBUG_ENV = "SIMGRASP_DEBUG"
EXIT_USER_ERROR = 2
EXIT_INTERNAL = 70
EXIT_INTERRUPTED = 130


@dataclass(frozen=True)
class Output:
    """One output of a command: where it is (a function of the parsed arguments) and how it is written.

    kind: "dir" a folder written in place (checked, created and locked); "dataset" an existing input
    folder the command writes into (locked only if it exists: a missing one is the command's own error);
    "whole" a folder replaced as a whole (checked and locked beside it); "file" a file written atomically
    (checked only). flag: the option named in messages.
    """

    path: Callable[[Any], Path | None]  # of the parsed command (its dataclass instance)
    kind: str
    flag: str


@contextmanager
def _created_dir(path: Path) -> Iterator[None]:
    """Remove `path` again if this guard created it and the command left it empty (a failed command
    leaves no empty output folder behind)."""
    existed = path.exists()
    try:
        yield
    finally:
        if not existed:
            try:
                path.rmdir()
            except OSError:
                pass


@contextmanager
def guard_outputs(outputs: Sequence[Output], args: Any) -> Iterator[None]:
    """Check every output and hold the locks of the output folders for the block."""
    from simgrasp.io.lock import check_destination, output_lock

    with ExitStack() as stack:
        for out in outputs:
            p = out.path(args)
            if p is None:
                continue
            p = Path(p)
            if out.kind == "file":
                check_destination(p, out.flag, directory=False)
            elif out.kind == "dataset":
                if p.is_dir():
                    stack.enter_context(output_lock(p, out.flag))
            elif out.kind == "whole":
                if out.flag == "--name" and not p.parent.parent.is_dir():
                    continue  # the dataset does not exist: the command says so
                stack.enter_context(output_lock(p, out.flag, beside=True))
            else:
                stack.enter_context(_created_dir(p))
                stack.enter_context(output_lock(p, out.flag))
        yield


_OS_HINTS = {
    errno.ENOSPC: "free some space or choose another location",
    errno.EDQUOT: "free some space or choose another location",
    errno.EROFS: "choose a writable location",
    errno.EACCES: "check its permissions or choose another location",
    errno.EPERM: "check its permissions or choose another location",
    errno.ENOENT: "check the path",
    errno.ENOTDIR: "a part of the path is a file, not a folder; check the path",
    errno.EISDIR: "it is a folder; pass a file",
    errno.EEXIST: "it already exists; choose another path",
    errno.ENAMETOOLONG: "use a shorter path",
    errno.EMFILE: "raise the open-file limit (ulimit -n) or use fewer workers",
}


def describe_error(exc: BaseException) -> tuple[str, int]:
    """(one-line message, exit code) for an exception that ended a command."""
    from concurrent.futures.process import BrokenProcessPool

    if isinstance(exc, SimgraspError):
        return _one_line(_unwrapped(str(exc))), EXIT_USER_ERROR
    if isinstance(exc, OSError) and exc.errno is not None:
        where = exc.filename if exc.filename is not None else "a file"
        if exc.filename2 is not None:
            where = f"{exc.filename} -> {exc.filename2}"
        hint = _OS_HINTS.get(exc.errno, "check the path and rerun")
        text = (
            f"{where}: {exc.strerror or exc}; {hint} (a rerun of the same command resumes where it stopped)"
        )
        return _one_line(text), EXIT_USER_ERROR
    if isinstance(exc, BrokenProcessPool):
        return (
            "a worker process died (killed, or out of memory); rerun the same command to resume, with fewer "
            "--workers if memory is short"
        ), EXIT_USER_ERROR
    if isinstance(exc, MemoryError):
        return "out of memory; use fewer --workers or smaller inputs, then rerun to resume", EXIT_USER_ERROR
    text = _one_line(f"{type(exc).__name__}: {exc}")
    return (
        f"internal error ({text}); rerun with --debug (or {DEBUG_ENV}=1) for the traceback and report it",
        EXIT_INTERNAL,
    )


def _unwrapped(text: str) -> str:
    """The original message of an error re-raised from a worker (torch's DataLoader puts the worker's
    traceback into the message: "Caught X in DataLoader worker process 0. Original Traceback ...")."""
    if "Original Traceback" not in text:
        return text
    last = [ln for ln in text.strip().splitlines() if ln.strip()][-1]
    head, sep, rest = last.partition(": ")
    return rest if sep and " " not in head else last


def _one_line(text: str, limit: int = 600) -> str:
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else flat[: limit - 3] + "..."


def debug_requested(flag: bool = False) -> bool:
    return bool(flag) or os.environ.get(DEBUG_ENV, "").strip() not in ("", "0", "false", "no")


def run_guarded(
    command: str,
    fn: Callable[[], int | None],
    outputs: Sequence[Output] = (),
    args: Any = None,
    debug: bool = False,
) -> int:
    """Run one command: outputs checked and locked first, every failure one line on stderr (see the
    module docstring); returns the exit code."""
    debug = debug_requested(debug)
    try:
        with guard_outputs(outputs, args):
            rc = fn()
        return int(rc or 0)
    except KeyboardInterrupt:
        print(f"simgrasp {command}: interrupted; rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SystemExit:
        raise
    except BaseException as exc:
        if debug:
            raise
        msg, code = describe_error(exc)
        print(f"simgrasp {command}: error: {msg}", file=sys.stderr)
        return code
