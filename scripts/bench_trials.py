"""Benchmark and fidelity check of the grasp-trial engine, per scene family, on library mesh objects.

For each `--family scenes/<family>.toml` (pile, packed, bin: side by side from one run), on the same
scenes and the same candidate grasps:

* the raw `mj_step` rate of each trial model (scene + parked gripper, one thread): the engine's limit;
* the batched full-fidelity reference (`TrialConfig()`: full scene, full protocol) on `--threads`;
* `TrialConfig.fast()` (and with `--single-levers` each lever alone), compared with the reference:
  a 3x3 confusion table (success / fail / invalid), agreement (over all trials and over the simulated
  ones, since trials decided before simulation agree by construction), reference failures turned
  into successes and the reverse;
* `--replicas K`: K replicas of every grasp moved by `--replica-sigma` (default 1 um, far below any
  physical scale, so only the float bits of every trajectory change), each run with the reference and
  with fast(): how often the reference itself changes outcome under such a perturbation (chaotic trials),
  and whether fast() turns reference failures into successes on any replica (a lever that is safe only
  for one set of float bits is not safe); every trial fast() flips gets `--chaos-replicas` more
  reference replicas, which say whether the reference outcome there is itself a coin flip;
* `--segment-times`: where each configuration's time goes: per protocol segment, the trials simulated,
  their trial-steps and the wall and CPU seconds of the rollouts (and CPU microseconds per trial-step);
* `--approach-study`: the reference with blocking switched off (every approach continues to the end),
  binned by how far the hand ended from the grasp pose after the approach, with the fraction whose
  target was lifted and held: the data behind the blocked-approach rule (`approach_tolerance`).

Rates are wall-clock (trials / s of `run_trials`, model compile excluded) and, because the machine may
be shared, also per CPU-second of this process (`time.process_time`, all threads); ratios are taken
inside one run. Agreement counts are deterministic (the script checks that reruns are bit-identical).

    .venv/bin/python scripts/bench_trials.py --family scenes/pile.toml scenes/packed.toml scenes/bin.toml \\
        --trials 500 --replicas 2 --out bench_trials.json

Candidate grasps are sampled per object (approach within ~35 degrees of straight down, random closing
direction, width = the object's extent across the fingers, random GraspNet depth), so the mix holds
collisions, misses and holds like an unfiltered candidate set would.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import itertools
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from simgrasp.assets.library import Library
from simgrasp.assets.objects import load_mesh
from simgrasp.core.grasp import GraspSet
from simgrasp.core.rng import make_rng
from simgrasp.core.transforms import quat_to_mat
from simgrasp.io.atomic import atomic_write_json
from simgrasp.physics import backend
from simgrasp.physics.config import TrialConfig
from simgrasp.physics.model import TrialModel
from simgrasp.physics.protocol import SEGMENTS, segment_steps
from simgrasp.physics.results import OUTCOMES, REASONS, TrialResults
from simgrasp.physics.trials import run_trials
from simgrasp.scenes.spec import SceneSpec

ROOT = Path(__file__).resolve().parents[1]


def mesh_library(lib: Library) -> Library:
    """The library restricted to mesh objects (CoACD or single hulls; no exact primitives)."""
    objs = [o for o in lib.objects if not o.primitive]
    return Library(lib.root, objs, lib.files, lib.meta)


def make_scenes(config_path: Path, lib: Library, min_scenes: int, min_trials: int, per_object: int,
                n_objects: int | None, seed: int, split: str) -> list[SceneSpec]:
    """Settled scenes of one family until there are >= min_scenes and >= min_trials candidate grasps."""
    from simgrasp.scenes.config import load_scene_config
    from simgrasp.scenes.settle import make_scene

    cfg = load_scene_config(config_path)
    cfg = dataclasses.replace(cfg, split=split, **({"n_objects": (n_objects, n_objects)} if n_objects else {}))
    out: list[SceneSpec] = []
    sid = 0
    while ((len(out) < min_scenes or sum(len(s.objects) for s in out) * per_object < min_trials)
           and sid < 40 * min_scenes):
        r = make_scene(cfg, lib, sid, seed * 1000 + sid)
        if r.spec is not None:
            out.append(r.spec)
        sid += 1
    return out


def sample_grasps(scene: SceneSpec, lib: Library, per_object: int, rng: np.random.Generator) -> GraspSet:
    rows = []
    for i, obj in enumerate(scene.objects):
        rec = lib.get(obj.name)
        verts = np.concatenate([np.asarray(load_mesh(lib.root, h).vertices) for h in rec.hulls])
        R_wo = quat_to_mat(np.array(obj.quat))
        vw = verts @ R_wo.T + np.array(obj.pos)
        c = np.array(obj.pos)
        for _ in range(per_object):
            tilt = rng.normal(size=3)
            tilt[2] = 0.0
            a = np.array([0.0, 0.0, -1.0]) + 0.35 * tilt
            a /= np.linalg.norm(a)
            y = np.cross(a, rng.normal(size=3))
            y /= np.linalg.norm(y)
            z = np.cross(a, y)
            proj = (vw - c) @ y
            width = float(min(0.1, proj.max() - proj.min()))
            depth = float(rng.choice([0.01, 0.02, 0.03, 0.04]))
            t = c + (rng.uniform(-0.01, 0.02) - depth) * a
            R = np.stack([a, y, z], axis=1)
            rows.append(np.concatenate([[1.0, width, 0.02, depth], R.ravel(), t, [i]]))
    return GraspSet.from_graspgroup_array(np.array(rows))


def replica(grasps: GraspSet, sigma: float, rng: np.random.Generator) -> GraspSet:
    """The grasps moved by N(0, sigma) per coordinate (m): same physics, other float bits."""
    return dataclasses.replace(grasps,
                               translation=grasps.translation + rng.normal(scale=sigma, size=grasps.translation.shape))


def raw_step_rate(tm: TrialModel, seconds: float = 0.5) -> float:
    """mj_step per CPU second of this thread, scene at rest with the gripper parked."""
    d = mujoco.MjData(tm.model)
    mujoco.mj_forward(tm.model, d)
    n, t0, c0 = 0, time.perf_counter(), time.thread_time()
    while time.perf_counter() - t0 < seconds:
        for _ in range(50):
            mujoco.mj_step(tm.model, d)
        n += 50
    return n / max(time.thread_time() - c0, 1e-9)


@contextlib.contextmanager
def segment_clock(config: TrialConfig):
    """Times every rollout call of the engine (`Runner.run`, one protocol segment of one batch) and
    yields {segment: {trials, trial_steps, wall_s, cpu_s}}; the segment is known by its step count
    (segments with the same count share one entry, named by both)."""
    names: dict[int, list[str]] = {}
    for seg, n in segment_steps(config).items():
        names.setdefault(n, []).append(seg)
    acc: dict[str, dict[str, float]] = {}
    run = backend.Runner.run

    def timed(self, models, state0, ctrl, *a, **k):
        t0, c0 = time.perf_counter(), time.process_time()
        out = run(self, models, state0, ctrl, *a, **k)
        v = acc.setdefault("+".join(names.get(ctrl.shape[1], ["?"])),
                           {"trials": 0, "trial_steps": 0, "wall_s": 0.0, "cpu_s": 0.0})
        v["trials"] += ctrl.shape[0]
        v["trial_steps"] += ctrl.shape[0] * ctrl.shape[1]
        v["wall_s"] += time.perf_counter() - t0
        v["cpu_s"] += time.process_time() - c0
        return out

    backend.Runner.run = timed  # type: ignore[method-assign]  # measurement only; restored below
    try:
        yield acc
    finally:
        backend.Runner.run = run  # type: ignore[method-assign]


def run_config(models: list[TrialModel], grasps: list[GraspSet]) -> tuple[TrialResults, float, float]:
    """(results over all scenes, wall s of run_trials, CPU s of run_trials)."""
    parts, wall, cpu = [], 0.0, 0.0
    for tm, g in zip(models, grasps):
        t0, c0 = time.perf_counter(), time.process_time()
        parts.append(run_trials(tm, g))
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
    return TrialResults.concatenate(parts), wall, cpu


def confusion(ref: TrialResults, other: TrialResults) -> dict:
    table = np.zeros((3, 3), dtype=int)
    np.add.at(table, (ref.outcome, other.outcome), 1)
    sim = ref.decided_at >= 0
    f2s = (ref.outcome != 0) & (other.outcome == 0)
    return {
        "n": len(ref), "n_simulated": int(sim.sum()),
        "table_rows_reference_cols_lever": table.tolist(), "labels": list(OUTCOMES),
        "agreement": float(np.mean(ref.outcome == other.outcome)),
        "agreement_simulated": float(np.mean(ref.outcome[sim] == other.outcome[sim])) if sim.any() else None,
        "reason_agreement": float(np.mean(ref.reason == other.reason)),
        "fail_to_success": int(f2s.sum()), "fail_to_success_trials": np.nonzero(f2s)[0].tolist(),
        "success_to_fail": int(np.sum((ref.outcome == 0) & (other.outcome != 0))),
        "success_to_fail_trials": np.nonzero((ref.outcome == 0) & (other.outcome != 0))[0].tolist(),
    }


def chaos_check(models: list[TrialModel], grasps: list[GraspSet], trials: list[int], n: int, sigma: float,
                seed: int) -> list[dict]:
    """For each trial index (over all scenes), the reference outcome of `n` further replicas of its grasp
    (moved by N(0, sigma)): is the reference itself stable there?"""
    offsets = np.cumsum([0] + [len(g) for g in grasps])
    out = []
    for i in trials:
        s = int(np.searchsorted(offsets, i, side="right") - 1)
        g = grasps[s][[int(i - offsets[s])]]
        rng = make_rng(seed, 3, int(i))
        reasons = [REASONS[int(run_trials(models[s], replica(g, sigma, rng)).reason[0])] for _ in range(n)]
        out.append({"trial": int(i), "scene": s, "reference_replicas": reasons,
                    "successes": sum(r == "success" for r in reasons)})
    return out


def decided_counts(res: TrialResults) -> dict[str, int]:
    names = ["before simulation"] + list(SEGMENTS)
    return {names[k + 1]: int(np.sum(res.decided_at == k)) for k in range(-1, len(SEGMENTS))}


def approach_study(models: list[TrialModel], grasps: list[GraspSet], ref: TrialResults) -> dict:
    """The reference with blocking off (every approach continues to the end): approach error of every
    simulated trial against lifted-and-held, and what the trials the rule decides after the approach
    (blocked, target not between the fingers: `ref` decided_at 0) did when they went on."""
    cfg = dataclasses.replace(models[0].config, approach_tolerance=1.0)
    free = [TrialModel(tm.scene, tm.library, cfg) for tm in models]
    res, _w, _c = run_config(free, grasps)
    sim = res.decided_at >= 0
    err = res.approach_error[sim]
    held = res.outcome[sim] == 0
    lifted = res.lifted_height[sim] >= cfg.lifted_fraction * cfg.lift_height
    edges = [0.0, 0.001, 0.002, 0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 1.0]
    bins = []
    for lo, hi in itertools.pairwise(edges):
        m = (err >= lo) & (err < hi)
        bins.append({"from_m": lo, "to_m": hi, "trials": int(m.sum()), "lifted": int(lifted[m].sum()),
                     "lifted_and_held": int(held[m].sum())})
    cut = ref.decided_at == 0
    free_lift = res.lifted_height >= cfg.lifted_fraction * cfg.lift_height
    return {"n_simulated": int(sim.sum()), "bins": bins,
            "decided_after_approach": int(cut.sum()), "of_those_lifted_when_continued": int((cut & free_lift).sum()),
            "of_those_lifted_and_held_when_continued": int((cut & (res.outcome == 0)).sum()),
            "reasons": {REASONS[k]: int(np.sum(res.reason[sim] == k)) for k in range(len(REASONS))}}


def bench_family(config_path: Path, lib: Library, args) -> dict:
    t0 = time.perf_counter()
    scenes = make_scenes(config_path, lib, args.scenes, args.trials, args.grasps, args.objects, args.seed, args.split)
    rng = make_rng(args.seed, 1)
    grasps = [sample_grasps(sc, lib, args.grasps, rng) for sc in scenes]
    n = sum(len(g) for g in grasps)
    family = scenes[0].family if scenes else config_path.stem
    hulls = [sum(lib.get(o.name).n_hulls for o in sc.objects) for sc in scenes]
    print(f"[{family}] {len(scenes)} scenes, {np.mean([len(s.objects) for s in scenes]):.1f} objects and "
          f"{np.mean(hulls):.0f} hulls per scene (made in {time.perf_counter() - t0:.0f} s); {n} grasps", flush=True)
    ref_cfg = dataclasses.replace(TrialConfig.reference(), threads=args.threads)
    configs = {"fast": dataclasses.replace(TrialConfig.fast(), threads=args.threads)}
    if args.sleep_variants:
        sleepy = dataclasses.replace(TrialConfig.fast(), threads=args.threads, sleep=True)
        configs["fast + sleep (the former fast())"] = sleepy
        if args.sleep_variants == "all":
            for awake in ("target", "none"):
                configs[f"fast + sleep, sleep_awake={awake}"] = dataclasses.replace(sleepy, sleep_awake=awake)
    if args.single_levers:
        configs.update({
            "sleep (reached objects never sleep)": dataclasses.replace(ref_cfg, sleep=True),
            "sleep (nothing kept awake)": dataclasses.replace(ref_cfg, sleep=True, sleep_awake="none"),
            "sleep_carry": dataclasses.replace(ref_cfg, sleep=True, sleep_carry=True),
            "crop": dataclasses.replace(ref_cfg, crop=True),
            "crop_after_close": dataclasses.replace(ref_cfg, crop_after_close=True),
            "early_exit": dataclasses.replace(ref_cfg, early_exit=True),
            "fastest (fast + short protocol + 4 ms)": dataclasses.replace(TrialConfig.fastest(), threads=args.threads),
        })
    ref_models = [TrialModel(sc, lib, ref_cfg) for sc in scenes]
    step_rate = float(np.median([raw_step_rate(tm) for tm in ref_models]))
    steps_full = sum(segment_steps(ref_cfg).values())
    out: dict = {"config": str(config_path), "family": family, "scenes": len(scenes), "trials": n,
                 "objects_per_scene": float(np.mean([len(s.objects) for s in scenes])),
                 "hulls_per_scene": float(np.mean(hulls)), "raw_step_rate_per_cpu_s": step_rate,
                 "engine_limit_full_trials_per_cpu_s": step_rate / steps_full, "levers": {}, "replicas": []}
    clocks: dict[str, dict] = {}
    with segment_clock(ref_cfg) as clock:
        ref, ref_wall, ref_cpu = run_config(ref_models, grasps)
    clocks["reference"] = clock
    out["reference"] = {"trials_per_s": n / ref_wall, "trials_per_cpu_s": n / ref_cpu, "wall_s": ref_wall,
                        "cpu_s": ref_cpu, "outcomes": ref.summary(), "decided": decided_counts(ref)}
    # How far unblocked approaches end from their pose (the data behind approach_tolerance's docs).
    unblocked = (ref.decided_at != -1) & (ref.approach_error <= ref_cfg.approach_tolerance)
    err = ref.approach_error[unblocked]
    out["reference"]["unblocked_approach_error_m"] = {
        "n": int(unblocked.sum()), "max": float(err.max()) if len(err) else None,
        "p99": float(np.quantile(err, 0.99)) if len(err) else None,
        "over_1mm": int((err > 0.001).sum()), "over_2mm": int((err > 0.002).sum())}
    print(f"[{family}] reference: {n / ref_wall:.2f} trials/s, {n / ref_cpu:.2f} trials/CPU-s; {ref.summary()}; "
          f"unblocked approach error {out['reference']['unblocked_approach_error_m']}", flush=True)
    lever_models = {name: [TrialModel(sc, lib, cfg) for sc in scenes] for name, cfg in configs.items()}
    for name, models in lever_models.items():
        with segment_clock(configs[name]) as clock:
            res, wall, cpu = run_config(models, grasps)
        clocks[name] = clock
        conf = confusion(ref, res)
        out["levers"][name] = {"trials_per_s": n / wall, "trials_per_cpu_s": n / cpu, "wall_s": wall, "cpu_s": cpu,
                               "x_reference_wall": ref_wall / wall, "x_reference_cpu": ref_cpu / cpu,
                               "outcomes": res.summary(), "decided": decided_counts(res), **conf}
        print(f"[{family}] {name}: {n / wall:.2f} trials/s ({ref_wall / wall:.2f}x reference wall, "
              f"{ref_cpu / cpu:.2f}x per CPU-s); agreement {100 * conf['agreement']:.2f}% "
              f"(simulated {100 * (conf['agreement_simulated'] or 0):.2f}%), "
              f"fail->success {conf['fail_to_success']}, success->fail {conf['success_to_fail']}, "
              f"table {conf['table_rows_reference_cols_lever']}", flush=True)
        if name == "fast" and args.check_determinism:
            again, _w, _c = run_config(models, grasps)
            if not again.equals(res):
                raise SystemExit(f"[{family}] fast: a rerun gave different results (determinism broken)")
    if args.segment_times:
        out["segment_times"] = clocks
        for name, clock in clocks.items():
            parts = ", ".join(f"{seg} {v['trials']} trials {v['cpu_s']:.2f} CPU-s "
                              f"({1e6 * v['cpu_s'] / max(v['trial_steps'], 1):.0f} us/step)"
                              for seg, v in clock.items())
            print(f"[{family}] {name} segments: {parts}", flush=True)
    rrng = make_rng(args.seed, 2)
    fast_conf = out["levers"]["fast"]
    flipped = [("base", grasps, fast_conf)]
    if args.chaos_replicas:  # the other configurations' flips on the base set too (is the reference stable there?)
        flipped += [(f"base, {name}", grasps, c) for name, c in out["levers"].items() if name != "fast"]
    for k in range(args.replicas):
        rg = [replica(g, args.replica_sigma, rrng) for g in grasps]
        r_ref, _w, _c = run_config(ref_models, rg)
        r_fast, _w, _c = run_config(lever_models["fast"], rg)
        conf = confusion(r_ref, r_fast)
        chaos = confusion(ref, r_ref)
        out["replicas"].append({"replica": k, "sigma_m": args.replica_sigma, "fast_vs_reference": conf,
                                "reference_vs_base_reference": chaos})
        flipped.append((f"replica {k}", rg, conf))
        print(f"[{family}] replica {k}: fast agreement {100 * conf['agreement']:.2f}%, fail->success "
              f"{conf['fail_to_success']}; reference vs base reference: {100 * chaos['agreement']:.2f}% "
              f"({chaos['fail_to_success'] + chaos['success_to_fail']} outcomes changed)", flush=True)
    if args.chaos_replicas:
        # Every trial fast() decided otherwise than the reference: is the reference itself stable there?
        out["chaos"] = []
        for where, gset, conf in flipped:
            trials = conf["fail_to_success_trials"] + conf["success_to_fail_trials"]
            for c in chaos_check(ref_models, gset, trials, args.chaos_replicas, args.replica_sigma, args.seed):
                c["set"] = where
                c["direction"] = "fail->success" if c["trial"] in conf["fail_to_success_trials"] else "success->fail"
                out["chaos"].append(c)
                print(f"[{family}] {where} trial {c['trial']} ({c['direction']}): reference on "
                      f"{args.chaos_replicas} more replicas {c['reference_replicas']}", flush=True)
    if args.approach_study:
        out["approach_study"] = approach_study(ref_models, grasps, ref)
        st = out["approach_study"]
        print(f"[{family}] approach study: {st['bins']}; decided after the approach {st['decided_after_approach']}, "
              f"of which lifted when continued {st['of_those_lifted_when_continued']} "
              f"(held {st['of_those_lifted_and_held_when_continued']})", flush=True)
    out["wall_s_total"] = time.perf_counter() - t0
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--family", type=Path, nargs="+", default=[ROOT / "scenes" / "pile.toml"],
                    help="scene family configs (scenes/<family>.toml), benchmarked one after the other")
    ap.add_argument("--scenes", type=int, default=10, help="at least this many scenes per family")
    ap.add_argument("--trials", type=int, default=500, help="at least this many candidate grasps per family")
    ap.add_argument("--objects", type=int, default=None, help="objects per scene (default: the family's range)")
    ap.add_argument("--grasps", type=int, default=5, help="candidate grasps per object")
    ap.add_argument("--split", default="seen")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--single-levers", action="store_true", help="also run each lever alone")
    ap.add_argument("--sleep-variants", nargs="?", const="former", default=None, choices=("former", "all"),
                    help="also run fast() + sleep (the former fast()); 'all': also with only the target kept "
                         "awake, and with nothing kept awake")
    ap.add_argument("--replicas", type=int, default=0, help="perturbed replicas of every grasp (see above)")
    ap.add_argument("--replica-sigma", type=float, default=1e-6, help="m, the replicas' grasp perturbation")
    ap.add_argument("--chaos-replicas", type=int, default=6,
                    help="reference replicas of every trial fast() flips (is the reference stable there?)")
    ap.add_argument("--approach-study", action="store_true", help="also run the reference with blocking off")
    ap.add_argument("--segment-times", action="store_true",
                    help="report each configuration's time per protocol segment")
    ap.add_argument("--check-determinism", action="store_true", help="rerun fast() and require identical results")
    ap.add_argument("--library", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    lib = mesh_library(Library.load(args.library))
    report = {"command": "scripts/bench_trials.py " + " ".join(sys.argv[1:]), "machine": f"{os.cpu_count()} CPU cores",
              "load_average_at_start": list(os.getloadavg()), "families": {}}
    for path in args.family:
        fam = bench_family(Path(path), lib, args)
        report["families"][fam["family"]] = fam
        if args.out:  # written after every family, so a long run leaves what it measured
            atomic_write_json(args.out, report)
    report["load_average_at_end"] = list(os.getloadavg())
    rows = [(f, d["levers"]["fast"]) for f, d in report["families"].items()]
    print("family  trials  ref/s  fast/s  x ref (wall)  x ref (CPU)  agreement  fail->success")
    for f, lv in rows:
        d = report["families"][f]
        print(f"{f:7s} {d['trials']:6d} {d['reference']['trials_per_s']:6.2f} {lv['trials_per_s']:7.2f} "
              f"{lv['x_reference_wall']:12.2f} {lv['x_reference_cpu']:12.2f} {100 * lv['agreement']:9.2f}% "
              f"{lv['fail_to_success']:6d}")
    print(f"load average (1, 5, 15 min) at start {report['load_average_at_start']}, "
          f"at end {report['load_average_at_end']}")
    if args.out:
        atomic_write_json(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
