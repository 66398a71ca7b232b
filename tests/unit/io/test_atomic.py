"""Atomic writes leave either the old or the new complete file, and deterministic bytes."""

import numpy as np
import pytest

from simgrasp.io.atomic import atomic_directory, atomic_save_npz, atomic_write_json, remove_temporaries


def test_npz_bytes_are_deterministic(tmp_path):
    a = np.arange(12.0).reshape(3, 4)
    atomic_save_npz(tmp_path / "a.npz", x=a, y=a.astype(np.int32))
    atomic_save_npz(tmp_path / "b.npz", x=a, y=a.astype(np.int32))
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()


def test_failed_directory_write_leaves_nothing(tmp_path):
    target = tmp_path / "scene_0000"
    with pytest.raises(RuntimeError), atomic_directory(target) as d:
        atomic_write_json(d / "x.json", {"a": 1})
        raise RuntimeError("killed")
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_directory_replaces_and_cleans(tmp_path):
    target = tmp_path / "shard"
    for value in (1, 2):
        with atomic_directory(target) as d:
            atomic_write_json(d / "x.json", {"v": value})
    assert (target / "x.json").read_text().strip().endswith("}")
    assert '"v": 2' in (target / "x.json").read_text()
    (tmp_path / "shard.tmp-abc").mkdir()
    assert remove_temporaries(tmp_path) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shard"]
