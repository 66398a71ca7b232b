"""Random SIGKILLs of each long stage (its whole process group, workers included), each followed by the
same command until one run completes: the output is byte-identical to an uninterrupted run's (train:
the same weights, optimizer state and metrics), with no temporaries left. Slow: minutes."""

from __future__ import annotations

import csv
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from faults import REPO, TINY_TOML, cli_argv, kill_randomly, run_cli, run_py, temporaries, tree_bytes

pytestmark = pytest.mark.slow
LABEL_HELPERS = REPO / "tests" / "unit" / "labels"


def test_scenes_random_kills(tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    args = ("scenes", "--family", cfg, "--count", "8", "--no-progress", "--workers", "2", "--out")
    ref = tmp_path / "ref"
    t0 = time.monotonic()
    assert run_cli(*args, ref).returncode == 0
    # Kill within the first half of a whole run's time: a fixed delay outlasts the run on a fast machine.
    max_delay = min(8.0, max(1.0, 0.5 * (time.monotonic() - t0)))
    out = tmp_path / "ds"
    rec = kill_randomly(cli_argv(*args, out), np.random.default_rng(1), max_delay=max_delay, kills=6)
    assert rec.kills >= 3
    assert tree_bytes(out) == tree_bytes(ref) and temporaries(out) == []


def test_labels_random_kills(tmp_path):
    sys.path.insert(0, str(LABEL_HELPERS))
    from label_helpers import make_cube_library, make_scenes_dataset

    lib = make_cube_library(tmp_path / "lib")
    cache = tmp_path / "cache"
    code = textwrap.dedent("""
        import sys
        sys.path.insert(0, {helpers!r})
        from label_helpers import label_dataset, tiny_config
        label_dataset({root!r}, tiny_config({cache!r}))
    """)
    ref = make_scenes_dataset(tmp_path / "ref", lib, 4)
    r = run_py(code.format(helpers=str(LABEL_HELPERS), root=str(ref), cache=str(cache)), timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    out = make_scenes_dataset(tmp_path / "ds", lib, 4)
    argv = [sys.executable, "-c", code.format(helpers=str(LABEL_HELPERS), root=str(out), cache=str(cache))]
    rec = kill_randomly(argv, np.random.default_rng(2), max_delay=6.0, kills=6)
    assert rec.kills >= 3
    assert tree_bytes(out) == tree_bytes(ref) and temporaries(out) == []


def test_corrupt_random_kills(tmp_path):
    from simgrasp.data.synthetic import write_synthetic_dataset

    root = write_synthetic_dataset(tmp_path / "ds", n_scenes=3, n_views=1, grasp_points=60)
    ref = write_synthetic_dataset(tmp_path / "ref", n_scenes=3, n_views=1, grasp_points=60)
    args = ("corrupt", "--name", "noisy", "noisy", "--kappa", "0.5", "--factor", "0.5", "--force")
    assert run_cli(args[0], ref, *args[1:]).returncode == 0
    rec = kill_randomly(cli_argv(args[0], root, *args[1:]), np.random.default_rng(3), max_delay=3.0, kills=6)
    assert rec.kills >= 2
    assert tree_bytes(root) == tree_bytes(ref) and temporaries(root) == []


TRAIN = """
import sys, torch
torch.set_num_threads(1)
sys.path.insert(0, {tests!r})
from test_train import FAST
from simgrasp.losses.spec import RobustTeacher
from simgrasp.train import TrainConfig, fit
fit({data!r}, TrainConfig(loss=RobustTeacher(), epochs=4, **FAST), {out!r},
      resume=True, progress=False)
"""


def _rows(run: Path) -> list[dict[str, str]]:
    rows = list(csv.DictReader((run / "metrics.csv").read_text().splitlines()))
    return [{k: v for k, v in r.items() if not _timing(k)} for r in rows]  # wall and CPU time are not data


def _timing(key: str) -> bool:
    return key == "seconds" or key.endswith("_s")


def test_train_random_kills(tmp_path):
    import torch

    from simgrasp.data.synthetic import write_synthetic_dataset
    from simgrasp.train import load_checkpoint

    data = write_synthetic_dataset(tmp_path / "ds", n_scenes=2, n_views=2, grasp_points=80)
    tests = str(REPO / "tests" / "unit" / "train")
    r = run_py(TRAIN.format(tests=tests, data=str(data), out=str(tmp_path / "ref")), timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    argv = [sys.executable, "-c", TRAIN.format(tests=tests, data=str(data), out=str(tmp_path / "run"))]
    rec = kill_randomly(argv, np.random.default_rng(4), max_delay=20.0, kills=5)
    assert rec.kills >= 2
    a, b = load_checkpoint(tmp_path / "ref"), load_checkpoint(tmp_path / "run")
    for part in ("model", "teacher"):
        assert a[part].keys() == b[part].keys()
        assert all(torch.equal(a[part][k], b[part][k]) for k in a[part]), part
    assert a["epoch"] == b["epoch"] == 4 and _rows(tmp_path / "ref") == _rows(tmp_path / "run")
    assert temporaries(tmp_path / "run") == []
