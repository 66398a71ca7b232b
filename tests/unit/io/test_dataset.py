"""The scenes stage and its dataset: layout, reader, determinism, worker independence, SIGKILL + resume."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from dataset_helpers import tiny_scene_toml

from simgrasp.core.errors import DatasetError
from simgrasp.core.vocabulary import scene_dir_name
from simgrasp.io import dataset as ds

ROOT = Path(__file__).resolve().parents[3]

TINY = tiny_scene_toml(views=2, camera=(120, 90, 115.0), ply=True)


@pytest.fixture(scope="module")
def tiny_toml(tmp_path_factory):
    p = tmp_path_factory.mktemp("cfg") / "tiny.toml"
    p.write_text(TINY)
    return p


def _scenes(tiny_toml, lib_dir, out, count=3, seed=0, workers=1):
    from simgrasp.stages.base import ParallelOptions
    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    return run_scenes(ScenesConfig(count=count, seed=seed, no_progress=True, parallel=ParallelOptions(workers=workers)),
                      ScenesInputs(tiny_toml, library=Path(lib_dir)), out)


@pytest.fixture(scope="module")
def dataset(tiny_toml, small_library_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "a"
    _scenes(tiny_toml, small_library_dir, out)
    return out, ds.read_meta(out)


def test_layout_and_reader(dataset, small_library):
    out, meta = dataset
    assert meta["status"] == "complete" and meta["scenes_accepted"] == 3 and meta["schema_version"] >= 1
    assert meta["library_hash"] == small_library.hash and meta["seed"] == 0
    assert meta["config"]["scene"]["family"] == "pile" and "versions" in meta
    d = ds.SceneDataset(out)
    assert d.scene_ids == [0, 1, 2]
    for i in d.scene_ids:
        assert d.verify(i) == []
        sj = d.scene_json(i)
        assert sj["settled"] and sj["scene_id"] == i
        v = d.views(i)
        assert v["depth"].shape == (2, 90, 120) and v["depth"].dtype == np.float32
        assert v["segmentation"].dtype == np.int16 and v["T_world_camera"].shape == (2, 4, 4)
        assert v["K"].shape == (3, 3)
        n_obj = len(sj["objects"])
        pts, ids = d.cloud(i)
        assert pts.dtype == np.float32 and ids.min() >= -1 and ids.max() < n_obj
        from simgrasp.sensing.ply import read_ply

        p1, i1 = d.cloud(i, 1)
        ply_pts, ply_ids = read_ply(ds.shard_dir(out, i) / "cloud_01.ply")
        assert len(ply_pts) == len(p1) > 0 and np.array_equal(ply_ids, i1)


def test_mjcf_opens_from_its_shard(dataset):
    import mujoco

    out, _ = dataset
    xml = ds.shard_dir(out, 0) / "scene.xml"
    m = mujoco.MjModel.from_xml_path(str(xml))
    n = json.loads((ds.shard_dir(out, 0) / "scene.json").read_text())["objects"]
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"obj_{len(n) - 1}") >= 0


def test_reader_does_not_import_mujoco(dataset):
    out, _ = dataset
    code = (
        "import sys; from simgrasp.io.dataset import SceneDataset; d = SceneDataset(sys.argv[1]);"
        "d.views(0); d.cloud(0); print('mujoco' in sys.modules, 'open3d' in sys.modules)"
    )
    res = subprocess.run([sys.executable, "-c", code, str(out)], check=False, capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["False", "False"]


def _shard_bytes(out: Path, i: int) -> dict[str, bytes]:
    return {n: (ds.shard_dir(out, i) / n).read_bytes() for n in ("scene.json", "views.npz", "clouds.npz", "shard.json")}


def test_same_seed_identical_bytes_any_worker_count(dataset, tiny_toml, small_library_dir, tmp_path):
    out, _ = dataset
    b = tmp_path / "b"
    _scenes(tiny_toml, small_library_dir, b, workers=2)
    for i in range(3):
        assert _shard_bytes(out, i) == _shard_bytes(b, i)
    c = tmp_path / "c"
    _scenes(tiny_toml, small_library_dir, c, count=1, seed=1)
    assert _shard_bytes(out, 0)["scene.json"] != _shard_bytes(c, 0)["scene.json"]


def test_resume_refuses_another_config(dataset, tiny_toml, small_library_dir):
    out, _ = dataset
    with pytest.raises(DatasetError, match="another config"):
        _scenes(tiny_toml, small_library_dir, out, seed=5)


def test_sigkill_then_resume(tiny_toml, small_library_dir, tmp_path):
    out = tmp_path / "killed"
    count = 16
    cmd = [sys.executable, "-m", "simgrasp", "scenes", "--family", str(tiny_toml), "--count", str(count),
           "--seed", "3", "--out", str(out), "--library", str(small_library_dir), "--no-progress"]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not ds.complete_shards(out):
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    before = ds.complete_shards(out)
    assert 0 < len(before) < count, "kill came too late to test a resume"
    first = min(before)
    kept = _shard_bytes(out, first)
    mtime = (ds.shard_dir(out, first) / "shard.json").stat().st_mtime_ns
    assert json.loads((out / "meta.json").read_text())["status"] == "incomplete"
    res = subprocess.run(cmd, check=False, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    after = ds.complete_shards(out)
    assert sorted(after) == list(range(count))
    names = sorted(p.name for p in (out / "scenes").iterdir())
    assert names == [scene_dir_name(i) for i in range(count)]  # no temporaries, no duplicates
    assert _shard_bytes(out, first) == kept
    assert (ds.shard_dir(out, first) / "shard.json").stat().st_mtime_ns == mtime  # skipped, not redone
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["scenes_complete"] == count


def test_render_cli_writes_png(dataset, small_library, tmp_path):
    import imageio.v3 as iio

    from simgrasp.cli import main
    from simgrasp.io.grasps import save_graspgroup
    from simgrasp.scenes.spec import SceneSpec
    from simgrasp.sensing.pictures import random_grasps_near_objects

    out, _ = dataset
    spec = SceneSpec.from_json(ds.SceneDataset(out).scene_json(0))
    save_graspgroup(tmp_path / "g.npy", random_grasps_near_objects(spec, small_library, np.random.default_rng(0)))
    png = tmp_path / "view.png"
    assert main(["render", str(out), "--scene", "0", "--view", "1", "--out", str(png)]) == 0
    assert iio.imread(png).shape == (90, 120, 3)
    free = tmp_path / "free.png"
    assert main(["render", str(out), "--scene", "0", "--grasps", str(tmp_path / "g.npy"), "--size", "200", "150",
                 "--out", str(free)]) == 0
    assert iio.imread(free).shape == (150, 200, 3)
    assert main(["render", str(out), "--scene", "7", "--out", str(free)]) == 2  # not in the dataset: clear error


def test_clean_partial_shards_recovers_and_sweeps(tmp_path):
    """A kill while meta.json was written, a shard replaced halfway (fallback path), a half-written shard."""
    root = tmp_path / "ds"
    with ds.shard_writer(root, 0, {"status": ds.STATUS_FAILED}):
        pass
    (root / "meta.json.tmp-abcd").write_text("{")
    sdir = root / "scenes"
    (sdir / "scene_00000").rename(sdir / "scene_00000.tmp-old")  # moved aside, the new one never arrived
    (sdir / "scene_00001.tmp-x1y2").mkdir()
    (sdir / "scene_00002").mkdir()  # no shard.json: partial
    assert ds.clean_partial_shards(root) == 4
    assert sorted(p.name for p in root.rglob("*")) == ["scene_00000", "scenes", "shard.json"]
    assert list(ds.complete_shards(root)) == [0]
