"""Inputs validated where they enter: grasps (proper rotations, widths in range), loss parameters (before
any data is read), partly labelled datasets (a warning with counts), location-free dataset metadata
(the same bytes from two checkouts), and the one error line of the CLI for an unexpected error."""

from __future__ import annotations

import json
import logging
import shutil

import numpy as np
import pytest

from simgrasp.core.errors import ConfigError, InputError
from simgrasp.core.grasp import GraspSet


def _grasps(n=4, rotation=None, width=0.05):
    a = np.zeros((n, 17))
    a[:, 1] = width
    a[:, 4:13] = (np.eye(3) if rotation is None else np.asarray(rotation)).reshape(-1)
    return GraspSet.from_graspgroup_array(a)


def test_grasp_check():
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    R = Rotation.random(5, random_state=1).as_matrix().astype(np.float32)  # graspnetAPI stores float32
    g = _grasps(5)
    g = GraspSet(g.score, g.width, g.height, g.depth, R, rng.normal(size=(5, 3)), g.object_id)
    assert g.check("ok", max_width=0.1) is g
    for rot, match in (
        (np.zeros((3, 3)), "all zero"),
        (np.diag([1.0, 1.0, -1.0]), "det"),
        (np.diag([1.0, 1.02, 1.0]), "R\\^T R"),
    ):
        with pytest.raises(InputError, match=match):
            _grasps(rotation=rot).check("x.npy")
    with pytest.raises(InputError, match="width out of range"):
        _grasps(width=-0.001).check("x.npy")
    with pytest.raises(InputError, match="0.1"):
        _grasps(width=0.2).check("x.npy", max_width=0.1)
    assert len(GraspSet.empty().check()) == 0


def test_loss_parameters_are_checked_when_the_config_is_made():
    from simgrasp.losses.spec import Robust, loss_from_name
    from simgrasp.train.config import TrainConfig

    with pytest.raises(InputError, match="has no parameter 'bogus'.*gamma"):
        TrainConfig(loss=loss_from_name("robust", {"bogus": 1}))
    with pytest.raises(InputError, match="TrainConfig: .*give a number for .gamma."):
        TrainConfig(loss=Robust(gamma="high"))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="has no parameter 'gamma'"):
        TrainConfig(loss=loss_from_name("gce", {"gamma": 0.9}))
    with pytest.raises(InputError, match="give a loss choice"):
        TrainConfig(loss="gce")  # type: ignore[arg-type]
    TrainConfig(loss=loss_from_name("gce", {"q": 0.5}))
    TrainConfig(loss=loss_from_name("robust", {"gamma": 0.9, "target": "hard"}))


def test_partly_labelled_dataset_warns_with_counts(tmp_path, caplog):
    from simgrasp.data import GraspDataset
    from simgrasp.data.synthetic import write_synthetic_dataset
    from simgrasp.model import CPU

    root = write_synthetic_dataset(tmp_path / "ds", n_scenes=3, n_views=1, grasp_points=20)
    for name in ("labels.npz", "labels.json"):
        (root / "scenes" / "scene_00001" / name).unlink()
    with caplog.at_level(logging.WARNING):
        ds = GraspDataset(root, CPU)
    assert len(ds) == 2 and "only 2 of 3 accepted scenes are labelled" in caplog.text


def test_empty_split_is_refused(tmp_path, small_library_dir):
    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    cfg = tmp_path / "c.toml"
    cfg.write_text('family = "pile"\nsplit = "similar"\nn_objects = [1, 2]\n')
    with pytest.raises(ConfigError, match="split 'similar' has no objects.*novel, seen"):
        run_scenes(ScenesConfig(count=2, no_progress=True), ScenesInputs(cfg, library=small_library_dir),
                   tmp_path / "out")
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_meta_is_the_same_in_two_checkouts(tmp_path, small_library_dir):
    """The library is named relative to the dataset: a moved pair (or a second checkout) hashes the same."""
    from simgrasp.io import dataset as ds
    from simgrasp.labels.scene_job import scenes_dataset_hash

    for k in (1, 2):
        base = tmp_path / f"checkout{k}" / "work"
        shutil.copytree(small_library_dir, base / "lib")
        meta = {
            "kind": ds.DATASET_KIND,
            "schema_version": 1,
            "library_ref": ds.library_ref(base / "lib", base / "ds", builtin=False),
        }
        ds.write_meta(base / "ds", meta)
    a, b = (tmp_path / f"checkout{k}" / "work" / "ds" for k in (1, 2))
    assert (a / "meta.json").read_bytes() == (b / "meta.json").read_bytes()
    assert json.loads((a / "meta.json").read_text())["library_ref"] == "../lib"
    assert ds.read_meta(a)["library_root"] == str(tmp_path / "checkout1" / "work" / "lib")
    assert scenes_dataset_hash(a) == scenes_dataset_hash(b)


def test_hashes_cover_content_not_where_the_library_lies(tmp_path):
    """A dataset re-written at another depth from its library (another `library_ref`, `config.library`)
    keeps its scenes and training hashes; another library (`library_hash`) changes them."""
    from simgrasp.io import dataset as ds
    from simgrasp.labels.scene_job import scenes_dataset_hash
    from simgrasp.train.checkpoint import dataset_hash

    def write(root, ref, library_hash="abc"):
        ds.write_meta(root, {"kind": ds.DATASET_KIND, "schema_version": 1, "library_ref": ref,
                             "library_hash": library_hash, "config": {"library": ref, "count": 2}})
        return root

    a = write(tmp_path / "a", "../lib")
    b = write(tmp_path / "deeper" / "b", "../../lib")
    c = write(tmp_path / "c", "../lib", library_hash="other")
    assert scenes_dataset_hash(a) == scenes_dataset_hash(b) != scenes_dataset_hash(c)
    assert dataset_hash(a) == dataset_hash(b) != dataset_hash(c)


def test_unexpected_error_is_one_line_and_debug_shows_the_traceback(capsys, monkeypatch):
    from simgrasp.cli.guard import run_guarded

    def boom():
        raise ZeroDivisionError("division by zero")

    assert run_guarded("x", boom) == 70
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error (ZeroDivisionError" in err and "--debug" in err
    monkeypatch.setenv("SIMGRASP_DEBUG", "1")
    with pytest.raises(ZeroDivisionError):
        run_guarded("x", boom)

    def full():
        raise OSError(28, "No space left on device", "/data/ds/scenes/x.npz")

    monkeypatch.delenv("SIMGRASP_DEBUG")
    assert run_guarded("x", full) == 2
    assert "/data/ds/scenes/x.npz: No space left on device; free some space" in capsys.readouterr().err


def test_worker_errors_are_unwrapped_to_their_own_line():
    """torch's DataLoader re-raises a worker's error with the worker's traceback inside the message."""
    from simgrasp.cli.guard import describe_error
    from simgrasp.core.errors import DamagedFileError

    text = ("Caught DamagedFileError in DataLoader worker process 0.\nOriginal Traceback (most recent call last):\n"
            '  File "x.py", line 1, in f\nsimgrasp.core.errors.DamagedFileError: /d/clouds.npz is damaged (x); rerun')
    msg, code = describe_error(DamagedFileError(text))
    assert msg == "/d/clouds.npz is damaged (x); rerun" and code == 2
