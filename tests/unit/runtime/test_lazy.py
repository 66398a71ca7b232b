"""The lazy package attributes: every public name of the torch packages resolves to its module's object,
and a name that is not public fails as a missing attribute does."""

from __future__ import annotations

import importlib

import pytest


@pytest.mark.parametrize("package", ["simgrasp.data", "simgrasp.model", "simgrasp.losses", "simgrasp.train"])
def test_every_public_name_resolves_to_its_module_object(package):
    pkg = importlib.import_module(package)
    for name in pkg.__all__:
        obj = getattr(pkg, name)
        where = importlib.import_module(f"{package}.{pkg._WHERE[name]}")
        assert getattr(where, name) is obj, (package, name)
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        _ = pkg.not_a_name
