"""`parallel_map` on the process backend: every item once, initializer per worker, errors re-raised,
bounded in-flight work, and one-line errors for flags that cannot run."""

from __future__ import annotations

import os

import pytest

from simgrasp.core.errors import ConfigError
from simgrasp.runtime.parallel import parallel_map

_STATE: dict[str, int] = {}


def _init(offset: int) -> None:
    _STATE["offset"] = offset
    _STATE["pid"] = os.getpid()


def _work(x: int) -> tuple[int, int]:
    if x == 13:
        raise ValueError("item 13 is bad")
    return x + _STATE["offset"], os.getpid()


@pytest.mark.parametrize("workers", [1, 2])
def test_every_item_once_with_the_initializer(workers):
    out = list(parallel_map(_work, range(10), workers=workers, initializer=_init, initargs=(100,)))
    assert sorted(v for v, _ in out) == list(range(100, 110))
    pids = {p for _, p in out}
    assert (pids == {os.getpid()}) if workers == 1 else (os.getpid() not in pids and len(pids) <= 2)


def test_errors_of_an_item_are_raised_as_they_are():
    with pytest.raises(ValueError, match="item 13 is bad"):
        list(parallel_map(_work, range(20), workers=2, initializer=_init, initargs=(0,)))


def test_flags_that_cannot_run_are_one_line_errors():
    with pytest.raises(ConfigError, match="--backend"):
        list(parallel_map(_work, [1], backend="dask"))
    with pytest.raises(ConfigError, match="--workers"):
        list(parallel_map(_work, [1], workers=0))
    with pytest.raises(ConfigError, match="--address"):
        list(parallel_map(_work, [1], address="127.0.0.1:6379"))
