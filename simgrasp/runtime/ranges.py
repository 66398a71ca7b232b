"""Ranges of numeric settings: the one check the configs' `__post_init__` and the command line use.

`check_range(where, value, lo, hi)` refuses a value outside [lo, hi] (`lo_open`: lo itself excluded), a
non-finite one and, with `integer`, a non-integer, with one `ConfigError` naming the setting. Upper
bounds keep a run within a machine's memory and time (docs/reliability.md lists them); `LIMITS` holds
the ones several configs share. `refuse_non_finite(obj)` walks a (nested) config dataclass and refuses
any nan or inf by the flag's name, so no setting of any command lets one through.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from simgrasp.core.errors import ConfigError

# Shared upper bounds (a setting beyond one would not fit memory or time on any machine simgrasp targets).
LIMITS = {
    "scenes": 100_000,  # scene folders are scene_XXXXX
    "views": 256,  # camera views per scene
    "pixels": 4096,  # image width or height
    "objects": 64,  # objects per scene
    "epochs": 100_000,
    "workers": 1024,
    "threads": 1024,
    "batch": 4096,
}


def _fmt(x: float | None, inf: str) -> str:
    return inf if x is None else f"{x:g}" if isinstance(x, float) else str(x)


def check_range(where: str, value: Any, lo: float | None = None, hi: float | None = None, *,
                lo_open: bool = False, integer: bool = False) -> None:
    """A ConfigError naming `where` unless `value` is a finite number in [lo, hi] (`lo_open`: (lo, hi])."""
    if value is None:
        return
    left = "(" if lo_open else "["
    span = f"{left}{_fmt(lo, '-inf')}, {_fmt(hi, 'inf')}]"
    kind = "an integer" if integer else "a finite number"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where} = {value!r}: must be {kind} in {span}")
    if not math.isfinite(value):
        raise ConfigError(f"{where} = {value}: must be a finite number in {span}")
    if integer and int(value) != value:
        raise ConfigError(f"{where} = {value}: must be an integer in {span}")
    if (lo is not None and (value < lo or (lo_open and value == lo))) or (hi is not None and value > hi):
        raise ConfigError(f"{where} = {value}: must be in {span}")


def refuse_non_finite(obj: Any, flag: bool = True, prefix: str = "") -> None:
    """A ConfigError naming the setting (as its flag, `--lr`, when `flag`) of the first nan or inf in the
    fields of dataclass instance `obj`, nested dataclasses and tuples included."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        name = f"--{f.name.replace('_', '-')}" if flag else f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            refuse_non_finite(value, flag, f"{prefix}{f.name}.")
            continue
        for v in value if isinstance(value, (tuple, list)) else (value,):
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError(f"{name} = {v}: must be a finite number")
