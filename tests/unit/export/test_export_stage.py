"""The export stage from the command line: `--out` is where every format writes (a GraspGroup file, an
export folder), `--scenes` takes scene ids, and the report's figures are typed per format."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from simgrasp.cli import find_command, main
from simgrasp.cli.app import UsageError, parse_command
from simgrasp.stages.export import ExportConfig, ExportInputs, run_export


def _parse(*argv: str):
    found = find_command(list(argv))
    assert not isinstance(found, str), found
    return parse_command(found[0], found[1], prog=f"simgrasp {found[0].name}")


def test_export_flags_are_typed():
    c = _parse("export", "d", "--format", "graspnet1b", "--scenes", "0", "3", "--out", "gn")
    assert c.config.graspnet1b.scenes == (0, 3) and c.out == Path("gn")
    assert _parse("export", "d", "--scene", "1", "--out", "g.npy").config.graspnet1b.scenes == "all"
    with pytest.raises(UsageError, match="--ply"):
        _parse("export", "d", "--format", "graspnet1b", "--ply", "c.ply", "--out", "gn")
    with pytest.raises(UsageError, match="--grasps"):  # the grasps a command reads elsewhere; export writes --out
        _parse("export", "d", "--scene", "0", "--grasps", "g.npy")


def test_simgrasp_export_json_records_the_settings_in_their_written_form():
    from simgrasp.export import GraspNet1BConfig

    assert GraspNet1BConfig().record() == {
        "split": "auto", "overlay": None, "score": "analytic", "labels": "auto", "camera": "realsense", "rgb": True,
        "factor_depth": 1000.0, "first_id": None, "scene_ids": None, "size": "any", "model_spacing": 0.001,
        "sdf_dim": 100, "mu_thresh": 0.55, "pos_ratio_thresh": 0.8}
    rec = GraspNet1BConfig(no_rgb=True, scenes=(1, 2)).record()
    assert rec["rgb"] is False and rec["scene_ids"] == [1, 2]


def test_graspgroup_report_is_the_file_written(gn_dataset, tmp_path):
    rep = run_export(ExportConfig(scene=0, ply=tmp_path / "c.ply"), ExportInputs(gn_dataset), tmp_path / "g.npy")
    g = np.load(tmp_path / "g.npy")
    assert rep.graspgroup is not None and rep.graspnet1b is None and rep.dump is None
    assert g.shape == (rep.graspgroup.n, 17) and rep.graspgroup.ply == str(tmp_path / "c.ply")
    assert rep.graspgroup.points and (tmp_path / "c.ply").is_file()
    assert json.loads(json.dumps(rep.to_json()))["graspgroup"]["n"] == rep.graspgroup.n


def test_graspnet1b_export_into_a_new_folder_from_the_command_line(gn_dataset, tmp_path, capsys):
    out = tmp_path / "NEW"
    assert main(["export", str(gn_dataset), "--format", "graspnet1b", "--scenes", "0", "--no-rgb",
                 "--no-progress", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["out"] == str(out) and sum(len(v) for v in printed["splits"].values()) == 1
    assert (out / "simgrasp_export.json").is_file()
