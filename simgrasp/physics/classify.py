"""The decision rules of a grasp trial, as pure functions of what the engine measures at each boundary.

A trial is decided once, at the first boundary whose rule decides it, with and without early exit
(early exit only stops simulating decided trials). Every function takes arrays over trials and returns
reason codes (`simgrasp.core.vocabulary.REASONS`), -1 where the boundary does not decide.

* before simulation: the gripper at the grasp pose in the table by the one collision rule ->
  `gripper_in_table`; a pre-grasp collision by that rule -> `collision_at_pregrasp`
  (`simgrasp.physics.checks`, `simgrasp.gripper.collision`);
* after the approach: the hand farther than `approach_tolerance` from the grasp pose is *blocked*
  (never a success). Blocked with no part of the target between the fingers where the hand stopped ->
  `collision_on_approach` (closing there cannot take hold of it); blocked with the target between them
  is not decided yet: what happens to the object is still to be seen;
* after closing: neither pad touches an object, or the fingers shut -> `closed_on_air` (blocked:
  `collision_on_approach`);
* after lifting: blocked -> `lifted_after_blocked_approach` when the target rose at least
  `lifted_fraction * lift_height` (a failure: the commanded grasp was not executed, a shallower one
  was), else `collision_on_approach`; not blocked and the target rose less -> `wrong_object` when
  another object rose, else `dropped`;
* end: the target lifted and moved less than `slip_distance` / `slip_angle` in the gripper frame since
  the end of closing -> `success`; lifted but moved more -> `slipped`; else as after lifting;
* `invalid` at the first segment with a numerical failure before the decision.
"""

from __future__ import annotations

import numpy as np

from simgrasp.core.vocabulary import (
    R_AIR,
    R_APPROACH,
    R_DROPPED,
    R_LIFTED_BLOCKED,
    R_SLIPPED,
    R_SUCCESS,
    R_WRONG,
)
from simgrasp.physics.config import TrialConfig

UNDECIDED = -1
_AIR_OPENING = 0.0005  # m; fingers closer than this have shut on nothing


def after_approach(error: np.ndarray, between: np.ndarray, config: TrialConfig) -> tuple[np.ndarray, np.ndarray]:
    """(reason codes, blocked) from the hand's distance (m) from the grasp pose after the approach and
    whether the target lies between the fingers there."""
    blocked = ~(np.asarray(error, dtype=np.float64) <= config.approach_tolerance)
    reason = np.where(blocked & ~np.asarray(between, dtype=bool), R_APPROACH, UNDECIDED).astype(np.int8)
    return reason, blocked


def after_close(touching: np.ndarray, opening: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    """Reason codes from pad contact with any object and the finger opening (m) at the end of closing."""
    air = ~np.asarray(touching, dtype=bool) | (np.asarray(opening) < _AIR_OPENING)
    return np.where(air, np.where(blocked, R_APPROACH, R_AIR), UNDECIDED).astype(np.int8)


def after_lift(target_rise: np.ndarray, other_rose: np.ndarray, blocked: np.ndarray, config: TrialConfig) -> np.ndarray:
    """Reason codes from the target's rise (m) and whether another object rose, after the lift."""
    lifted = np.asarray(target_rise) >= config.lifted_fraction * config.lift_height
    blocked_reason = np.where(lifted, R_LIFTED_BLOCKED, R_APPROACH)
    open_reason = np.where(lifted, UNDECIDED, np.where(other_rose, R_WRONG, R_DROPPED))
    return np.where(blocked, blocked_reason, open_reason).astype(np.int8)


def at_end(target_rise: np.ndarray, other_rose: np.ndarray, slip_distance: np.ndarray, slip_angle: np.ndarray,
           config: TrialConfig) -> np.ndarray:
    """Reason codes at the end of the trial (every trial still undecided is decided here)."""
    lifted = np.asarray(target_rise) >= config.lifted_fraction * config.lift_height
    held = (np.asarray(slip_distance) <= config.slip_distance) & (np.asarray(slip_angle) <= config.slip_angle)
    lifted_reason = np.where(held, R_SUCCESS, R_SLIPPED)
    return np.where(lifted, lifted_reason, np.where(other_rose, R_WRONG, R_DROPPED)).astype(np.int8)
