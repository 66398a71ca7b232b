"""Fixtures of the export tests (`gn_dataset` comes from tests/unit/conftest.py).

`gn_export`: the clean analytic GraspNet-1Billion export of `gn_dataset` (GraspNet's object label mode).
"""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="package")
def gn_export(gn_dataset, tmp_path_factory) -> Path:
    from simgrasp.export import GraspNet1BConfig, export_graspnet1b

    out = tmp_path_factory.mktemp("gn_export") / "graspnet"
    export_graspnet1b(gn_dataset, out, GraspNet1BConfig())
    return out
