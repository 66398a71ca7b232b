"""`simgrasp trial` on a one-scene dataset built from the shipped library's box."""

import json

import numpy as np
import pytest
from physics_scenes import topdown

from simgrasp.assets.library import Library
from simgrasp.core.errors import DatasetError
from simgrasp.io.atomic import atomic_write_json
from simgrasp.io.dataset import DATASET_KIND, shard_writer, write_meta
from simgrasp.io.grasps import save_graspgroup
from simgrasp.io.meta import SCHEMA_VERSION
from simgrasp.scenes.spec import SceneObject, SceneSpec


def _dataset(tmp_path):
    try:
        lib = Library.load()
    except DatasetError:
        pytest.skip("the built-in library is not built")
    boxes = [o for o in lib.objects if o.primitive and o.primitive["type"] == "box"]
    if not boxes:
        pytest.skip("no box primitive in the library")
    rec = min(boxes, key=lambda o: max(o.extents_m))
    hz = rec.primitive["size"][2]
    spec = SceneSpec(0, 0, "test", "seen", lib.hash,
                     (SceneObject(rec.name, (0.0, 0.0, hz), (1.0, 0.0, 0.0, 0.0), 0.8, rec.mass_kg),), settled=True)
    root = tmp_path / "ds"
    write_meta(root, {"kind": DATASET_KIND, "schema_version": SCHEMA_VERSION, "library_root": str(lib.root)})
    with shard_writer(root, 0, {"status": "accepted"}) as d:
        atomic_write_json(d / "scene.json", spec.to_json())
    width = 2 * rec.primitive["size"][0]
    return root, rec, hz, width


def test_trial_command_runs_grasps_and_writes_results(tmp_path, capsys):
    from simgrasp.cli import main

    root, _rec, hz, width = _dataset(tmp_path)
    if width > 0.09:
        pytest.skip("library box too wide for the gripper")
    g = topdown([[0, 0, hz], [0.2, 0.2, hz]], width, depth=hz - 0.002, object_id=0)  # tips 2 mm above the table
    gf = tmp_path / "g.npy"
    save_graspgroup(gf, g)
    out = tmp_path / "res.npz"
    rc = main(["trial", str(root), "--scene", "0", "--grasps", str(gf), "--out", str(out), "--fast"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "success" in text and "closed_on_air" in text
    with np.load(out, allow_pickle=False) as z:
        assert z["outcome"].tolist()[0] == 0 and json.loads(str(z["meta"]))["kind"] == "trial-results"


def test_a_width_at_the_limit_stored_as_float32_is_accepted(tmp_path, capsys):
    """Labels store widths in float32: the maximum opening 0.10 m reads back as 0.10000000149 m, which a
    grasp file written by simgrasp carries; `simgrasp trial` accepts it (and refuses 0.1001 m)."""
    from simgrasp.cli import main

    root, _rec, hz, _w = _dataset(tmp_path)
    g = topdown([[0, 0, hz]], float(np.float32(0.1)), depth=hz - 0.002, object_id=0)
    assert g.width[0] > 0.1
    gf = tmp_path / "g.npy"
    save_graspgroup(gf, g)
    assert main(["trial", str(root), "--scene", "0", "--grasps", str(gf), "--fast"]) == 0
    g.width[:] = 0.1001
    save_graspgroup(gf, g)
    assert main(["trial", str(root), "--scene", "0", "--grasps", str(gf), "--fast"]) != 0
    assert "width out of range" in capsys.readouterr().err


def test_trial_pictures_show_the_lift(tmp_path):
    """The PNG strip and the MP4 of one trial are written and show a real, changing scene."""
    import imageio.v3 as iio

    from simgrasp.cli import main

    root, _rec, hz, width = _dataset(tmp_path)
    if width > 0.09:
        pytest.skip("library box too wide for the gripper")
    gf = tmp_path / "g.npy"
    save_graspgroup(gf, topdown([[0, 0, hz]], width, depth=hz - 0.002, object_id=0))
    strip, video = tmp_path / "strip.png", tmp_path / "trial.mp4"
    rc = main(["trial", str(root), "--scene", "0", "--grasps", str(gf), "--fast",
               "--png-strip", str(strip), "--video", str(video)])
    assert rc == 0
    img = iio.imread(strip)
    assert img.ndim == 3 and img.shape[1] > 4 * img.shape[0]  # frames side by side
    w = img.shape[1] // 8
    assert np.abs(img[:, :w].astype(int) - img[:, -w:].astype(int)).mean() > 1.0  # first != last frame
    frames = iio.imread(video)
    assert frames.shape[0] > 10


def test_a_rejected_grasp_is_one_captioned_frame(tmp_path):
    """A grasp rejected before simulating (fingertips in the table) is drawn as one frame, not a trial."""
    import imageio.v3 as iio

    from simgrasp.cli import main

    root, _rec, hz, width = _dataset(tmp_path)
    if width > 0.09:
        pytest.skip("library box too wide for the gripper")
    gf = tmp_path / "g.npy"
    save_graspgroup(gf, topdown([[0, 0, hz]], width, depth=hz + 0.005, object_id=0))
    strip = tmp_path / "strip.png"
    assert main(["trial", str(root), "--scene", "0", "--grasps", str(gf), "--fast", "--png-strip", str(strip)]) == 0
    assert iio.imread(strip).shape[:2] == (240, 320)  # one frame


def test_pictures_show_the_trial_as_run():
    """The trajectory behind the pictures is the trial `run_trials` ran: same levers, same end state,
    ending where early exit stopped it."""
    from physics_scenes import box_record, library, scene

    from simgrasp.physics.config import TrialConfig
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.trajectory import picture_frames, trial_trajectory
    from simgrasp.physics.trials import run_trials

    lib = library(box_record("box5", (0.05, 0.05, 0.05), 0.2), box_record("far", (0.05, 0.05, 0.05), 0.2))
    sc = scene([("box5", (0, 0, 0.025), (1, 0, 0, 0), 0.5, 0.2), ("far", (0.2, 0.2, 0.025), (1, 0, 0, 0), 0.5, 0.2)])
    tm = TrialModel(sc, lib, TrialConfig.fast())
    for g in (topdown([[0, 0, 0.025]], 0.05), topdown([[0.09, 0, 0.025]], 0.05, yaw=np.pi / 2)):
        res = run_trials(tm, g)
        tr = trial_trajectory(tm, g)
        assert tr.result.equals(res) and len(tr.states) == 1 + res.steps[0]
        end = tm.object_pose(tr.states[-1])
        np.testing.assert_allclose(end[:, :3], res.final_pose[0, :, :3], atol=1e-12)
        idx, caps = picture_frames(tr)
        assert idx[-1] == len(tr.states) - 1 and caps[-1].endswith(res.reason_names[0])
    assert res.reason_names == ["closed_on_air"] and res.decided_at[0] == 1  # stopped after closing
