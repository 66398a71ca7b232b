"""The label semantics record the collision rule, the MuJoCo release and its outcome-changing options;
labels made under other semantics are refused with the command that relabels."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest
from label_helpers import label_dataset, lone_box_spec, make_scenes_dataset, tiny_config

from simgrasp.core.errors import DatasetError, SimulationError
from simgrasp.io import labels as fmt

REPO = Path(__file__).resolve().parents[3]


def test_semantics_name_the_rule_the_release_and_the_options():
    from simgrasp.gripper.collision import GRAZE

    s = fmt.LABEL_SEMANTICS
    assert s["collision_graze_m"] == GRAZE == 0.001
    assert s["mujoco"] == mujoco.__version__  # the pinned release is the installed one
    assert s["mujoco_options"] == {"multiccd": True, "nativeccd": True}
    pin = [ln.strip() for ln in (REPO / "pyproject.toml").read_text().splitlines() if ln.strip().startswith('"mujoco')]
    assert pin == [f'"mujoco=={s["mujoco"]}",']


def test_candidate_cache_keys_carry_the_semantics():
    from simgrasp.candidates import CandidateConfig

    key = CandidateConfig().object_stage_key()
    assert key["analytic_version"] == fmt.LABEL_SEMANTICS["analytic"] == 3
    assert key["collision_graze_m"] == fmt.LABEL_SEMANTICS["collision_graze_m"]


def test_trial_models_carry_the_recorded_options_and_refuse_another_release(monkeypatch, cube_library):
    from simgrasp.physics.model import TrialModel

    spec, lib = lone_box_spec(cube_library), cube_library
    m = TrialModel(spec, lib).model
    assert not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_MULTICCD.value
    assert not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_NATIVECCD.value
    monkeypatch.setattr(mujoco, "__version__", "9.9.9")
    with pytest.raises(SimulationError, match=f"pip install mujoco=={fmt.LABEL_SEMANTICS['mujoco']}"):
        TrialModel(spec, lib)


@pytest.fixture(scope="module")
def labelled(tmp_path_factory, cube_library):
    root = make_scenes_dataset(tmp_path_factory.mktemp("sem") / "ds", cube_library, 1)
    label_dataset(root, tiny_config(tmp_path_factory.mktemp("sem_cache"), budget=2))
    return root


@pytest.mark.parametrize("old", [
    {"physics_engine": 2, "analytic": 2},  # before the one collision rule: no walls, a sampled graze
    {**fmt.LABEL_SEMANTICS, "mujoco": "3.3.0"},  # another MuJoCo release
    {**fmt.LABEL_SEMANTICS, "mujoco_options": {"multiccd": False, "nativeccd": True}},
])
def test_labels_of_other_semantics_are_refused_with_the_rerun_command(labelled, tmp_path, old):
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(labelled, root)
    for shard in sorted((root / "scenes").glob("scene_*")):
        rec = json.loads((shard / fmt.LABELS_JSON).read_text())
        rec["label_semantics"] = old
        (shard / fmt.LABELS_JSON).write_text(json.dumps(rec))
    with pytest.raises(DatasetError) as e:
        fmt.load_scene_labels(root, 0)
    assert "\n" not in str(e.value) and f"simgrasp label {root} --overwrite" in str(e.value)
    # Through the command line: `simgrasp stats` refuses in one line naming the command.
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-c", "import sys; from simgrasp.cli import main; sys.exit(main())",
                           "stats", str(root)], capture_output=True, text=True, env=env, cwd=REPO, check=False)
    assert done.returncode != 0
    err = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert len(err) == 1 and f"simgrasp label {root} --overwrite" in err[0], done.stderr
