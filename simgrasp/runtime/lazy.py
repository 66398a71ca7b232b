"""Lazy package attributes (PEP 562): a package's public names imported from their modules on first use,
so that a package whose heavy modules import torch still loads its light ones (configs) without it."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(package: str, where: Mapping[str, str]) -> Callable[[str], Any]:
    """The module-level `__getattr__` of `package`: public name -> its submodule's name, imported on first use."""

    def __getattr__(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{module}"), name)

    return __getattr__
