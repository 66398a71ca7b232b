"""What a grasp trial returns: `TrialResults` (struct of arrays) and its diagnostics' codes.

Pure numpy (no MuJoCo), so readers of stored results can import it. The outcome and reason vocabulary
lives in `simgrasp.core.vocabulary` (re-exported here for the physics modules); every reason is
documented in docs/dataset-format.md ("Trial outcomes").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from simgrasp.core.vocabulary import FAIL, INVALID, OUTCOMES, R_DROPPED, REASONS, SUCCESS

# Where a trial was decided (`TrialResults.decided_at`): -1 before any simulation (table, pre-grasp),
# else the index of the segment after which it was decided (simgrasp.physics.protocol.SEGMENTS).
DECIDED_BEFORE = -1
# Bits of `TrialResults.invalid_cause`.
CAUSE_NONFINITE, CAUSE_WARNING, CAUSE_TIME, CAUSE_SPEED, CAUSE_HAND = 1, 2, 4, 8, 16


@dataclass(eq=False)
class TrialResults:
    """Outcomes and diagnostics of N trials, as parallel arrays (first axis: trials).

    Diagnostics are taken where the trial was decided (the same point with and without early exit), so
    early exit changes only `steps` and `final_pose`.
    """

    outcome: np.ndarray  # (N,) int8: 0 success, 1 fail, 2 invalid (OUTCOMES)
    reason: np.ndarray  # (N,) int8 index into REASONS
    target: np.ndarray  # (N,) int64 object id of the target
    friction: np.ndarray  # (N,) pad-object friction coefficient mu
    lifted_height: np.ndarray  # (N,) m the target rose (when decided; NaN: not simulated)
    slip_distance: np.ndarray  # (N,) m target motion in the gripper frame, end of close -> decision (NaN: n/a)
    slip_angle: np.ndarray  # (N,) rad, same for rotation
    lifted_object: np.ndarray  # (N,) int64 the object that rose with the gripper (-1: none)
    n_lifted: np.ndarray  # (N,) objects that rose
    contacts_left: np.ndarray  # (N,) left pad - target contacts at the end of closing
    contacts_right: np.ndarray  # (N,) right pad - target contacts at the end of closing
    contacts_end: np.ndarray  # (N,) gripper - target contacts when decided
    contacts_other: np.ndarray  # (N,) gripper - other-object contacts at the end of closing
    contacts_table: np.ndarray  # (N,) gripper - table contacts at the end of closing
    table_depth: np.ndarray  # (N,) m, how far the gripper (at the grasp's width) at the grasp pose reaches
    #                          below the table top
    approach_error: np.ndarray  # (N,) m, hand distance from the grasp pose after the approach
    opening: np.ndarray  # (N,) m finger opening at the end of closing
    steps: np.ndarray  # (N,) simulated steps
    decided_at: np.ndarray  # (N,) int8: -1 before simulation, 0..3 the segment after which it was decided
    seed: np.ndarray  # (N,) int64 perturbation seed of robustness trials (-1: none)
    invalid_cause: np.ndarray  # (N,) int8 bits CAUSE_* (up to the decision)
    final_pose: np.ndarray  # (N, O, 7) every object's pos + quat wxyz in the trial's last simulated state

    def __len__(self) -> int:
        return int(self.outcome.shape[0])

    @property
    def success(self) -> np.ndarray:
        return self.outcome == SUCCESS

    @property
    def invalid(self) -> np.ndarray:
        return self.outcome == INVALID

    @property
    def reason_names(self) -> list[str]:
        return [REASONS[r] for r in self.reason]

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __getitem__(self, index) -> TrialResults:
        return TrialResults(**{k: v[index] for k, v in self.arrays().items()})

    @staticmethod
    def concatenate(parts: Sequence[TrialResults]) -> TrialResults:
        """Results of several runs in order; `final_pose` is padded with NaN to the largest object count."""
        n_obj = max((p.final_pose.shape[1] for p in parts), default=0)
        out = {}
        for f in fields(TrialResults):
            arrs = [getattr(p, f.name) for p in parts]
            if f.name == "final_pose":
                arrs = [np.concatenate([a, np.full((a.shape[0], n_obj - a.shape[1], 7), np.nan)], axis=1) for a in arrs]
            out[f.name] = np.concatenate(arrs) if arrs else np.zeros(0)
        return TrialResults(**out)

    def equals(self, other: TrialResults, *, ignore: Sequence[str] = ()) -> bool:
        """Bit-identical outcomes and diagnostics (NaN == NaN), except the fields in `ignore`."""
        a, b = self.arrays(), other.arrays()
        return all(a[k].shape == b[k].shape and np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f")
                   for k in a if k not in ignore)

    def summary(self) -> dict[str, int]:
        """Counts per reason."""
        return {name: int(np.sum(self.reason == k)) for k, name in enumerate(REASONS)}

    @staticmethod
    def empty(n: int, rest_poses: np.ndarray) -> TrialResults:
        """N undecided trials of a scene whose objects rest at `rest_poses` (O, 7)."""
        f = lambda v: np.full(n, v, dtype=np.float64)
        i = lambda v, dt=np.int64: np.full(n, v, dtype=dt)
        return TrialResults(
            outcome=i(FAIL, np.int8), reason=i(R_DROPPED, np.int8), target=i(-1), friction=f(np.nan),
            lifted_height=f(np.nan), slip_distance=f(np.nan), slip_angle=f(np.nan), lifted_object=i(-1),
            n_lifted=i(0), contacts_left=i(0), contacts_right=i(0), contacts_end=i(0), contacts_other=i(0),
            contacts_table=i(0), table_depth=f(np.nan), approach_error=f(np.nan), opening=f(np.nan),
            steps=i(0), decided_at=i(DECIDED_BEFORE, np.int8), seed=i(-1), invalid_cause=i(0, np.int8),
            final_pose=np.tile(np.asarray(rest_poses, dtype=np.float64)[None], (n, 1, 1)),
        )


def result_lines(res: TrialResults, scores: np.ndarray | None = None) -> list[str]:
    """One text line per trial (outcome, reason, lift, slip[, physical score]) and a summary line."""
    import json

    w = max(len(r) for r in REASONS)
    head = (f"{'grasp':>5s} {'target':>6s} {'mu':>5s} {'outcome':8s} {'reason':{w}s} {'lift cm':>7s} {'slip cm':>7s} "
            f"{'slip deg':>8s}" + (f" {'score':>5s}" if scores is not None else ""))
    lines = [head]
    for k in range(len(res)):
        line = (f"{k:5d} {res.target[k]:6d} {res.friction[k]:5.2f} {OUTCOMES[res.outcome[k]]:8s} "
                f"{REASONS[res.reason[k]]:{w}s} {100 * res.lifted_height[k]:7.1f} {100 * res.slip_distance[k]:7.2f} "
                f"{np.degrees(res.slip_angle[k]):8.1f}")
        lines.append(line + (f" {scores[k]:5.2f}" if scores is not None else ""))
    lines.append(json.dumps(res.summary()))
    return lines


def write_trial_results(path, res: TrialResults, config, scores=None, *, parent=None, **extra) -> None:
    """Write results as an `.npz` of the TrialResults arrays (+ physical scores) with a JSON `meta` string
    (artifact metadata: kind "trial-results", the trial config, the grasp file's hash as parent)."""
    import json

    from simgrasp.io.atomic import atomic_save_npz
    from simgrasp.io.hashing import sha256_file
    from simgrasp.io.meta import artifact_meta
    from simgrasp.physics.config import ENGINE_VERSION

    meta = artifact_meta("trial-results", config, seed=config.seed, engine_version=ENGINE_VERSION,
                         parent_hash=sha256_file(parent) if parent is not None else None,
                         reasons=list(REASONS), outcomes=list(OUTCOMES), **extra)
    arrays = res.arrays()
    if scores is not None:
        arrays.update(physical_score=scores.score, score_tested=scores.tested, score_frictions=scores.frictions)
    atomic_save_npz(path, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
