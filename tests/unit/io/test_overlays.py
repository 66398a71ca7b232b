"""The corruption overlay format (simgrasp.io.overlays): writer, readers, atomicity, hashes, names."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from simgrasp.core.errors import DatasetError, InputError
from simgrasp.io import overlays as ov
from simgrasp.io.hashing import sha256_file
from simgrasp.io.labels import LABEL_SEMANTICS, LABELS_JSON, LABELS_META, LABELS_NPZ, LABELS_SCHEMA_VERSION


def _arrays(n: int = 5, offset: bool = False) -> dict[str, np.ndarray]:
    a = {"observed": np.array([1, 0, 1, 1, 0][:n], bool), "angle_index": np.arange(n), "width": np.linspace(0, 0.1, n),
         "score": np.array([0.2, np.nan, 0.4, np.nan, 1.0][:n]), "changed": np.zeros(n, bool)}
    if offset:
        a["center_offset"] = np.ones((n, 3))
    return a


@pytest.fixture
def fake_dataset(tmp_path):
    """Just the clean label files an overlay hashes (contents are opaque to these tests)."""
    root = tmp_path / "ds"
    for sid in (0, 2):
        shard = root / "scenes" / f"scene_{sid:05d}"
        shard.mkdir(parents=True)
        (shard / LABELS_NPZ).write_bytes(f"labels {sid}".encode())
        (shard / LABELS_JSON).write_text(json.dumps({"label_schema_version": LABELS_SCHEMA_VERSION,
                                                               "label_semantics": LABEL_SEMANTICS,
                                                               "labels_npz_sha256": sha256_file(shard / LABELS_NPZ)}))
    (root / LABELS_META).write_text("{}")
    return root


def _meta(**kw):
    return {"kind": ov.OVERLAY_KIND, "overlay_schema_version": ov.OVERLAY_SCHEMA_VERSION, **kw}


def test_round_trip_dtypes_and_listing(fake_dataset):
    with ov.overlay_writer(fake_dataset, "m") as w:
        w.write_scene(0, _arrays())
        w.write_scene(2, _arrays(offset=True))
        w.write_meta(_meta(scenes={}))
    assert ov.list_overlays(fake_dataset) == ["m"]
    a = ov.read_overlay_scene(fake_dataset, "m", 0)
    assert set(a) == set(ov.OVERLAY_ARRAYS)
    for k, (dtype, _) in ov.OVERLAY_ARRAYS.items():
        assert a[k].dtype == np.dtype(dtype)
    assert np.array_equal(a["score"], _arrays()["score"].astype(np.float32), equal_nan=True)
    b = ov.read_overlay_scene(fake_dataset, "m", 2)
    assert b["center_offset"].shape == (5, 3) and b["center_offset"].dtype == np.float32
    d = ov.overlay_dir(fake_dataset, "m")
    assert sorted(p.name for p in d.iterdir()) == ["meta.json", "scene_00000.npz", "scene_00002.npz"]
    assert ov.read_overlay_meta(fake_dataset, "m")["kind"] == ov.OVERLAY_KIND
    with pytest.raises(DatasetError, match="no scene 1"):
        ov.read_overlay_scene(fake_dataset, "m", 1)


def test_unit_masks_round_trip(fake_dataset):
    hidden = np.random.default_rng(0).random((7, 5)) < 0.5
    with ov.overlay_writer(fake_dataset, "u") as w:
        w.write_scene(0, {"hidden": hidden, "scaled": np.zeros((7, 5))})
        w.write_meta(_meta(scenes={}, unit=ov.UNIT_POINT_VIEW))
    a = ov.read_overlay_scene(fake_dataset, "u", 0)
    assert sorted(a) == ["hidden", "scaled"] and a["hidden"].dtype == bool and np.array_equal(a["hidden"], hidden)
    with pytest.raises(InputError, match="exactly"):
        ov.overlay_scene_bytes({"hidden": hidden})
    with pytest.raises(InputError, match=r"\(P, V\) alike"):
        ov.overlay_scene_bytes({"hidden": hidden, "scaled": np.zeros((7, 4))})


def test_bytes_are_deterministic():
    assert ov.overlay_scene_bytes(_arrays()) == ov.overlay_scene_bytes(_arrays())
    other = _arrays()
    other["observed"][0] = False
    assert ov.overlay_scene_bytes(other) != ov.overlay_scene_bytes(_arrays())


def test_shapes_and_names_are_checked():
    bad = _arrays()
    bad["width"] = bad["width"][:3]
    with pytest.raises(InputError, match="'width' has shape"):
        ov.overlay_scene_bytes(bad)
    bad = _arrays()
    del bad["changed"]
    with pytest.raises(InputError, match="missing \\['changed'\\]"):
        ov.overlay_scene_bytes(bad)
    with pytest.raises(InputError, match="unknown \\['extra'\\]"):
        ov.overlay_scene_bytes({**_arrays(), "extra": np.zeros(5)})
    for name in ("", "a/b", "..", "x.tmp-3", "-a", "a" * 101):
        with pytest.raises(InputError, match="overlay name"):
            ov.check_name(name)
    assert ov.check_name("missing-0.5_seed=1") == "missing-0.5_seed=1"


def test_writes_are_all_or_nothing(fake_dataset):
    with pytest.raises(RuntimeError), ov.overlay_writer(fake_dataset, "m") as w:
        w.write_scene(0, _arrays())
        raise RuntimeError("killed")
    with pytest.raises(DatasetError, match="meta.json was not written"), ov.overlay_writer(fake_dataset, "m") as w:
        w.write_scene(0, _arrays())
    corr = fake_dataset / ov.CORRUPTIONS_DIR
    assert list(corr.iterdir()) == [] and ov.list_overlays(fake_dataset) == []
    with pytest.raises(InputError, match="kind"), ov.overlay_writer(fake_dataset, "m") as w:
        w.write_meta({"kind": "other"})


def test_overwrite_only_when_asked(fake_dataset):
    for flag in (False, True):
        with ov.overlay_writer(fake_dataset, "m", overwrite=flag) as w:
            w.write_scene(0, _arrays())
            w.write_meta(_meta(version=int(flag)))
    assert ov.read_overlay_meta(fake_dataset, "m")["version"] == 1
    with pytest.raises(DatasetError, match="already exists"), ov.overlay_writer(fake_dataset, "m"):
        pass


def test_meta_kind_and_schema_checked(fake_dataset):
    d = ov.overlay_dir(fake_dataset, "x")
    d.mkdir(parents=True)
    (d / "meta.json").write_text(json.dumps({"kind": "labels"}))
    with pytest.raises(DatasetError, match="rewrite it with `simgrasp corrupt"):
        ov.read_overlay_meta(fake_dataset, "x")
    with pytest.raises(DatasetError, match="no corruption overlay 'y'"):
        ov.read_overlay_meta(fake_dataset, "y")


def test_clean_labels_hash(fake_dataset):
    h, per = ov.clean_labels_hash(fake_dataset)
    assert sorted(per) == [0, 2] and ov.clean_labels_hash(fake_dataset)[0] == h
    (fake_dataset / "scenes" / "scene_00002" / LABELS_NPZ).write_bytes(b"relabelled")
    h2, per2 = ov.clean_labels_hash(fake_dataset)
    assert h2 != h and per2[0] == per[0] and per2[2] != per[2]
    (fake_dataset / LABELS_META).write_text('{"x": 1}')
    assert ov.clean_labels_hash(fake_dataset)[0] not in (h, h2)
    (fake_dataset / LABELS_META).unlink()
    with pytest.raises(DatasetError, match="no labels"):
        ov.clean_labels_hash(fake_dataset)


def test_reader_side_imports_nothing_heavy():
    code = ("import sys; import simgrasp.io.overlays, simgrasp.corrupt; "
            "print(','.join(m for m in ('torch', 'mujoco', 'open3d', 'trimesh') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == ""
