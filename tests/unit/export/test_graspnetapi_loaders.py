"""Slow, optional: graspnetAPI 1.2.11's own loaders (`GraspNet.loadGrasp`, `loadCollisionLabels`,
`loadScenePointCloud`) on an export of GraspNet's full 300 x 12 x 4 grid (what loadGrasp hard-codes).

graspnetAPI does not install cleanly next to simgrasp (docs/interop.md says why), so it runs in its own
interpreter: set SIMGRASP_GRASPNETAPI_PYTHON to a Python where `import graspnetAPI` works, e.g. a venv
made as docs/interop.md shows. The test is skipped otherwise.
"""

from __future__ import annotations

import json
import os
import subprocess
import textwrap
from pathlib import Path

import numpy as np
import pytest

PY = os.environ.get("SIMGRASP_GRASPNETAPI_PYTHON")
pytestmark = [pytest.mark.slow, pytest.mark.skipif(not PY, reason="SIMGRASP_GRASPNETAPI_PYTHON not set")]

SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    from graspnetAPI import GraspNet
    root, out, scenes = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    g = GraspNet(root, camera="realsense", split="custom", sceneIds=scenes)
    coll = g.loadCollisionLabels(scenes)
    res = {}
    for sid in scenes:
        objs = g.getObjIds([sid])
        labels = g.loadGraspLabels(objs)
        for ann in (0, 1):
            gg = g.loadGrasp(sid, annId=ann, format="6d", camera="realsense", grasp_labels=labels,
                             collision_labels=coll, fric_coef_thresh=1.2)
            res[f"grasps_{sid}_{ann}"] = gg.grasp_group_array
            pts, _colors = g.loadScenePointCloud(sid, "realsense", ann, align=True, format="numpy")
            res[f"cloud_{sid}_{ann}"] = pts
        res[f"coll_{sid}"] = np.array([c.mean() for c in coll["scene_%04d" % sid]])
    np.savez(out, **res)
""")


@pytest.fixture(scope="module")
def graspnet_grid_export(small_library_dir, tmp_path_factory) -> tuple[Path, Path]:
    from dataset_helpers import tiny_scene_toml

    from simgrasp.candidates import CandidateConfig
    from simgrasp.export import GraspNet1BConfig, export_graspnet1b
    from simgrasp.labels.config import LabelConfig
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels
    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    d = tmp_path_factory.mktemp("gn_full")
    (d / "tiny.toml").write_text(tiny_scene_toml(split="seen", unique_objects=True))
    root = d / "dataset"
    run_scenes(ScenesConfig(count=2, seed=5, no_progress=True),
               ScenesInputs(d / "tiny.toml", library=small_library_dir), root)
    cand = CandidateConfig.graspnet(n_points=12, cache_dir=str(d / "cand_cache"))
    run_labels(LabelsConfig(LabelConfig(candidates=cand, physics_budget=0), threads=1, no_progress=True),
               LabelsInputs(), root)
    out = d / "graspnet"
    export_graspnet1b(root, out, GraspNet1BConfig())
    return root, out


def test_graspnetapi_loaders_read_simgrasps_labels(graspnet_grid_export, tmp_path):
    from simgrasp.core.transforms import invert_T
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.io.labels import load_scene_labels

    root, out = graspnet_grid_export
    meta = json.loads((out / "simgrasp_export.json").read_text())
    scenes = sorted(int(r["graspnet_id"]) for r in meta["scenes"].values())
    dump = tmp_path / "dump.npz"
    subprocess.run([PY, "-c", SCRIPT, str(out), str(dump), json.dumps(scenes)], check=True, timeout=600)
    z = np.load(dump)
    dset = SceneDataset(root)
    for rec in meta["scenes"].values():
        gid, sid = int(rec["graspnet_id"]), int(rec["scene_id"])
        L = load_scene_labels(root, sid)
        views = dset.views(sid)
        cells = np.flatnonzero(L.valid & np.isfinite(L.fc_score))
        gs = L.to_graspset(cells, 1.1 - L.fc_score.reshape(-1)[cells])
        np.testing.assert_allclose(z[f"coll_{gid}"], [((L.flags[a:b] & 3) != 0).mean() for a, b in
                                                        zip(L.object_point_offsets[:-1], L.object_point_offsets[1:])])
        for ann in (0, 1):
            arr = z[f"grasps_{gid}_{ann}"]  # [score, width, height, depth, R(9), t(3), object_id], camera frame
            assert len(arr) == len(cells) > 20
            T_cw = invert_T(views["T_world_camera"][ann])
            np.testing.assert_allclose(arr[:, 0], gs.score, atol=1e-6)
            np.testing.assert_allclose(arr[:, 1], gs.width, atol=1e-7)
            np.testing.assert_allclose(arr[:, 3], gs.depth, atol=1e-7)
            # graspnetAPI builds its 300 views in float32 (2 i pi phi reaches ~1900 rad): 1e-4-level round-off
            np.testing.assert_allclose(arr[:, 4:13].reshape(-1, 3, 3), T_cw[:3, :3] @ gs.rotation, atol=2e-4)
            np.testing.assert_allclose(arr[:, 13:16], gs.translation @ T_cw[:3, :3].T + T_cw[:3, 3], atol=1e-5)
            # loadScenePointCloud(align=True): the table frame, i.e. simgrasp's world, at 1 mm depth steps
            pts = z[f"cloud_{gid}_{ann}"]
            d = views["depth"][ann]
            assert len(pts) == int((d > 0).sum())
            from simgrasp.sensing.camera import depth_to_world_points

            _, pw, _ = depth_to_world_points(d, views["K"], views["T_world_camera"][ann])
            assert np.abs(pts - pw).max() < 1e-3
