"""The shared vocabulary: codes written into label files never change meaning."""

from __future__ import annotations

import numpy as np
import pytest

from simgrasp.core import vocabulary as voc

# The codes stored in existing labels.npz / trial-result files (phys_reason, phys_outcome): a reorder, a
# rename or a removal changes what old files say, so it must fail here. Append new entries only.
PINNED_REASONS = {
    0: "success",
    1: "collision_at_pregrasp",
    2: "collision_on_approach",
    3: "closed_on_air",
    4: "dropped",
    5: "slipped",
    6: "wrong_object",
    7: "invalid",
    8: "gripper_in_table",
    9: "lifted_after_blocked_approach",
}
PINNED_OUTCOMES = {0: "success", 1: "fail", 2: "invalid"}


def test_reason_codes_and_names_are_pinned():
    assert dict(enumerate(voc.REASONS[: len(PINNED_REASONS)])) == PINNED_REASONS
    named = {voc.R_SUCCESS: "success", voc.R_PREGRASP: "collision_at_pregrasp",
             voc.R_APPROACH: "collision_on_approach", voc.R_AIR: "closed_on_air", voc.R_DROPPED: "dropped",
             voc.R_SLIPPED: "slipped", voc.R_WRONG: "wrong_object", voc.R_INVALID: "invalid",
             voc.R_TABLE: "gripper_in_table", voc.R_LIFTED_BLOCKED: "lifted_after_blocked_approach"}
    assert {code: voc.REASONS[code] for code in named} == named
    assert len(set(voc.REASONS)) == len(voc.REASONS)


def test_outcome_codes_and_names_are_pinned():
    assert dict(enumerate(voc.OUTCOMES)) == PINNED_OUTCOMES
    assert (voc.SUCCESS, voc.FAIL, voc.INVALID) == (0, 1, 2)
    assert voc.UNTESTED not in PINNED_OUTCOMES


def test_outcome_of_every_reason():
    out = voc.outcome_of(np.arange(len(voc.REASONS)))
    assert out.dtype == np.int8
    want = [voc.SUCCESS if r == "success" else voc.INVALID if r == "invalid" else voc.FAIL for r in voc.REASONS]
    assert out.tolist() == want


def test_the_physics_results_and_label_files_use_these_codes():
    from simgrasp.physics import results

    # one home: the physics module reads the same objects, it keeps no copy
    assert results.REASONS is voc.REASONS and results.OUTCOMES is voc.OUTCOMES
    import simgrasp.io.labels as fmt

    assert not hasattr(fmt, "REASONS") and not hasattr(fmt, "OUTCOMES")


def test_graspnet_label_score():
    mu = np.array([0.1, 0.4, 1.0, np.nan, 0.2], np.float32)
    s = voc.graspnet_label_score(mu)
    assert s.dtype == np.float64
    np.testing.assert_array_equal(s, np.where(np.isnan(mu), 0.0, 1.1 - mu.astype(np.float64)))
    assert s[3] == 0.0 and s[1] == pytest.approx(0.7)
    assert voc.graspnet_label_score(0.5).shape == () and float(voc.graspnet_label_score(0.5)) == pytest.approx(0.6)


def test_shard_names_round_trip():
    assert voc.scene_dir_name(42) == "scene_00042"
    assert voc.scene_dir_name(np.int64(7)) == "scene_00007"
    assert voc.scene_file_name(3, ".npz") == "scene_00003.npz"
    assert voc.scene_id_of("scene_00042") == 42
    for other in ("scene_", "scene_00042.tmp-1", "labels.npz", "scene_0x10", "Scene_00001"):
        assert voc.scene_id_of(other) is None
    assert all(voc.scene_id_of(voc.scene_dir_name(i)) == i for i in (0, 1, 99999, 123456))


def test_graspnet1b_names_its_own_layout_apart():
    from simgrasp.export.graspnet1b import graspnet1b_scene_name

    assert graspnet1b_scene_name(100) == "scene_0100"
    assert graspnet1b_scene_name(100) != voc.scene_dir_name(100)


def test_the_documented_reason_table_matches_the_codes():
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[3] / "docs" / "dataset-format.md").read_text()
    rows = re.findall(r"^\| (\d+) \| `([a-z_]+)` \| (success|fail|invalid) \|", doc, flags=re.MULTILINE)
    assert [(int(c), name) for c, name, _ in rows] == list(enumerate(voc.REASONS))
    assert [voc.OUTCOMES.index(o) for _, _, o in rows] == voc.outcome_of(np.arange(len(voc.REASONS))).tolist()
