"""The labels stage on tiny lone-object datasets: determinism, workers, resume after SIGKILL, export,
stats."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from label_helpers import label_dataset, make_scenes_dataset, tiny_config

from simgrasp.core.vocabulary import SUCCESS
from simgrasp.io import labels as fmt

HERE = Path(__file__).resolve().parent
N_SCENES = 3


def _npz_bytes(root: Path) -> dict[tuple[int, str], bytes]:
    """Both label files of every scene (labels.json holds no timings: it is deterministic too)."""
    return {(i, name): (root / "scenes" / f"scene_{i:05d}" / name).read_bytes()
            for i in range(N_SCENES) for name in (fmt.LABELS_NPZ, fmt.LABELS_JSON)}


@pytest.fixture(scope="module")
def reference(tmp_path_factory, cube_library, label_cache):
    """A dataset labeled once, in one process (the reference bytes of the other tests)."""
    root = make_scenes_dataset(tmp_path_factory.mktemp("ref") / "ds", cube_library, N_SCENES)
    meta = label_dataset(root, tiny_config(label_cache))
    return root, meta


def test_meta_and_counts(reference):
    root, meta = reference
    assert meta.status == "complete" and meta.scenes_labeled == N_SCENES and meta.scenes_failed == 0
    doc = json.loads((root / fmt.LABELS_META).read_text())
    for key in ("schema_version", "config", "versions", "seed", "parent_hash", "config_hash", "reasons"):
        assert key in doc
    assert doc["kind"] == fmt.LABELS_KIND and doc["schema_version"] == fmt.LABELS_SCHEMA_VERSION
    rec = json.loads((root / "scenes" / "scene_00001" / fmt.LABELS_JSON).read_text())
    from simgrasp.core.rng import derive_seed

    assert rec["seed"] == derive_seed(0, 1) and rec["config_hash"] == doc["config_hash"]
    L = fmt.load_scene_labels(root, 0)
    assert 0 < len(L.phys_cell) <= 10 and np.all(L.valid.reshape(-1)[L.phys_cell])
    assert np.all(np.isnan(L.phys_score[L.phys_outcome != SUCCESS]))
    table = fmt.label_table(root, 0, score="analytic")
    assert len(table) == int(L.valid.sum()) and table.verified.sum() == len(L.phys_cell)
    np.testing.assert_array_equal(table.score, table.score_analytic)


def test_same_seed_byte_identical_and_independent_of_workers(reference, tmp_path, cube_library, label_cache):
    root, _ = reference
    other = make_scenes_dataset(tmp_path / "ds", cube_library, N_SCENES)
    label_dataset(other, tiny_config(label_cache), workers=2)
    assert _npz_bytes(other) == _npz_bytes(root)
    # A rerun with everything complete does nothing and changes nothing.
    meta = label_dataset(other, tiny_config(label_cache), threads=None)
    assert meta.scenes_labeled_now == 0 and _npz_bytes(other) == _npz_bytes(root)


def test_other_config_needs_overwrite(reference, tmp_path, cube_library, label_cache):
    from simgrasp.core.errors import DatasetError

    root = tmp_path / "ds"
    shutil.copytree(reference[0], root)
    with pytest.raises(DatasetError, match="--overwrite"):
        label_dataset(root, tiny_config(label_cache, budget=3), threads=None)


def test_sigkill_then_rerun_loses_nothing(reference, tmp_path, cube_library, label_cache):
    root = make_scenes_dataset(tmp_path / "ds", cube_library, N_SCENES)
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(HERE)!r})
        from label_helpers import label_dataset, tiny_config
        import simgrasp.labels.scene as sc
        orig = sc.label_scene
        def slow(*a, **k):  # give the parent time to kill us between scenes
            out = orig(*a, **k)
            time.sleep(1.0)
            return out
        sc.label_scene = slow
        label_dataset({str(root)!r}, tiny_config({str(label_cache)!r}))
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    first = root / "scenes" / "scene_00000" / fmt.LABELS_NPZ
    t0 = time.time()
    while not first.exists() and proc.poll() is None and time.time() - t0 < 120:
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = fmt.labeled_scene_ids(root)
    assert 0 in done and len(done) < N_SCENES
    meta = label_dataset(root, tiny_config(label_cache))
    assert meta.status == "complete" and meta.scenes_labeled_now == N_SCENES - len(done)
    assert _npz_bytes(root) == _npz_bytes(reference[0])
    assert not [p for p in root.rglob("*") if ".tmp-" in p.name]


def test_partial_scene_is_redone(reference, tmp_path, label_cache):
    root = tmp_path / "ds"
    shutil.copytree(reference[0], root)
    shard = root / "scenes" / "scene_00002"
    (shard / fmt.LABELS_NPZ).unlink()  # as if killed between labels.json and labels.npz
    (shard / (fmt.LABELS_NPZ + ".tmp-abc")).write_bytes(b"partial")
    assert 2 not in fmt.labeled_scene_ids(root)
    meta = label_dataset(root, tiny_config(label_cache), threads=None)
    assert meta.scenes_labeled_now == 1
    assert _npz_bytes(root) == _npz_bytes(reference[0])


def test_bad_scene_is_counted_and_the_batch_goes_on(reference, tmp_path, label_cache):
    root = tmp_path / "ds"
    shutil.copytree(reference[0], root)
    for i in range(N_SCENES):
        for name in (fmt.LABELS_NPZ, fmt.LABELS_JSON):
            (root / "scenes" / f"scene_{i:05d}" / name).unlink()
    bad = root / "scenes" / "scene_00001" / "scene.json"
    doc = json.loads(bad.read_text())
    doc["objects"][0]["name"] = "no_such_object"
    bad.chmod(0o644)
    bad.write_text(json.dumps(doc))
    # A scene whose record is consistent (its shard.json names the new hash) but that cannot be labelled; an
    # edit the shard.json does not record is refused before any scene is labelled (tests/fault).
    rec_path = bad.parent / "shard.json"
    rec = json.loads(rec_path.read_text())
    rec["files"]["scene.json"] = hashlib.sha256(bad.read_bytes()).hexdigest()
    rec_path.chmod(0o644)
    rec_path.write_text(json.dumps(rec))
    meta = label_dataset(root, tiny_config(label_cache), threads=None)
    assert meta.status == "incomplete" and meta.scenes_failed == 1
    assert "no_such_object" in meta.failed["1"]
    assert fmt.labeled_scene_ids(root) == [0, 2]


def test_export_roundtrip_and_stats(reference, tmp_path):
    from simgrasp.cli import main
    from simgrasp.core.grasp import GraspSet
    from simgrasp.labels.quality import dataset_quality

    root, _ = reference
    L = fmt.load_scene_labels(root, 0)
    for score in ("physical", "analytic"):
        out = tmp_path / f"{score}.npy"
        assert main(["export", str(root), "--scene", "0", "--score", score, "--out", str(out)]) == 0
        arr = np.load(out)
        assert arr.ndim == 2 and arr.shape[1] == 17
        g = GraspSet.from_graspgroup_array(arr)
        cells = L.phys_cell if score == "physical" else np.flatnonzero(L.valid)
        R, t, d = L.cell_poses(cells)
        np.testing.assert_allclose(g.rotation, R, atol=1e-12)
        np.testing.assert_allclose(g.translation, t, atol=1e-12)
        np.testing.assert_allclose(g.depth, d)
        np.testing.assert_allclose(g.width, L.width.reshape(-1)[cells], atol=1e-7)
        np.testing.assert_allclose(arr[:, 2], 0.02)
        assert np.all(arr[:, 16] == 0)
    # Physical export against the analytic rows (an independent pose source).
    q = dataset_quality(root)
    assert q["scenes"] == N_SCENES and sum(r["verified"] for r in q["splits"]) == sum(
        len(fmt.load_scene_labels(root, i).phys_cell) for i in range(N_SCENES))
    assert {r["split"] for r in q["objects"]} == {"seen", "novel"}
    assert main(["stats", str(root), "--json", str(tmp_path / "q.json")]) == 0


def _make_old(root: Path) -> None:
    """Turn a label set into one written by the previous simgrasp (label schema 1, physics engine 1)."""
    meta = json.loads((root / fmt.LABELS_META).read_text())
    meta["schema_version"] = 1
    meta.pop("label_semantics", None)
    (root / fmt.LABELS_META).write_text(json.dumps(meta))
    for shard in sorted((root / "scenes").glob("scene_*")):
        rec = json.loads((shard / fmt.LABELS_JSON).read_text())
        rec["label_schema_version"] = 1
        rec.pop("label_semantics", None)
        (shard / fmt.LABELS_JSON).write_text(json.dumps(rec))


def test_old_label_sets_are_refused_and_relabeled_with_overwrite(reference, tmp_path, label_cache):
    """Every label reader refuses labels of the old engine with one line naming the command; `label
    --overwrite` redoes every scene (the engine version is in the resolved config) and gives today's bytes."""
    from simgrasp.core.errors import DatasetError

    root = tmp_path / "ds"
    shutil.copytree(reference[0], root)
    _make_old(root)
    readers = [lambda: fmt.read_labels_meta(root), lambda: fmt.labeled_scene_ids(root),
               lambda: fmt.load_scene_labels(root, 0), lambda: fmt.label_table(root, 1),
               lambda: fmt.LabelDataset(root), lambda: label_dataset(root, tiny_config(label_cache), threads=None)]
    for read in readers:
        with pytest.raises(DatasetError) as e:
            read()
        msg = str(e.value)
        assert "\n" not in msg and f"simgrasp label {root} --overwrite" in msg
    # Scene records alone (labels_meta.json of today) are refused too: the check is per labels.json.
    meta = json.loads((reference[0] / fmt.LABELS_META).read_text())
    (root / fmt.LABELS_META).write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match="physics engine 1"):
        _ = fmt.LabelDataset(root).scene_ids
    assert meta["config"]["label_semantics"] == fmt.LABEL_SEMANTICS  # in the resolved config: a new engine relabels
    out = label_dataset(root, tiny_config(label_cache), overwrite=True, threads=None)
    assert out.scenes_labeled_now == N_SCENES and _npz_bytes(root) == _npz_bytes(reference[0])
