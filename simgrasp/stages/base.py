"""What every stage shares: the report base class (`to_json`) and the parallel options of batch stages."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal


def json_ready(value: Any) -> Any:
    """`value` with paths as strings, tuples as lists and dataclasses as dicts (JSON-serialisable)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: json_ready(getattr(value, f.name)) for f in dataclasses.fields(value) if f.repr}
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value


@dataclass(frozen=True)
class StageReport:
    """Base of every stage report: frozen, with `to_json()` (fields declared `repr=False` stay out: live
    objects such as planners or whole results documents)."""

    def to_json(self) -> dict[str, Any]:
        out = json_ready(self)
        assert isinstance(out, dict)
        return out


@dataclass(frozen=True)
class ParallelOptions:
    """Where the items of a batch stage run (`simgrasp.runtime.parallel.parallel_map`)."""

    workers: int | None = None
    ("processes (process backend, default 1) or concurrent Ray tasks (default: every CPU of the Ray "
     "instance); what is written does not depend on it")
    backend: Literal["process", "ray"] = "process"
    ("process: a local process pool (default); ray: one Ray task per item, on a local Ray instance or the "
     "cluster at --address (pip install 'simgrasp[ray]'; docs/scale-out.md)")
    address: str | None = None
    ("Ray cluster to use with --backend ray ('auto', HOST:6379 or ray://HOST:10001); default: start a local "
     "instance (loopback only)")

    def worker_count(self) -> int | None:
        """The worker count the stage functions take: 1 for a local pool when not given, None (all) for Ray."""
        if self.workers is None and self.backend == "process":
            return 1
        return self.workers


def elapsed(t0: float) -> float:
    """Seconds since `t0` (time.perf_counter), rounded to milliseconds for reports."""
    import time

    return round(time.perf_counter() - t0, 3)
