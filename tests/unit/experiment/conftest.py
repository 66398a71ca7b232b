"""Fixtures of the experiment tests: one tiny 2 x 2 x 2 experiment, run once per test session (see
exp_helpers). Under pytest-xdist the workers share it: the first builds it under a file lock, the others
wait and read it. Tests never write into its directory; they copy what they change."""

from __future__ import annotations

import fcntl
import json
from types import SimpleNamespace

import pytest
from exp_helpers import make_split_library, tiny_experiment_toml


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory, worker_id):
    """The tiny grid run end to end (data generated through the library's stages), in-process."""
    from simgrasp.experiment import load_experiment

    base = tmp_path_factory.getbasetemp()
    root = (base.parent if worker_id != "master" else base) / "experiment-tiny"
    root.mkdir(exist_ok=True)
    with open(root / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one builder; the other workers wait here
        if not (root / "report.json").is_file():
            _build(root)
    cfg = load_experiment(root / "tiny.toml")
    doc = json.loads((root / "report.json").read_text())
    return SimpleNamespace(
        root=root,
        toml=root / "tiny.toml",
        cfg=cfg,
        out=root / "A",
        report=doc["report"],
        lines=doc["lines"],
        work=tmp_path_factory.mktemp("work"),
    )


def _build(root) -> None:
    import torch

    from simgrasp.experiment import load_experiment
    from simgrasp.stages import run_experiment
    from simgrasp.stages.experiment import ExperimentInputs

    torch.set_num_threads(1)
    lib = make_split_library(root / "lib")
    (root / "tiny.toml").write_text(tiny_experiment_toml(lib, root / "cache"))
    lines: list[str] = []
    cfg = load_experiment(root / "tiny.toml", workers=1)
    rep = run_experiment(cfg, ExperimentInputs(progress=lines.append), root / "A")
    report = {"total": rep.total, "done": rep.done, "reused": rep.reused, "failed": dict(rep.failed)}
    (root / "report.json").write_text(json.dumps({"report": report, "lines": lines}))
