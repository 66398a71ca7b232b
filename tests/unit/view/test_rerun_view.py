"""`simgrasp view`: a real scene written to an .rrd headless and read back with Rerun's own reader."""

from __future__ import annotations

import numpy as np
import pytest

rr = pytest.importorskip("rerun")


def _chunks(path):
    from rerun.chunk import RrdReader

    return RrdReader(path).stream().to_chunks()


def _column(chunk, suffix):
    rb = chunk.to_record_batch()
    name = next(n for n in rb.schema.names if n.endswith(suffix))
    return rb.column(name).to_pylist()


def test_view_writes_scene_clouds_labels_planner_and_trial(gn_dataset, tmp_path):
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.io.labels import load_scene_labels
    from simgrasp.view import ViewConfig, view_scene

    rrd = tmp_path / "scene.rrd"
    cfg = ViewConfig(scene=0, planner="analytic", top_k=3, execute=True, trial=0, trial_fps=20.0)
    rep = view_scene(gn_dataset, cfg, save=rrd)
    assert rrd.is_file() and rep["planned"] == 3 and len(rep["outcomes"]) == 3 and rep["trial"]["frames"] > 10
    assert set(rep["outcomes"]) <= {"success", "fail", "invalid"}  # names, not codes
    chunks = _chunks(rrd)
    paths = {c.entity_path for c in chunks}
    dset = SceneDataset(gn_dataset)
    n_views = len(dset.views(0)["K"])
    n_obj = len(dset.scene_json(0)["objects"])
    for v in range(n_views):
        assert {f"/world/cameras/view_{v}", f"/world/cameras/view_{v}/rgb", f"/world/cameras/view_{v}/depth",
                f"/world/cameras/view_{v}/segmentation",
                f"/world/clouds/view_{v}"} <= paths
        rgb = next(c for c in chunks if c.entity_path == f"/world/cameras/view_{v}/rgb")
        fmt = _column(rgb, "Image:format")[0][0]
        h, w = dset.views(0)["depth"][v].shape
        assert (fmt["height"], fmt["width"]) == (h, w)
        img = np.asarray(_column(rgb, "Image:buffer")[0][0], dtype=np.uint8).reshape(h, w, 3)
        seg = dset.views(0)["segmentation"][v]
        assert img[seg >= 0].std() > 5 and not np.array_equal(img[seg >= 0].mean(0), img[seg < 0].mean(0))
        pts, ids = dset.cloud(0, v)
        c = next(c for c in chunks if c.entity_path == f"/world/clouds/view_{v}")
        assert len(_column(c, "Points3D:positions")[0]) == len(pts)
        np.testing.assert_array_equal(_column(c, "Points3D:class_ids")[0], ids.astype(np.int64) + 1)
    assert all(f"/world/scene/obj_{i}" in paths for i in range(n_obj))  # every object's body and its mesh
    assert any(p.startswith("/world/scene/obj_0/g") for p in paths)
    lab = next(c for c in chunks if c.entity_path == "/world/labels")
    L = load_scene_labels(gn_dataset, 0)
    assert len(_column(lab, "LineStrips3D:strips")[0]) == 2 * min(300, int(L.valid.sum()))  # U + stem per grasp
    assert "/world/planner/analytic" in paths
    # the trial: gripper and objects move on the "trial" timeline
    hand = [c for c in chunks if c.entity_path == "/world/trial/gripper_hand" and "trial" in c.timeline_names]
    xyz = np.array([t for c in hand for t in _column(c, "Transform3D:translation")]).reshape(-1, 3)
    assert len(xyz) == rep["trial"]["frames"] and np.ptp(xyz[:, 2]) > 0.05  # approached, then lifted


def test_view_needs_somewhere_to_show(gn_dataset):
    from simgrasp.core.errors import InputError
    from simgrasp.view import ViewConfig, view_scene

    with pytest.raises(InputError, match="--save"):
        view_scene(gn_dataset, ViewConfig(scene=0))
