"""The label format: writer/reader round trip, shape checks, completeness, the label table, and readers
that work where mujoco cannot be imported."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from simgrasp.core.errors import InputError
from simgrasp.io import labels as fmt


def synthetic_labels(P=3, V=2, A=2, D=2, seed=0) -> fmt.SceneLabels:
    rng = np.random.default_rng(seed)
    O = 2
    shape = (P, V, A, D)
    fc = rng.choice([0.2, 0.4, np.nan], size=shape).astype(np.float32)
    flags = rng.choice([0, 0, 0, fmt.FLAG_COLLIDES | fmt.FLAG_COLLIDES_PATH, fmt.FLAG_EMPTY],
                       size=shape).astype(np.uint8)
    valid = np.flatnonzero(flags.reshape(-1) == 0)
    cells = valid[: max(1, len(valid) // 2)]
    M, F = len(cells), 5
    T = np.tile(np.eye(4), (O, 1, 1))
    T[1, :3, 3] = (0.1, 0.0, 0.02)
    return fmt.SceneLabels(
        views=rng.normal(size=(V, 3)), angles=np.arange(A) * np.pi / A, depths=np.linspace(0.01, 0.04, D),
        R_object_grasp=np.tile(np.eye(3), (V, A, 1, 1)), analytic_friction=np.array([0.2, 0.4, 0.6, 0.8, 1.0, 1.2]),
        physics_friction=np.array([0.2, 0.4, 0.6, 0.8, 1.0]), grasp_height=np.float64(0.02), object_pose=T,
        object_point_offsets=np.array([0, 1, P]), point_object_id=np.array([0] + [1] * (P - 1)),
        points_object=rng.normal(size=(P, 3)) * 0.01, points_world=rng.normal(size=(P, 3)), fc_score=fc,
        width=rng.random(shape) * 0.1, flags=flags, phys_cell=cells, phys_outcome=np.zeros(M), phys_reason=np.zeros(M),
        phys_score=np.full(M, 0.4), phys_tested=np.full((M, F), -1), phys_trials=np.ones(M),
        phys_lifted_height=np.full(M, 0.15), phys_slip_distance=np.zeros(M), phys_slip_angle=np.zeros(M),
        phys_lifted_object=np.zeros(M), phys_seed=np.full(M, -1), phys_weight=np.ones(M),
    )


def test_dtypes_and_roundtrip(tmp_path):
    L = synthetic_labels()
    for name, (dtype, _shape) in fmt.ALL_ARRAYS.items():
        assert getattr(L, name).dtype == np.dtype(dtype), name
    shard = tmp_path / "scenes" / "scene_00000"
    shard.mkdir(parents=True)
    digest = fmt.write_scene_labels(shard, L, {"seed": 5, "config_hash": "abc"})
    assert fmt.scene_labels_complete(shard, "abc") and not fmt.scene_labels_complete(shard, "other")
    back = fmt.read_scene_labels(shard)
    for name in fmt.ALL_ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(L, name))
    rec = json.loads((shard / fmt.LABELS_JSON).read_text())
    assert rec["labels_npz_sha256"] == digest and rec["seed"] == 5
    assert fmt.labels_npz_bytes(L) == fmt.labels_npz_bytes(back)  # deterministic bytes
    (shard / fmt.LABELS_NPZ).unlink()  # labels.json alone = partial
    assert not fmt.scene_labels_complete(shard) and fmt.labeled_scene_ids(tmp_path) == []


def test_shape_errors_name_the_array():
    L = synthetic_labels()
    arrays = L.arrays()
    arrays["width"] = arrays["width"][:, :1]
    with pytest.raises(InputError, match="width"):
        fmt.SceneLabels(**arrays)
    arrays = L.arrays()
    arrays["phys_cell"] = arrays["phys_cell"][::-1].copy()
    if len(arrays["phys_cell"]) > 1:
        with pytest.raises(InputError, match="ascending"):
            fmt.SceneLabels(**arrays)


def test_label_table_rows():
    L = synthetic_labels()
    t = fmt.make_label_table(L, "physical")
    valid = np.flatnonzero(L.valid)
    np.testing.assert_array_equal(t.cell, valid)
    assert t.verified.sum() == len(L.phys_cell)
    assert np.all(np.isnan(t.score_physical[~t.verified]))
    np.testing.assert_array_equal(t.score, t.score_physical)
    p, _v, _a, _d = np.unravel_index(t.cell, L.grid_shape)
    np.testing.assert_array_equal(t.point_index, p)
    np.testing.assert_array_equal(t.object_id, L.point_object_id[p])
    with pytest.raises(InputError):
        fmt.make_label_table(L, "other")
    g = L.to_graspset(t.cell, np.ones(len(t)))
    assert g.to_graspgroup_array().shape == (len(t), 17)



def test_readers_work_without_mujoco(tmp_path):
    L = synthetic_labels()
    shard = tmp_path / "scenes" / "scene_00003"
    shard.mkdir(parents=True)
    fmt.write_scene_labels(shard, L, {"seed": 1, "config_hash": "x", "split": "seen", "objects": ["a", "b"]})
    (tmp_path / fmt.LABELS_META).write_text(json.dumps({"kind": fmt.LABELS_KIND,
                                                        "schema_version": fmt.LABELS_SCHEMA_VERSION}))
    code = textwrap.dedent(f"""
        import sys
        sys.modules["mujoco"] = None  # any import of mujoco now raises ImportError
        sys.modules["torch"] = None
        from simgrasp.io.labels import LabelDataset, label_table
        from simgrasp.labels.quality import dataset_quality
        ds = LabelDataset({str(tmp_path)!r})
        assert ds.scene_ids == [3]
        t = label_table({str(tmp_path)!r}, 3, score="analytic")
        q = dataset_quality({str(tmp_path)!r})
        assert q["scenes"] == 1
        assert "mujoco" not in [m for m in sys.modules if sys.modules[m] is not None]
        print(len(t))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    assert int(out.stdout.strip()) == int(L.valid.sum())
