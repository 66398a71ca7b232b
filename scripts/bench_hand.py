"""Hand-model benchmark: does the simulated hand follow its command, and does slip follow friction?

For a 5 cm box held across two faces by a centred top-down grasp, over masses m and grip forces F
(per finger), with the full-fidelity protocol (`TrialConfig()`):

* tracking: the hand's largest distance from its command during lift, shake and hold, and the held
  box's peak acceleration against the peak the protocol commands for the box's centre (rigidly
  attached to the hand), both as |a| and as |a - g|;
* the rigid model: the box holds while 2 mu F >= m max|a - g| (max over the protocol's own commanded
  motion of the box centre), so mu* = m max|a - g| / (2 F);
* the simulated boundary: the smallest mu at which the trial succeeds, by bisection on a continuous mu
  (relative precision `--precision`), against mu*;
* monotonicity: every trial on a grid of mu in `--grid-step` steps from the step to about 1.5 mu* + 0.1;
  success must form an up-set (no failure above a success).

    .venv/bin/python scripts/bench_hand.py --out bench_hand.json

Writes the figures as JSON (`--out`) and prints the table of docs/benchmarks.md ("Hand model").
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

from simgrasp.assets.library import Library, ObjectRecord
from simgrasp.core.grasp import GraspSet
from simgrasp.gripper.dynamics import GripperDynamics
from simgrasp.io.atomic import atomic_write_json
from simgrasp.physics.config import TrialConfig
from simgrasp.physics.model import TrialModel
from simgrasp.physics.protocol import commanded_tip_trajectory, segment_steps, trial_poses
from simgrasp.physics.results import SUCCESS
from simgrasp.physics.trajectory import trial_trajectory
from simgrasp.physics.trials import run_trials
from simgrasp.scenes.spec import SceneObject, SceneSpec

SIZE = 0.05  # m, box edge
DEPTH = 0.02  # m, grasp depth: the fingertips 2 cm past the box centre
G = np.array([0.0, 0.0, -9.81])


def box_scene(mass: float) -> tuple[SceneSpec, Library]:
    I = mass / 6 * SIZE**2
    rec = ObjectRecord(
        name="box", family="box", split="seen", params={"size": [SIZE] * 3}, seed=0, extents_m=(SIZE,) * 3,
        volume_m3=SIZE**3, density_kg_m3=mass / SIZE**3, mass_kg=mass, inertia_kg_m2=(I, I, I, 0.0, 0.0, 0.0),
        friction=0.5, visual_mesh="box/visual.obj", collision_mesh="box/collision.obj", hulls=(),
        primitive={"type": "box", "size": [SIZE / 2] * 3},
    )
    lib = Library(Path("/nonexistent-bench-library"), [rec], {}, {})
    obj = SceneObject("box", (0.0, 0.0, SIZE / 2), (1.0, 0.0, 0.0, 0.0), 0.5, mass)
    return SceneSpec(0, 0, "bench", "seen", "bench", (obj,), settled=True), lib


def centred_grasp() -> GraspSet:
    R = np.stack([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], axis=1)  # x down, y along world x
    return GraspSet(np.ones(1), np.array([SIZE]), np.array([0.02]), np.array([DEPTH]), R[None],
                    np.array([[0.0, 0.0, SIZE / 2]]), np.zeros(1, dtype=np.int64))


def accel(p: np.ndarray, dt: float) -> np.ndarray:
    return (p[2:] - 2 * p[1:-1] + p[:-2]) / dt**2


def commanded_box_accel(cfg: TrialConfig, grasp: GraspSet) -> np.ndarray:
    """(T-2, 3) acceleration the protocol commands for the box centre (rigidly held), every step."""
    poses = trial_poses(grasp, cfg)
    p, R = commanded_tip_trajectory(poses, cfg)
    offset = np.array([-DEPTH, 0.0, 0.0])  # box centre in the tip frame
    return accel(p[0] + R[0] @ offset, cfg.timestep)


def tracking(tm: TrialModel, grasp: GraspSet, mu: float) -> dict:
    """Hand lag and the held box's acceleration against the command, lift to end (one trial)."""
    cfg = tm.config
    tr = trial_trajectory(tm, grasp, friction=mu)
    steps = segment_steps(cfg)
    start = 1 + steps["approach"] + steps["close"]  # first lift state (row 0 is the initial state)
    poses = trial_poses(grasp, cfg)
    p_cmd, _ = commanded_tip_trajectory(poses, cfg)
    p_hand, _ = poses.hand_pose(tm.arm_q(tr.states[1:])[None])
    lag = np.linalg.norm(p_hand[0] - p_cmd[0], axis=1)[start - 1 :].max()
    box = tm.object_pose(tr.states)[:, 0, :3]
    a_box = accel(box, cfg.timestep)[start - 1 :]
    a_cmd = commanded_box_accel(cfg, grasp)[start - 2 :]
    n = min(len(a_box), len(a_cmd))
    a_box, a_cmd = a_box[:n], a_cmd[:n]
    return {
        "reason": tr.reason, "hand_lag_m": float(lag),
        "peak_accel_box": float(np.linalg.norm(a_box, axis=1).max()),
        "peak_accel_commanded": float(np.linalg.norm(a_cmd, axis=1).max()),
        "peak_a_minus_g_box": float(np.linalg.norm(a_box - G, axis=1).max()),
        "peak_a_minus_g_commanded": float(np.linalg.norm(a_cmd - G, axis=1).max()),
    }


def succeeds(tm: TrialModel, grasp: GraspSet, mus: np.ndarray) -> np.ndarray:
    g = grasp[np.zeros(len(mus), dtype=np.int64)]
    return run_trials(tm, g, None, mus).outcome == SUCCESS


def boundary(tm: TrialModel, grasp: GraspSet, lo: float, hi: float, precision: float) -> float:
    """Smallest succeeding mu by bisection in [lo, hi] (hi must succeed), to relative `precision`."""
    while hi - lo > precision * hi:
        mid = 0.5 * (lo + hi)
        if succeeds(tm, grasp, np.array([mid]))[0]:
            hi = mid
        else:
            lo = mid
    return hi


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--masses", type=float, nargs="+", default=[0.05, 0.1, 0.2, 0.5, 1.0, 1.5, 2.0])
    ap.add_argument("--forces", type=float, nargs="+", default=[10.0, 20.0, 30.0, 40.0])
    ap.add_argument("--grid-step", type=float, default=0.02)
    ap.add_argument("--precision", type=float, default=0.02, help="relative precision of the boundary bisection")
    ap.add_argument("--slip-distance", type=float, default=None, help="override TrialConfig.slip_distance (m)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    grasp = centred_grasp()
    base = dataclasses.replace(TrialConfig(), threads=args.threads)
    if args.slip_distance is not None:
        base = dataclasses.replace(base, slip_distance=args.slip_distance)
    a_cmd = commanded_box_accel(base, grasp)
    amax = float(np.linalg.norm(a_cmd - G, axis=1).max())
    print(f"protocol: max|a - g| of the box centre {amax:.2f} m/s^2, "
          f"max|a| {np.linalg.norm(a_cmd, axis=1).max():.2f}", flush=True)
    rows = []
    t0 = time.perf_counter()
    for F in args.forces:
        cfg = dataclasses.replace(base, dynamics=dataclasses.replace(GripperDynamics(), grip_force=F))
        for m in args.masses:
            scene, lib = box_scene(m)
            tm = TrialModel(scene, lib, cfg)
            mu_star = m * amax / (2 * F)
            track = tracking(tm, grasp, max(1.0, 2.0 * mu_star))
            top = max(2 * mu_star, 0.2) + 0.2
            grid = np.round(np.arange(args.grid_step, 1.5 * mu_star + 0.1 + 1e-9, args.grid_step), 6)
            ok = succeeds(tm, grasp, grid)
            first = int(np.argmax(ok)) if ok.any() else len(grid)
            monotone = bool(ok[first:].all())
            sim = (boundary(tm, grasp, 0.0, top, args.precision) if succeeds(tm, grasp, np.array([top]))[0]
                   else float("nan"))
            row = {"mass_kg": m, "grip_force_N": F, "mu_rigid": mu_star, "mu_sim": sim, "sim_over_rigid": sim / mu_star,
                   "grid_n": len(grid), "grid_successes": int(ok.sum()), "grid_monotone": monotone,
                   "grid_first_success": float(grid[first]) if first < len(grid) else None, **track}
            rows.append(row)
            print(f"m {m:4.2f} kg F {F:4.1f} N: mu* {mu_star:.4f} sim {sim:.4f} ({sim / mu_star:.3f}x); "
                  f"grid {len(grid)} "
                  f"monotone {monotone}; lag {1000 * track['hand_lag_m']:.2f} mm; "
                  f"peak |a| {track['peak_accel_box']:.2f} "
                  f"vs {track['peak_accel_commanded']:.2f}; |a-g| {track['peak_a_minus_g_box']:.2f} vs "
                  f"{track['peak_a_minus_g_commanded']:.2f} ({track['reason']})", flush=True)
    ratios = np.array([r["sim_over_rigid"] for r in rows])
    acc = np.array([r["peak_accel_box"] / r["peak_accel_commanded"] for r in rows])
    summary = {
        "boundary_ratio_min": float(np.nanmin(ratios)), "boundary_ratio_max": float(np.nanmax(ratios)),
        "all_within_15_percent": bool(np.all(np.abs(ratios - 1) <= 0.15)),
        "all_monotone": all(r["grid_monotone"] for r in rows),
        "peak_accel_ratio_max": float(acc.max()), "hand_lag_max_m": max(r["hand_lag_m"] for r in rows),
        "wall_s": time.perf_counter() - t0,
    }
    print(summary)
    if args.out:
        atomic_write_json(args.out, {"command": "scripts/bench_hand.py " + " ".join(sys.argv[1:]),
                                     "load_average": list(os.getloadavg()), "max_a_minus_g": amax,
                                     "slip_distance_m": base.slip_distance, "rows": rows, "summary": summary})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
