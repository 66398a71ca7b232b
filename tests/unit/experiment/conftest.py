"""Fixtures of the experiment tests: one tiny 2 x 2 x 2 experiment, run once per module (see exp_helpers)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from exp_helpers import make_split_library, tiny_experiment_toml


@pytest.fixture(scope="package")
def tiny_run(tmp_path_factory):
    """The tiny grid run end to end in this process (data generated through the library's stages)."""
    import torch

    from simgrasp.experiment import load_experiment, run_experiment

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("experiment")
    lib = make_split_library(root / "lib")
    toml = root / "tiny.toml"
    toml.write_text(tiny_experiment_toml(lib, root / "cache"))
    cfg = load_experiment(toml)
    lines: list[str] = []
    rep = run_experiment(cfg, root / "A", workers=1, progress=lines.append)
    return SimpleNamespace(root=root, toml=toml, cfg=cfg, out=root / "A", report=rep, lines=lines)
