"""The learning side's CPU policy: OpenMP's wait policy and torch's thread count, in one place.

Owns `DEFAULT_THREADS`, `DEFAULT_LOADER_WORKERS`, `choose_threads` and `torch_threads`, which every
entry point that trains or infers with torch calls (`simgrasp train`, `simgrasp demo`, the network planner of `simgrasp
evaluate`, `simgrasp.train.fit`, the experiment runner). It lives on the learning side (the
generation side never imports torch, not even inside a function). The wait policy itself is set by the
package root (`simgrasp.runtime.process.apply_defaults`), because OpenMP reads OMP_WAIT_POLICY once, when torch starts:
importing any simgrasp module before torch is enough.

Why (figures: docs/benchmarks.md, "Threads on shared cores"): with OpenMP's default active waiting,
torch's idle worker threads spin, and when other processes share the cores the spinning threads and the
busy ones take turns, so a run collapses instead of slowing down. With PASSIVE waiting and one torch thread
per process (the second core is left to the data-loader worker that builds the next batch) a run
slows down in proportion to the load instead of collapsing. The thread count is the explicit
argument, else SIMGRASP_THREADS, else 1. torch is imported only when a function here is called.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from simgrasp.core.errors import ConfigError

DEFAULT_THREADS = 1
THREADS_ENV = "SIMGRASP_THREADS"
# Processes building the next training batches beside the step (`simgrasp train`, `simgrasp demo`): with
# one torch thread this fills two cores; TrainConfig's own default stays 0 (in-process) for library users.
DEFAULT_LOADER_WORKERS = 1

log = logging.getLogger(__name__)
_warned = False


def choose_threads(threads: int | None = None) -> int:
    """torch threads for a run: `threads` if given, else $SIMGRASP_THREADS, else DEFAULT_THREADS (1)."""
    if threads is None:
        env = os.environ.get(THREADS_ENV, "").strip()
        if not env:
            return DEFAULT_THREADS
        try:
            threads = int(env)
        except ValueError:
            raise ConfigError(f"{THREADS_ENV}={env!r} is not an integer; set it to a thread count, "
                              "e.g. 1") from None
    if int(threads) < 1:
        raise ConfigError(f"torch threads={threads} must be >= 1 (default {DEFAULT_THREADS}, "
                          f"or ${THREADS_ENV})")
    return int(threads)


@contextmanager
def torch_threads(threads: int | None = None) -> Iterator[int]:
    """Run the block with torch's intra-op thread count set by `choose_threads(threads)`; restored after."""
    n = choose_threads(threads)
    _check_wait_policy()
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield n
    finally:
        torch.set_num_threads(before)


def _check_wait_policy() -> None:
    """Warn once when torch started before simgrasp could set OMP_WAIT_POLICY (then it spins)."""
    global _warned
    from simgrasp.runtime import process

    if not _warned and process.TORCH_BEFORE_SIMGRASP and process.WAIT_POLICY_SET_HERE:
        _warned = True
        log.warning("torch was imported before simgrasp, so OMP_WAIT_POLICY=PASSIVE came too late for it; on "
                    "shared cores export OMP_WAIT_POLICY=PASSIVE or import simgrasp first")


DEVICES = ("auto", "cpu", "cuda")


def choose_device(device: str = "cpu") -> str:
    """The torch device a run trains on: "cpu", "cuda" (a ConfigError when torch sees no GPU) or "auto"
    (cuda when torch sees one, else cpu)."""
    if device not in DEVICES:
        raise ConfigError(f"--device {device!r}; choose one of {', '.join(DEVICES)}")
    if device == "cpu":
        return "cpu"
    import torch

    if torch.cuda.is_available():
        return "cuda"
    if device == "cuda":
        raise ConfigError("--device cuda: torch sees no CUDA GPU here; use --device auto or cpu")
    return "cpu"


def autocast(device: str) -> Any:
    """Mixed precision for a training step on `device`: bfloat16 autocast on CUDA (no loss scaling needed,
    its exponent range is float32's), nothing on the CPU (float32 throughout, deterministic)."""
    if device != "cuda":
        return contextlib.nullcontext()
    import torch

    return torch.autocast(device_type="cuda", dtype=torch.bfloat16)
