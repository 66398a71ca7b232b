"""`--backend ray` on a local Ray instance (2 CPUs, loopback only, started once for this module):
the scenes and labels stages and the import write the same bytes as the process pool (slow: run with
`-m slow`), a worker killed in the middle of writing is retried and leaves no partial output, and the
instance listens on loopback only (default suite)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

pytest.importorskip("ray")
import ray  # after the skip
from dataset_helpers import tiny_scene_toml

pytestmark = pytest.mark.xdist_group("ray")  # one local instance per test session, not one per xdist worker

TINY = tiny_scene_toml(views=2, camera=(120, 90, 115.0), ply=None)


@pytest.fixture(scope="module")
def local_ray():
    from simgrasp.runtime.parallel import ensure_ray

    if ray.is_initialized():  # started by another test: not ours to configure or stop
        yield ray
        return
    ensure_ray(workers=2)
    yield ray
    ray.shutdown()


def _tree(root: Path, skip: tuple[str, ...] = ()) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and not any(s in p.name for s in skip)}


def test_local_instance_listens_on_loopback_only(local_ray):
    out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=False).stdout
    ray_lines = [ln for ln in out.splitlines() if any(k in ln for k in ("gcs_server", "raylet", "ray::"))]
    if not ray_lines:
        pytest.skip("ss shows no process names here")
    for ln in ray_lines:
        local = ln.split()[3]
        assert local.startswith(("127.", "[::ffff:127.", "[::1]")), ln


@pytest.mark.slow
def test_scenes_and_labels_write_the_same_bytes_as_the_process_pool(local_ray, tmp_path, small_library_dir):
    from simgrasp.stages.base import ParallelOptions
    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    toml = tmp_path / "tiny.toml"
    toml.write_text(TINY)
    inputs = ScenesInputs(toml, library=small_library_dir)
    pool = run_scenes(ScenesConfig(count=3, seed=5, no_progress=True, parallel=ParallelOptions(workers=2)), inputs,
                      tmp_path / "pool")
    via_ray = run_scenes(ScenesConfig(count=3, seed=5, no_progress=True,
                                      parallel=ParallelOptions(workers=2, backend="ray")), inputs, tmp_path / "ray")
    assert pool.status == via_ray.status == "complete"
    a, b = _tree(tmp_path / "pool"), _tree(tmp_path / "ray")
    assert len(a) > 10 and a.keys() == b.keys()
    assert [k for k in a if a[k] != b[k]] == []  # meta.json included: no timings or hosts in it
    from simgrasp.candidates import CandidateConfig
    from simgrasp.labels.config import LabelConfig
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels

    lcfg = LabelConfig(candidates=CandidateConfig(n_points=12, n_views=16, n_angles=4,
                                                  cache_dir=str(tmp_path / "cand")), physics_budget=6)
    run_labels(LabelsConfig(lcfg, threads=1, no_progress=True, parallel=ParallelOptions(workers=2)), LabelsInputs(),
               tmp_path / "pool")
    run_labels(LabelsConfig(lcfg, threads=1, no_progress=True, parallel=ParallelOptions(workers=2, backend="ray")),
               LabelsInputs(), tmp_path / "ray")
    a, b = _tree(tmp_path / "pool"), _tree(tmp_path / "ray")
    assert any("labels.npz" in k for k in a) and a.keys() == b.keys()
    assert [k for k in a if a[k] != b[k]] == []


@pytest.mark.slow
def test_import_writes_the_same_library_as_the_process_pool(local_ray, tmp_path):
    from shapely.geometry import Polygon

    from simgrasp.assets.importer import ImportConfig, import_meshes

    src = tmp_path / "in"
    src.mkdir()
    trimesh.creation.box((0.05, 0.04, 0.03)).export(src / "crate.obj")
    ell = Polygon([(0, 0), (0.08, 0), (0.08, 0.02), (0.02, 0.02), (0.02, 0.06), (0, 0.06)])
    trimesh.creation.extrude_polygon(ell, 0.03).export(src / "bracket.stl")
    (src / "broken.obj").write_bytes(b"")
    libs = {}
    for backend in ("process", "ray"):
        cfg = ImportConfig(progress=False, cache_dir=tmp_path / f"cache-{backend}", max_hulls=4)  # CoACD runs in both
        rep = import_meshes([src], tmp_path / backend, cfg, workers=2, backend=backend)
        assert rep.n_imported == 2 and rep.n_rejected == 1
        libs[backend] = _tree(tmp_path / backend, skip=("manifest.json",))
    assert libs["process"].keys() == libs["ray"].keys() and libs["process"] == libs["ray"]
    import json

    ma, mb = (json.loads((tmp_path / b / "manifest.json").read_text()) for b in ("process", "ray"))
    for m in (ma, mb):
        m["last_import"]["config"].pop("cache_dir")
    assert ma == mb


def _write_shard_dying_once(args: tuple[str, int]) -> tuple[int, int]:
    """Write shard `i` with the dataset's atomic shard writer; the first attempt at item 2 kills its own
    worker process (SIGKILL) after writing half of its files."""
    from simgrasp.io import dataset as ds

    root, i = Path(args[0]), args[1]
    marker = root.parent / f"attempted-{i}"
    with ds.shard_writer(root, i, {"status": ds.STATUS_ACCEPTED}) as tmp:
        (tmp / "a.npy").write_bytes(np.arange(1000 * (i + 1)).tobytes())
        if i == 2 and not marker.exists():
            marker.write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
        (tmp / "b.npy").write_bytes(np.full(500, i).tobytes())
    return i, os.getpid()


def test_a_worker_killed_mid_write_is_retried_and_leaves_no_partial_output(local_ray, tmp_path):
    from ray import cloudpickle

    from simgrasp.io import dataset as ds
    from simgrasp.io.atomic import TMP_MARK
    from simgrasp.runtime.parallel import parallel_map

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the test module is not importable there
    root = tmp_path / "ds"
    root.mkdir()
    done = dict(parallel_map(_write_shard_dying_once, [(str(root), i) for i in range(4)], workers=2, backend="ray"))
    killed = int((tmp_path / "attempted-2").read_text())
    assert sorted(done) == [0, 1, 2, 3] and done[2] != killed  # item 2 was re-run by another worker process
    shards = ds.complete_shards(root)
    assert sorted(shards) == [0, 1, 2, 3]
    for i in range(4):  # every shard whole, its files as the hashes in shard.json say
        files = sorted(p.name for p in ds.shard_dir(root, i).iterdir())
        assert files == ["a.npy", "b.npy", ds.SHARD_FILE]
        assert (ds.shard_dir(root, i) / "b.npy").read_bytes() == np.full(500, i).tobytes()
    # What the killed attempt left is a temporary that readers ignore and the next run removes.
    names = {ds.shard_dir(root, i).name for i in range(4)}
    leftovers = [p for p in ds.shard_dir(root, 0).parent.iterdir() if p.name not in names]
    assert len(leftovers) == 1 and TMP_MARK in leftovers[0].name
    ds.clean_partial_shards(root)
    assert not leftovers[0].exists()
    assert sorted(ds.complete_shards(root)) == [0, 1, 2, 3]
