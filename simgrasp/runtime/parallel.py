"""One parallel map for the batch stages (scenes, labels, import, experiments), on two backends.

`parallel_map(fn, items, workers=..., backend="process" | "ray", address=None, initializer=...)`
calls `fn(item)` for every item and yields the results **as they complete**, with a bounded number of
items in flight, so an error or an interrupt cancels little work and memory stays flat:

* `process` (the default): a local pool whose workers start clean (forkserver, else spawn: no
  inherited MuJoCo, GL or OpenMP state); `workers=1` runs inline in this process.
* `ray`: every item is one Ray task. `address=None` starts a local Ray instance (loopback only, no
  dashboard) sized to `workers`; otherwise it connects to the cluster at `address` (`"auto"`,
  `"HOST:6379"` or `"ray://HOST:10001"`). A task whose worker process dies is re-run (`retries`);
  an exception raised by `fn` is not retried and is re-raised here, as the pool does.

simgrasp keeps no scheduler of its own: placement, retries and the cluster's size are Ray's. The
stages' items are seeded per item and each writes its own output with the atomic writers of
`simgrasp.io` (or returns bytes that the caller writes), so the bytes on disk do not depend on the
backend, the worker count or the order items finish in. `initializer(*initargs)` runs once per worker
process before its first item (for Ray: once per worker process and map), to load a library or a
config once rather than per item; `initargs` travel once (Ray's object store), not per item.

Ray is an optional dependency (`pip install simgrasp[ray]`) imported only when the backend is used.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import uuid
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from typing import Any, TypeVar

from simgrasp.core.errors import ConfigError
from simgrasp.runtime.ranges import LIMITS

T = TypeVar("T")
R = TypeVar("R")

BACKENDS = ("process", "ray")
# Local Ray instance: the object store only carries configs and small results (the stages write their
# own files), so a small one keeps a 2-core, shared machine's memory free.
RAY_LOCAL_OBJECT_STORE_BYTES = 256 * 1024**2
# Ray gives its raylet a fixed 30 s to register; a machine under heavy load can miss that once.
LOCAL_START_ATTEMPTS = 3


def process_pool(workers: int, initializer: Callable[..., Any] | None = None,
                 initargs: tuple[Any, ...] = ()) -> ProcessPoolExecutor:
    """A pool whose workers start clean (forkserver, else spawn): no inherited MuJoCo or GL state."""
    ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=initializer, initargs=initargs)


def imap_bounded(pool: Executor, fn: Callable[[T], R], items: Iterable[T], max_in_flight: int) -> Iterator[R]:
    """`fn(item)` for every item on `pool`, yielded as they complete, at most `max_in_flight` at once."""
    it = iter(items)
    pending = set()
    for item in it:
        pending.add(pool.submit(fn, item))
        if len(pending) >= max_in_flight:
            break
    while pending:
        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
        for f in finished:
            yield f.result()
            for item in it:  # refill one slot per finished item
                pending.add(pool.submit(fn, item))
                break


def check_backend(backend: str, workers: int | None, address: str | None) -> None:
    """Raise ConfigError (one line, naming the flag) for a backend / workers / address that cannot run."""
    if backend not in BACKENDS:
        raise ConfigError(f"--backend {backend!r}: choose one of {', '.join(BACKENDS)}")
    if workers is not None and not 1 <= workers <= LIMITS["workers"]:
        raise ConfigError(f"--workers must be in [1, {LIMITS['workers']}], got {workers}")
    if address is not None and backend != "ray":
        raise ConfigError("--address is only used with --backend ray; add --backend ray or drop --address")


def parallel_map(
    fn: Callable[[T], R],
    items: Iterable[T],
    *,
    workers: int | None = 1,
    backend: str = "process",
    address: str | None = None,
    initializer: Callable[..., Any] | None = None,
    initargs: tuple[Any, ...] = (),
    max_in_flight: int | None = None,
    cpus_per_item: float = 1.0,
    retries: int = 3,
) -> Iterator[R]:
    """`fn(item)` for every item, yielded in completion order (see the module docstring).

    `workers`: processes (process backend; None = 1) or concurrent tasks (Ray; None = every CPU of the
    instance or cluster). `max_in_flight`: items submitted but not yet yielded (default 2 x workers).
    `cpus_per_item`: CPUs Ray reserves per task (a labels task with 2 trial threads asks for 2).
    `fn`, `initializer` and the items must be picklable (module-level functions).
    """
    check_backend(backend, workers, address)
    if backend == "ray":
        yield from _ray_map(fn, items, workers, address, initializer, initargs, max_in_flight, cpus_per_item,
                            retries)
        return
    n = 1 if workers is None else int(workers)
    if n == 1:
        if initializer is not None:
            initializer(*initargs)
        for item in items:
            yield fn(item)
        return
    with process_pool(n, initializer, initargs) as pool:
        yield from imap_bounded(pool, fn, items, max_in_flight or 2 * n)


# --- Ray -------------------------------------------------------------------------------------------

_RAY_WORKER_STATE: dict[str, str] = {}  # in a Ray worker process: the map whose initializer last ran


# Per-task context that lower layers hand to a remote task: (capture, install) pairs registered at import.
# `capture()` runs in the driver when a map starts; `install(value)` runs in the worker before each task
# (simgrasp.io.lock registers the output locks this driver holds, so a task whose driver died stops
# before it writes). Registration keeps this module free of imports from the layers above it.
_TASK_CONTEXT: list[tuple[Callable[[], Any], Callable[[Any], None]]] = []


def register_task_context(capture: Callable[[], Any], install: Callable[[Any], None]) -> None:
    """Register a (capture, install) pair (see `_TASK_CONTEXT`); `install` must be picklable by reference."""
    if (capture, install) not in _TASK_CONTEXT:
        _TASK_CONTEXT.append((capture, install))


def _ray_task(fn: Callable[[Any], Any], map_id: str,
              init: tuple[Callable[..., Any] | None, tuple[Any, ...], list[tuple[Callable[[Any], None], Any]]],
              item: Any) -> Any:
    """Body of every Ray task: install the driver's context, run this map's initializer once per worker
    process, then `fn(item)`."""
    initializer, initargs, context = init
    for install, value in context:
        install(value)
    if _RAY_WORKER_STATE.get("map") != map_id:
        if initializer is not None:
            initializer(*initargs)
        _RAY_WORKER_STATE["map"] = map_id
    return fn(item)


def import_ray() -> Any:
    """The `ray` module, or ConfigError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray needs Ray: pip install 'simgrasp[ray]' (ray==2.60.0)") from None
    return ray


def ensure_ray(workers: int | None = None, address: str | None = None) -> Any:
    """Connect to Ray once per process: the cluster at `address`, or a new local instance.

    A local instance binds to the loopback interface only (Ray treats the machine as a one-node
    "cluster" that nobody else can join), has no dashboard, `workers` CPUs (default: all) and a small
    object store; its workers import the same code as this process (its `sys.path`). It lives until
    this process exits. An instance already initialised (by a caller, or a test fixture) is reused.
    """
    if "ray" in sys.modules and sys.modules["ray"].is_initialized():
        return sys.modules["ray"]
    if address is None:
        # Ray's switch for a one-machine instance: node IP = 127.0.0.1, so every Ray server (GCS, raylet,
        # workers) listens on loopback only. Workers read it from the environment they inherit; this
        # process reads it when `ray` is imported, or from the constant if `ray` was imported before.
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
        if "ray" in sys.modules:
            from ray._private import ray_constants

            ray_constants.ENABLE_RAY_CLUSTER = False
    ray = import_ray()
    if address is not None:
        try:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise ConfigError(f"--address {address}: cannot connect to a Ray cluster there ({exc}); start one "
                              "with `ray start --head` or check the address") from None
        return ray
    # Workers import the same code as this process: its import path travels in Ray's runtime
    # environment (this process's own environment is left as it is).
    path = os.pathsep.join(p for p in sys.path if p and os.path.isdir(p))
    for attempt in range(LOCAL_START_ATTEMPTS):
        try:
            ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, log_to_driver=False,
                     configure_logging=False, object_store_memory=RAY_LOCAL_OBJECT_STORE_BYTES,
                     runtime_env={"env_vars": {"PYTHONPATH": path}})
            break
        except Exception as exc:  # noqa: BLE001 - Ray raises a bare Exception when its raylet starts late
            ray.shutdown()
            if "timed out during startup" not in str(exc) or attempt + 1 == LOCAL_START_ATTEMPTS:
                raise ConfigError(f"--backend ray: a local Ray instance did not start ({exc}; load average "
                                  f"{os.getloadavg()[0]:.0f}); rerun, or use --backend process") from None
    return ray


def _ray_map(fn: Callable[[T], R], items: Iterable[T], workers: int | None, address: str | None,
             initializer: Callable[..., Any] | None, initargs: tuple[Any, ...], max_in_flight: int | None,
             cpus_per_item: float, retries: int) -> Iterator[R]:
    ray = ensure_ray(workers, address)
    if workers is None:
        workers = max(1, int(ray.cluster_resources().get("CPU", 1) // max(cpus_per_item, 1e-9)))
    limit = max_in_flight or 2 * workers
    task = ray.remote(_ray_task).options(num_cpus=cpus_per_item, max_retries=retries, retry_exceptions=False)
    init_ref = ray.put((initializer, initargs, [(install, capture()) for capture, install in _TASK_CONTEXT]))
    map_id = uuid.uuid4().hex
    it = iter(items)
    pending: list[Any] = []
    try:
        for item in it:
            pending.append(task.remote(fn, map_id, init_ref, item))
            if len(pending) >= limit:
                break
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            try:
                result = ray.get(done[0])
            except ray.exceptions.RayTaskError as exc:
                raise exc.as_instanceof_cause() from None
            yield result
            for item in it:  # refill one slot per finished item
                pending.append(task.remote(fn, map_id, init_ref, item))
                break
    finally:
        for ref in pending:  # an error or interrupt here: stop the rest, as the pool's exit does
            ray.cancel(ref, force=True)
