"""Physical scores (GraspNet's meaning, with physics) and robustness trials.

Physical score of a grasp: the smallest friction coefficient mu in `config.frictions` at which its
trial succeeds (NaN when it fails at every mu). The search is a bisection over the sorted list: first
the largest mu (a failure there ends the search), then halving the interval between the largest known
failure and the smallest known success. A list of 10 values takes at most 5 trials per grasp instead
of 10; every round is one batched `run_trials` call over all grasps still searching. Where success is
not monotone in mu the bisection returns a mu at which the trial succeeds and whose next lower tested
mu fails, and `tested` holds every outcome it saw. This is the only bisection in simgrasp (the labels'
physics stage and physics evaluation call it); its first round's trials are kept whole (`at_max`).

Robustness: `robustness_trials` repeats each grasp under perturbed pose and friction; trial k of grasp
i draws its perturbation from seed `derive_seed(config.seed, i, k)`, stored with its result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simgrasp.core.grasp import GraspSet
from simgrasp.core.rng import derive_seed, make_rng
from simgrasp.core.transforms import axis_angle_to_quat, quat_to_mat
from simgrasp.core.vocabulary import INVALID, SUCCESS, UNTESTED
from simgrasp.physics.model import TrialModel
from simgrasp.physics.results import TrialResults
from simgrasp.physics.trials import run_trials


@dataclass(eq=False)
class PhysicalScores:
    """Per grasp: score (smallest succeeding mu, NaN if none), every tested outcome, the largest-mu trials."""

    score: np.ndarray  # (N,) mu, NaN: fails at every mu in the list
    frictions: np.ndarray  # (M,) the list searched
    tested: np.ndarray  # (N, M) int8: -1 untested, else the outcome code (0 success, 1 fail, 2 invalid)
    n_trials: np.ndarray  # (N,) trials spent
    any_invalid: np.ndarray  # (N,) bool: an invalid trial occurred during the search
    at_max: TrialResults  # (N,) the trials at the largest mu (outcome, reason and diagnostics)

    @property
    def total_trials(self) -> int:
        return int(self.n_trials.sum())


def physical_scores(model: TrialModel, grasps: GraspSet, targets: np.ndarray | None = None, *,
                    backend: str = "rollout") -> PhysicalScores:
    """Bisection over `model.config.frictions` for each grasp (see the module docstring)."""
    mus = np.asarray(model.config.frictions, dtype=np.float64)
    N, M = len(grasps), mus.size
    targets = grasps.object_id if targets is None else np.asarray(targets, dtype=np.int64)
    at_max = run_trials(model, grasps, targets, mus[-1], backend=backend)
    tested = np.full((N, M), UNTESTED, dtype=np.int8)
    tested[:, -1] = at_max.outcome
    n_trials = np.ones(N, dtype=np.int64)
    lo = np.full(N, -1)  # largest index known to fail
    hi = np.where(at_max.outcome == SUCCESS, M - 1, M)  # smallest index known to succeed (M: none)
    while True:
        idx = np.nonzero((hi < M) & (hi - lo > 1))[0]
        if idx.size == 0:
            break
        probe = (lo[idx] + hi[idx]) // 2
        r = run_trials(model, grasps[idx], targets[idx], mus[probe], backend=backend)
        tested[idx, probe] = r.outcome
        n_trials[idx] += 1
        ok = r.outcome == SUCCESS
        hi[idx[ok]] = probe[ok]
        lo[idx[~ok]] = probe[~ok]
    score = np.where(hi < M, mus[np.minimum(hi, M - 1)], np.nan)
    return PhysicalScores(score, mus, tested, n_trials, np.any(tested == INVALID, axis=1), at_max)


@dataclass(eq=False)
class RobustnessResults:
    success_fraction: np.ndarray  # (N,) among valid trials (NaN if none valid)
    n_valid: np.ndarray  # (N,)
    grasp_index: np.ndarray  # (N*K,) which grasp each trial perturbs
    trials: TrialResults  # (N*K,) with .seed set


def perturb_grasps(grasps: GraspSet, frictions: np.ndarray, seed: int, k: int, position_sigma: float,
                   rotation_sigma: float, friction_sigma: float) -> tuple[GraspSet, np.ndarray, np.ndarray]:
    """Perturbed copies (repeat k) of grasps and frictions, and each one's seed."""
    N = len(grasps)
    seeds = np.array([derive_seed(seed, i, j) for i in range(N) for j in range(k)], dtype=np.int64)
    rot, trans, mu = [], [], []
    for n, s in enumerate(seeds):
        i = n // k
        rng = make_rng(int(s))
        axis = rng.normal(size=3)
        angle = abs(rng.normal()) * rotation_sigma
        dR = quat_to_mat(axis_angle_to_quat(axis, angle))
        rot.append(dR @ grasps.rotation[i])
        trans.append(grasps.translation[i] + rng.normal(size=3) * position_sigma)
        mu.append(max(0.05, frictions[i] * (1.0 + friction_sigma * rng.normal())))
    rep = np.repeat(np.arange(N), k)
    g = GraspSet(grasps.score[rep], grasps.width[rep], grasps.height[rep], grasps.depth[rep],
                 np.array(rot).reshape(-1, 3, 3), np.array(trans).reshape(-1, 3), grasps.object_id[rep])
    return g, np.array(mu), seeds


def robustness_trials(model: TrialModel, grasps: GraspSet, targets: np.ndarray | None = None,
                      frictions: np.ndarray | float | None = None) -> RobustnessResults:
    """`config.robust_trials` perturbed trials per grasp; success fraction among the valid ones."""
    cfg = model.config
    N, K = len(grasps), max(0, int(cfg.robust_trials))
    targets = grasps.object_id if targets is None else np.asarray(targets, dtype=np.int64)
    if frictions is None:
        base = np.array([model.scene.objects[t].friction for t in targets], dtype=np.float64)
    else:
        base = np.broadcast_to(np.asarray(frictions, dtype=np.float64), (N,)).copy()
    g, mu, seeds = perturb_grasps(grasps, base, cfg.seed, K, cfg.robust_position_sigma, cfg.robust_rotation_sigma,
                                  cfg.robust_friction_sigma)
    rep = np.repeat(np.arange(N), K)
    r = run_trials(model, g, targets[rep], mu, seeds=seeds)
    valid = r.outcome != INVALID
    n_valid = np.bincount(rep, weights=valid, minlength=N).astype(np.int64)
    n_succ = np.bincount(rep, weights=r.outcome == SUCCESS, minlength=N)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(n_valid > 0, n_succ / np.maximum(n_valid, 1), np.nan)
    return RobustnessResults(frac, n_valid, rep, r)
