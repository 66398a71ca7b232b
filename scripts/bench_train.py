"""Benchmark training throughput and its levers on this machine (JSON and Markdown output).

Usage (docs/benchmarks.md, "Training throughput", has the exact commands):

    .venv/bin/python scripts/bench_train.py --dataset DIR [--sections network levers threads learning supervision crop]
        [--train-scenes 2 3 4 5] [--views 0 1 2 3] [--epochs 4] [--budget-cpu 150] [--json out.json]

Sections:

* ``network``: one forward + backward + Adam step of each configuration (cpu, cpu-small; graspnet
  with --graspnet) on synthetic table-and-boxes clouds, with the index work (the neighbour plan:
  FPS, ball queries, crop candidates) timed apart; the hand-written torch FPS against `fpsample`.
* ``levers``: real training (`simgrasp.train.fit`) on DATASET's samples, each lever added to the
  previous: ``before`` (torch FPS in the forward pass, no caches, no loader worker: the code before
  the recipe), ``+fpsample``, ``+cloud cache``, ``+plan cache`` (point_subsets=1, so epochs after the
  first reuse every plan), ``+loader worker`` (one process builds the next batch), then ``cpu-small``
  with all levers. Per lever: steps/s and samples/s of the first epoch and the median of the later
  ones (caches warm), and CPU seconds per sample of the training process plus its loader workers.
* ``threads``: 1 vs 2 torch threads (and 1 thread + 1 loader worker), OMP_WAIT_POLICY PASSIVE vs
  ACTIVE, each in a fresh process, beside `--busy` spinning processes (default 1: "a third busy process").
* ``learning``: a learning signal after the same CPU budget (``--budget-cpu`` CPU seconds of
  training, converted to steps with each variant's CPU s/step measured in ``levers``): the loss on
  held-out scenes (same supervision for every variant) and analytic AP of the trained planner on
  ``--eval-views`` views of the held-out scenes (`simgrasp.evaluate`). Variants: cpu with a fresh point
  subset each epoch (K=0), cpu with point_subsets K=2, cpu-small.
* ``crop``: crop density. Each `--crop-nsamples` count trains `--ft-epochs` more epochs from the weights
  of `--init` at a constant `--ft-lr` (one loader-less process), the crop cutting that many points per
  seed; then the planner's default decoding on `--val` (views 0-1): analytic AP and the five best grasps
  per view executed in MuJoCo (top-5 success). Per count: steps/s, CPU s per step, angle accuracy.
* ``supervision``: each `--supervisions` entry trains `--ft-epochs` more epochs from the weights of
  `--init` (a RUN_DIR) at a constant `--ft-lr`; the analytic AP on `--val` (views 0-1) with the decoding
  before the recipe tells how much each teaches per step.

Timings on a shared machine are noisy: compare ratios inside one run; the machine's load average is
recorded with each section.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch (simgrasp's root does the same)

import argparse
import contextlib
import json
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import torch

import simgrasp.model.plan as plan_mod
import simgrasp.model.pointnet2 as pn2
import simgrasp.train.loop as loop_mod
from simgrasp.losses import LOSSES
from simgrasp.model import CONFIGS, build_model, decode_grasps, neighbour_plan

LEVERS = ("before", "+fpsample", "+cloud cache", "+plan cache", "+loader worker", "cpu-small")


def synthetic_cloud(n: int, g: torch.Generator) -> torch.Tensor:
    """(n, 3): a 0.5 m table patch with five random boxes' sides and tops (metres)."""
    n_obj = n // 2
    per = n_obj // 5
    parts = []
    for _ in range(5):
        size = 0.03 + 0.07 * torch.rand(3, generator=g)
        centre = torch.cat([(torch.rand(2, generator=g) - 0.5) * 0.35, size[2:] / 2])
        u = torch.rand(per, 3, generator=g) - 0.5
        face = torch.randint(0, 5, (per,), generator=g)
        u[torch.arange(per), torch.tensor([0, 0, 1, 1, 2])[face]] = torch.tensor([-.5, .5, -.5, .5, .5])[face]
        parts.append(u * size + centre)
    t = (torch.rand(n - 5 * per, 2, generator=g) - 0.5) * 0.5
    parts.append(torch.cat([t, torch.zeros(len(t), 1)], 1))
    return torch.cat(parts)[torch.randperm(n, generator=g)]


def head_loss(out: dict[str, torch.Tensor], g: torch.Generator) -> torch.Tensor:
    """GraspNet's loss weighting on random labels, every head as a classification over its bins."""
    ce = LOSSES["baseline"]

    def term(key: str) -> torch.Tensor:
        flat = out[key].reshape(-1, out[key].shape[-1])
        return ce(flat, torch.randint(-1, flat.shape[1], (flat.shape[0],), generator=g))

    return term("objectness_logits") + term("view_logits") + 0.2 * (
        term("score_logits") + term("angle_logits") + term("width_logits") + term("tolerance_logits"))


def cpu_now() -> float:
    """CPU seconds of this process and of its finished children (loader workers are joined at the end)."""
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


@contextlib.contextmanager
def torch_fps():
    """The hand-written torch FPS (the code before fpsample) in place of fpsample."""
    old = pn2.farthest_point_sample, plan_mod.farthest_point_sample
    pn2.farthest_point_sample = plan_mod.farthest_point_sample = pn2._farthest_point_sample_torch
    try:
        yield
    finally:
        pn2.farthest_point_sample, plan_mod.farthest_point_sample = old


@contextlib.contextmanager
def planned_batches(**kw: Any):
    """The training loop's PlannedBatches with other settings (plans in the forward pass, no caches)."""
    old = loop_mod.PlannedBatches
    loop_mod.PlannedBatches = lambda ds, net: old(ds, net, **kw)
    try:
        yield
    finally:
        loop_mod.PlannedBatches = old


# -- network: one step per config, index work apart ----------------------------------------------------------
def bench_network(names: list[str], batch: int, steps: int, seed: int = 0) -> list[dict[str, Any]]:
    rows = []
    for name in names:
        cfg = CONFIGS[name]
        g = torch.Generator().manual_seed(seed)
        model = build_model(cfg, seed=seed)
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        clouds = torch.stack([synthetic_cloud(cfg.num_points, g) for _ in range(batch)])
        n = 1 if name == "graspnet" else steps
        res: dict[str, Any] = {"config": name, "points": cfg.num_points, "seeds": cfg.num_seeds, "batch": batch}
        for label, ctx in (("torch_fps", torch_fps), ("fpsample", contextlib.nullcontext)):
            with ctx():
                plan_t, step_t, fps_t = [], [], []
                for i in range(n + 1):  # the first is a warm-up
                    c0 = time.process_time()
                    plans = [neighbour_plan(clouds[b], cfg) for b in range(batch)]
                    c1 = time.process_time()
                    pn2.farthest_point_sample(clouds[:1], cfg.sa_npoints[0])
                    c2 = time.process_time()
                    out = model(clouds, plan=plan_mod.collate_plans(plans))
                    loss = head_loss(out, g)
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    opt.step()
                    c3 = time.process_time()
                    if i > 0 or n == 0:
                        plan_t.append(c1 - c0)
                        fps_t.append(c2 - c1)
                        step_t.append(c3 - c2)
            res[label] = {"plan_cpu_s": statistics.median(plan_t), "sa1_fps_cpu_s": statistics.median(fps_t),
                          "step_without_plan_cpu_s": statistics.median(step_t),
                          "step_cpu_s": statistics.median(plan_t) + statistics.median(step_t), "n": len(step_t)}
        res["samples_per_cpu_s"] = batch / res["fpsample"]["step_cpu_s"]
        model.eval()
        with torch.no_grad():  # inference: eval forward + decode of one cloud (plan inside)
            times = []
            for i in range(n + 1):
                c0 = time.process_time()
                decode_grasps(model(clouds[:1]), cfg, topk=50)
                times.append(time.process_time() - c0)
        res["infer_cpu_ms"] = 1000 * statistics.median(times[1:] if n else times)
        rows.append(res)
        print(f"# network {name}: {json.dumps(res)}", file=sys.stderr, flush=True)
    return rows


# -- levers: real training epochs -------------------------------------------------------------------------------
def lever_run(dataset: Path, lever: str, args: argparse.Namespace, tmp: Path) -> dict[str, Any]:
    from simgrasp.train import TrainConfig, fit

    net = "cpu-small" if lever == "cpu-small" else "cpu"
    k = LEVERS.index(lever)
    cfg = TrainConfig(net=net, score=args.score, batch_size=args.batch, threads=1,
                      scene_ids=tuple(args.train_scenes), views=tuple(args.views), seed=0,
                      point_subsets=1 if k >= 3 else 0, loader_workers=1 if k >= 4 else 0,
                      bn_recalibrate_samples=0).scaled_to(args.epochs)
    fps = torch_fps() if k == 0 else contextlib.nullcontext()
    pb = planned_batches(plans=False, cloud_cache_mb=0) if k == 0 else \
        planned_batches(cloud_cache_mb=0) if k == 1 else contextlib.nullcontext()
    out = tmp / f"lever{k}"
    c0, t0 = cpu_now(), time.perf_counter()
    with fps, pb:
        s = fit(dataset, cfg, out, progress=False)
    wall, cpu = time.perf_counter() - t0, cpu_now() - c0
    del s
    rows = _history(out)
    first, later = rows[0], rows[1:]
    samples = sum(r["samples"] for r in rows)
    res = {"lever": lever, "config": net, "epochs": len(rows), "samples_per_epoch": rows[0]["samples"],
           "first_epoch_steps_s": first["steps_per_s"], "first_epoch_samples_s": first["samples_per_s"],
           "later_steps_s": statistics.median(r["steps_per_s"] for r in later) if later else None,
           "later_samples_s": statistics.median(r["samples_per_s"] for r in later) if later else None,
           "later_main_cpu_s_per_sample": (statistics.median(r["cpu_s"] / r["samples"] for r in later)
                                           if later else None),
           "run_wall_s": wall, "run_cpu_s": cpu, "cpu_s_per_sample": cpu / samples,
           "final_loss": rows[-1]["loss"], "load_avg": os.getloadavg()[0]}
    print(f"# lever {lever}: {json.dumps(res)}", file=sys.stderr, flush=True)
    return res


def _history(run: Path) -> list[dict[str, Any]]:
    from simgrasp.train import load_checkpoint

    return load_checkpoint(run / "checkpoint.pt")["history"]


# -- threads: fresh processes beside busy ones ------------------------------------------------------------------
def _busy() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def bench_threads(dataset: Path, args: argparse.Namespace) -> list[dict[str, Any]]:
    rows = []
    variants = [("PASSIVE", 1, 0), ("PASSIVE", 2, 0), ("PASSIVE", 1, 1), ("ACTIVE", 2, 0), ("ACTIVE", 1, 1)]
    busy = [_busy() for _ in range(args.busy)]
    try:
        for rep in range(args.repeats):
            for policy, threads, workers in variants:
                env = {**os.environ, "OMP_WAIT_POLICY": policy}
                cmd = [sys.executable, __file__, "--child-threads", str(dataset), str(threads), str(workers),
                       str(args.child_steps), *map(str, args.train_scenes)]
                t0 = time.perf_counter()
                r = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
                res = {**json.loads(r.stdout.strip().splitlines()[-1]), "policy": policy, "repeat": rep,
                       "process_wall_s": time.perf_counter() - t0, "busy": args.busy, "load_avg": os.getloadavg()[0]}
                rows.append(res)
                print(f"# threads: {json.dumps(res)}", file=sys.stderr, flush=True)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    return rows


def child_threads(dataset: str, threads: int, workers: int, steps: int, scenes: list[int]) -> None:
    """One fresh training process: steps/s of `steps` steps after a 2-step warm-up."""
    from simgrasp.train import TrainConfig, fit

    cfg = TrainConfig(net="cpu", score="analytic", threads=threads, loader_workers=workers,
                      scene_ids=tuple(scenes), bn_recalibrate_samples=0, epochs=1)
    with tempfile.TemporaryDirectory() as tmp:
        fit(dataset, cfg, Path(tmp) / "warm", progress=False, max_steps=2)
        t0, c0 = time.perf_counter(), cpu_now()
        fit(dataset, cfg, Path(tmp) / "run", progress=False, max_steps=steps)
        wall, cpu = time.perf_counter() - t0, cpu_now() - c0
    print(json.dumps({"threads": threads, "loader_workers": workers, "steps": steps, "steps_s": steps / wall,
                      "wall_s": wall, "cpu_s": cpu}))


# -- learning after a CPU budget ----------------------------------------------------------------------------------
def bench_learning(dataset: Path, args: argparse.Namespace, levers: list[dict[str, Any]], tmp: Path) -> list[dict]:
    from simgrasp.data import GraspDataset, collate, label_view_index, seed_targets
    from simgrasp.evaluate.runner import evaluate_planner
    from simgrasp.evaluate.settings import EvaluateConfig
    from simgrasp.train import TrainConfig, data_config, fit
    from simgrasp.train.loss import graspnet_loss
    from simgrasp.train.planner import NetworkPlanner

    per = {r["lever"]: r["cpu_s_per_sample"] for r in levers}
    # Each variant's steady-state CPU cost per sample (levers section): K=0 pays every plan, K=2 reuses them
    # from its third epoch on (charged at the cached cost: its first two epochs cost about 25 % more).
    variants = [("cpu, fresh subsets (K=0)", "cpu", 0, per.get("+cloud cache")),
                ("cpu, point_subsets=2", "cpu", 2, per.get("+plan cache")),
                ("cpu-small, point_subsets=2", "cpu-small", 2, per.get("cpu-small"))]
    rows = []
    for label, net, k, cps in variants:
        cps = cps or 1.0
        steps = max(1, round(args.budget_cpu / (cps * args.batch)))
        cfg = TrainConfig(net=net, score=args.score, batch_size=args.batch, seed=0,
                          point_subsets=k, loader_workers=1, scene_ids=tuple(args.learn_scenes))
        per_epoch = -(-len(args.learn_scenes) * 8 // args.batch)
        cfg = cfg.scaled_to(max(1, -(-steps // per_epoch)), decay="late")
        out = tmp / f"learn-{net}-{k}"
        c0 = cpu_now()
        fit(dataset, cfg, out, progress=False)
        cpu = cpu_now() - c0
        # Held-out loss: the same supervision for every variant, predicted views, no augmentation.
        model = build_model(cfg.net_config, seed=0)
        model.load_state_dict(torch.load(out / "checkpoint.pt", weights_only=False)["model"])
        model.train()
        held = GraspDataset(dataset, cfg.net_config, data_config(cfg.replace(augment=False)),
                            scene_ids=list(args.eval_scenes))
        losses = []
        with torch.no_grad():
            for i in range(0, len(held), 2):
                b = collate([held[j] for j in range(i, min(i + 2, len(held)))])
                o = model(b["points"], view_fn=lambda o, b=b: label_view_index(b, o, 0.0))
                losses.append(float(graspnet_loss(o, seed_targets(b, o), cfg)[0]))
        doc = evaluate_planner(dataset, NetworkPlanner(out), EvaluateConfig(
            mode="analytic", views=tuple(args.eval_views), max_scenes=len(args.eval_scenes), plots=False)).document
        aps = [v["AP"] for s in doc["scenes"] for v in s["views"]]
        res = {"variant": label, "config": net, "point_subsets": k, "steps": cfg.epochs * per_epoch,
               "epochs": cfg.epochs,
               "train_cpu_s": cpu, "heldout_loss": statistics.mean(losses), "AP": statistics.mean(aps),
               "AP_views": aps, "load_avg": os.getloadavg()[0]}
        rows.append(res)
        print(f"# learning {label}: {json.dumps(res)}", file=sys.stderr, flush=True)
    return rows


def bench_supervision(dataset: Path, args: argparse.Namespace, tmp: Path) -> list[dict]:
    """Each supervision trains `--ft-epochs` more epochs from the same weights (`--init`, a RUN_DIR), at a
    constant `--ft-lr`, one loader-less process; then the analytic AP on `--val` (views 0-1) with the
    planner's decoding before the recipe (widths x 1.0, one point subset, no cloud check, no view weight)."""
    from simgrasp.evaluate.runner import evaluate_planner
    from simgrasp.evaluate.settings import EvaluateConfig
    from simgrasp.train import TrainConfig, fit
    from simgrasp.train.planner import NetworkPlanner

    rows = []
    with warm_started(args.init):
        for sup in args.supervisions:
            cfg = TrainConfig(epochs=args.ft_epochs, lr=args.ft_lr, lr_decay_steps=(), lr_decay_rates=(),
                              supervision=sup, loader_workers=0, bn_momentum_init=0.01)
            out = tmp / f"ft-{sup}"
            c0 = cpu_now()
            s = fit(dataset, cfg, out, progress=False)
            planner = NetworkPlanner(out, width_scale=1.0, passes=1, cloud_check=False, view_weight=False)
            ecfg = EvaluateConfig(mode="analytic", views=(0, 1), plots=False)
            doc = evaluate_planner(args.val, planner, ecfg).document
            res = {"supervision": sup, "steps": s.steps, "train_cpu_s": cpu_now() - c0,
                   "AP": doc["aggregate"]["all"]["AP"], "loss": s.last["loss"],
                   "angle_acc": s.last["angle_acc"], "score_acc": s.last["score_acc"]}
            rows.append(res)
            print(f"# supervision {sup}: {json.dumps(res)}", file=sys.stderr, flush=True)
    return rows


def bench_crop(dataset: Path, args: argparse.Namespace, tmp: Path) -> list[dict]:
    """Each crop count trains `--ft-epochs` more epochs from `--init` at `--ft-lr`, then AP and top-5
    physics success of the default planner on `--val` (views 0-1)."""
    from simgrasp.evaluate.runner import evaluate_planner
    from simgrasp.evaluate.settings import EvaluateConfig
    from simgrasp.model import get_config
    from simgrasp.train import TrainConfig, fit
    from simgrasp.train.planner import NetworkPlanner

    rows = []
    with warm_started(args.init):
        for k in args.crop_nsamples:
            cfg = TrainConfig(net_override=get_config("cpu").with_(crop_nsample=k), epochs=args.ft_epochs,
                              lr=args.ft_lr, lr_decay_steps=(), lr_decay_rates=(), loader_workers=0,
                              bn_momentum_init=0.01)
            out = tmp / f"crop-{k}"
            c0, t0 = cpu_now(), time.perf_counter()
            s = fit(dataset, cfg, out, progress=False)
            cpu_s, wall_s = cpu_now() - c0, time.perf_counter() - t0
            doc = evaluate_planner(args.val, NetworkPlanner(out, threads=1), EvaluateConfig(
                mode="physics", views=(0, 1), plots=False, top_k=5, physics_ap=False, threads=1)).document
            agg = doc["aggregate"]["all"]
            res = {"crop_nsample": k, "steps": s.steps, "steps_s": s.steps / wall_s,
                   "cpu_s_per_step": cpu_s / s.steps, "AP": agg["AP"],
                   "top5_success": 100 * agg["physics"]["topk_success_rate"],
                   "success_at_1": 100 * agg["physics"]["success_at_1"],
                   "analytic_topk_AP": agg["physics"]["analytic_topk_AP"], "loss": s.last["loss"],
                   "angle_acc": s.last["angle_acc"], "score_acc": s.last["score_acc"]}
            rows.append(res)
            print(f"# crop {k}: {json.dumps(res)}", file=sys.stderr, flush=True)
    return rows


@contextlib.contextmanager
def warm_started(run: Path):
    """While open, every model `simgrasp.train.fit` builds starts from the weights of `run`."""
    from simgrasp.train.checkpoint import load_checkpoint

    init = load_checkpoint(run)["model"]
    build = loop_mod.build_model
    loop_mod.build_model = lambda net, seed=None: _loaded(build(net, seed=seed), init)
    try:
        yield
    finally:
        loop_mod.build_model = build


def _loaded(model: torch.nn.Module, state: dict[str, Any]) -> torch.nn.Module:
    model.load_state_dict(state)
    return model


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child-threads":
        ds, th, wk, st, *sc = argv[1:]
        child_threads(ds, int(th), int(wk), int(st), [int(s) for s in sc])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, help="labeled dataset (simgrasp generate); needed but for 'network'")
    ap.add_argument("--sections", nargs="+", default=["network", "levers"],
                    choices=("network", "levers", "threads", "learning", "supervision", "crop"))
    ap.add_argument("--graspnet", action="store_true", help="network section: also one graspnet step")
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--steps", type=int, default=3, help="network section: timed steps per config")
    ap.add_argument("--train-scenes", type=int, nargs="+", default=[2, 3, 4, 5])
    ap.add_argument("--views", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--epochs", type=int, default=4, help="levers section: epochs per lever")
    ap.add_argument("--levers", nargs="+", default=list(LEVERS), choices=LEVERS)
    ap.add_argument("--score", default="analytic", choices=("analytic", "physical"))
    ap.add_argument("--busy", type=int, default=1, help="threads section: spinning processes beside the run")
    ap.add_argument("--repeats", type=int, default=2, help="threads section: repeats of each variant")
    ap.add_argument("--child-steps", type=int, default=6)
    ap.add_argument("--budget-cpu", type=float, default=150.0, help="learning section: CPU seconds of training")
    ap.add_argument("--learn-scenes", type=int, nargs="+", default=[2, 3, 4, 5, 6, 7, 8, 9, 10, 11])
    ap.add_argument("--eval-scenes", type=int, nargs="+", default=[0, 1], help="held out (the first scenes)")
    ap.add_argument("--eval-views", type=int, nargs="+", default=[0, 4])
    ap.add_argument("--levers-json", type=Path, default=None,
                    help="learning section: take the CPU s/sample of each variant from this earlier --json output")
    ap.add_argument("--init", type=Path,
                    help="supervision section: the RUN_DIR whose weights every variant starts from")
    ap.add_argument("--val", type=Path, help="supervision section: the scenes the AP is measured on")
    ap.add_argument("--supervisions", nargs="+", default=["graspnet", "best-angle", "all-cells"])
    ap.add_argument("--crop-nsamples", type=int, nargs="+", default=[16, 64], help="crop section: points per crop")
    ap.add_argument("--ft-epochs", type=int, default=2)
    ap.add_argument("--ft-lr", type=float, default=3e-4)
    ap.add_argument("--json", type=Path, default=None, help="write the results here (also printed)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    doc: dict[str, Any] = {"machine": {"torch": torch.__version__, "cpus": os.cpu_count(),
                                       "processor": platform.processor() or platform.machine(),
                                       "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
                                       "load_avg_start": os.getloadavg()[0]}, "args": {
        k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}}
    with tempfile.TemporaryDirectory() as tmp:
        if "network" in args.sections:
            doc["network"] = bench_network(["cpu", "cpu-small"] + (["graspnet"] if args.graspnet else []),
                                           args.batch, args.steps)
        if {"levers", "threads", "learning"} & set(args.sections) and args.dataset is None:
            ap.error("--dataset is needed for the levers, threads and learning sections")
        if "levers" in args.sections:
            doc["levers"] = [lever_run(args.dataset, lv, args, Path(tmp)) for lv in args.levers]
        elif "learning" in args.sections:
            doc["levers"] = json.loads(args.levers_json.read_text())["levers"] if args.levers_json else \
                [lever_run(args.dataset, lv, args, Path(tmp)) for lv in ("+loader worker", "cpu-small")]
        if "threads" in args.sections:
            doc["threads"] = bench_threads(args.dataset, args)
        if "learning" in args.sections:
            doc["learning"] = bench_learning(args.dataset, args, doc["levers"], Path(tmp))
        if "supervision" in args.sections:
            if args.dataset is None or args.init is None or args.val is None:
                ap.error("the supervision section needs --dataset, --init and --val")
            doc["supervision"] = bench_supervision(args.dataset, args, Path(tmp))
        if "crop" in args.sections:
            if args.dataset is None or args.init is None or args.val is None:
                ap.error("the crop section needs --dataset, --init and --val")
            doc["crop"] = bench_crop(args.dataset, args, Path(tmp))
    doc["machine"]["load_avg_end"] = os.getloadavg()[0]
    text = json.dumps(loop_mod._jsonable(doc), indent=1)
    if args.json:
        args.json.write_text(text)
    print(text)
    _markdown(doc)


def _markdown(doc: dict[str, Any]) -> None:
    out = sys.stderr
    for r in doc.get("network", []):
        a, b = r["torch_fps"], r["fpsample"]
        print(f"| {r['config']} | {r['points']} | {r['seeds']} | {a['plan_cpu_s']:.3f} / {b['plan_cpu_s']:.3f} | "
              f"{a['sa1_fps_cpu_s'] * 1000:.0f} / {b['sa1_fps_cpu_s'] * 1000:.1f} | "
              f"{b['step_without_plan_cpu_s']:.3f} | "
              f"{b['step_cpu_s']:.3f} | {r['samples_per_cpu_s']:.2f} | {r['infer_cpu_ms']:.0f} |", file=out)
    for r in doc.get("levers", []):
        print(f"| {r['lever']} | {r['first_epoch_samples_s']:.2f} | {r['later_samples_s'] or float('nan'):.2f} | "
              f"{r['later_steps_s'] or float('nan'):.2f} | {r['cpu_s_per_sample']:.3f} | {r['final_loss']:.3f} |",
              file=out)
    for r in doc.get("threads", []):
        print(f"| {r['policy']} | {r['threads']} | {r['loader_workers']} | {r['steps_s']:.3f} | {r['cpu_s']:.1f} |",
              file=out)
    for r in doc.get("learning", []):
        print(f"| {r['variant']} | {r['steps']} | {r['train_cpu_s']:.0f} | {r['heldout_loss']:.3f} | {r['AP']:.1f} |",
              file=out)
    for r in doc.get("crop", []):
        print(f"| {r['crop_nsample']} | {r['steps']} | {r['steps_s']:.2f} | {r['cpu_s_per_step']:.2f} | "
              f"{r['angle_acc']:.3f} | {r['AP']:.1f} | {r['success_at_1']:.1f} | {r['top5_success']:.1f} | "
              f"{r['analytic_topk_AP']:.1f} |", file=out)


if __name__ == "__main__":
    main()
