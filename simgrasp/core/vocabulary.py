"""The vocabulary every stage shares: trial outcome and reason codes, GraspNet's label score, shard names.

One home for meaning that is written into files and read back by other layers (physics writes the codes,
io stores them in labels.npz, labels / corrupt / data / evaluate / export read them). The integer codes are
stored in existing label files: never reorder or remove an entry, append new ones
(`tests/unit/core/test_vocabulary.py` pins every code and name). Every reason is documented in
docs/dataset-format.md ("Trial outcomes"). Pure numpy.
"""

from __future__ import annotations

import numpy as np

# --- trial outcomes and reasons ------------------------------------------------------------------------

# Codes are indices; new reasons are appended so that old codes keep their meaning.
REASONS: tuple[str, ...] = (
    "success",
    "collision_at_pregrasp",
    "collision_on_approach",
    "closed_on_air",
    "dropped",
    "slipped",
    "wrong_object",
    "invalid",
    "gripper_in_table",
    "lifted_after_blocked_approach",
)
R_SUCCESS = 0
R_PREGRASP = 1
R_APPROACH = 2
R_AIR = 3
R_DROPPED = 4
R_SLIPPED = 5
R_WRONG = 6
R_INVALID = 7
R_TABLE = 8
R_LIFTED_BLOCKED = 9

OUTCOMES: tuple[str, ...] = ("success", "fail", "invalid")
SUCCESS = 0
FAIL = 1
INVALID = 2
# A label cell no trial verified (labels.npz `phys_outcome` is never this; label tables use it).
UNTESTED = -1


def outcome_of(reason: np.ndarray) -> np.ndarray:
    """Outcome codes (int8) of reason codes: success, invalid, every other reason a failure."""
    r = np.asarray(reason)
    return np.where(r == R_SUCCESS, SUCCESS, np.where(r == R_INVALID, INVALID, FAIL)).astype(np.int8)


# --- GraspNet's label score ----------------------------------------------------------------------------

# graspnetAPI's label score of a grasp that holds at friction mu (and not at a lower mu of its list).
GRASPNET_SCORE_OFFSET = 1.1


def graspnet_label_score(mu: np.ndarray | float) -> np.ndarray:
    """GraspNet's label score (float64): 1.1 - mu where a mu holds (finite), 0 where none does (NaN)."""
    m = np.asarray(mu, np.float64)
    return np.where(np.isfinite(m), GRASPNET_SCORE_OFFSET - m, 0.0)


# --- shard naming --------------------------------------------------------------------------------------

SCENE_DIR_PREFIX = "scene_"


def scene_dir_name(scene_id: int) -> str:
    """The name of scene `scene_id`'s shard folder (`scene_00042`) under `<dataset>/scenes/`."""
    return f"{SCENE_DIR_PREFIX}{int(scene_id):05d}"


def scene_file_name(scene_id: int, suffix: str) -> str:
    """A per-scene file named like its shard (`scene_00042.npz`), e.g. one scene of an overlay."""
    return scene_dir_name(scene_id) + suffix


def scene_id_of(name: str) -> int | None:
    """The scene id a shard name (`scene_00042`) spells, None for any other name."""
    if not name.startswith(SCENE_DIR_PREFIX):
        return None
    tail = name[len(SCENE_DIR_PREFIX):]
    return int(tail) if tail.isdigit() else None
