"""Benchmark the GraspNet network on this machine: training samples/s and inference ms per cloud.

Usage: .venv/bin/python scripts/bench_train.py [--configs cpu graspnet] [--threads 2] [--batch 2]
           [--steps 5] [--infer 5]

For each configuration: synthetic clouds of `num_points` points (a table with boxes), a training step
= forward + the baseline's loss on every head (L_obj + L_view + 0.2·(L_score + L_angle + L_width +
L_tol), cross entropy on random bin labels through simgrasp.losses) + backward + Adam step; inference
= eval-mode forward + decode_grasps on one cloud. Medians over the timed repetitions after one warm-up.
The graspnet configuration runs one forward/backward at 20 000 points (and a single inference) unless
--steps is given for it too. Prints a Markdown table for docs/benchmarks.md.

`--epoch-steps N` (default 8) also measures a real training epoch of the cpu config through
`simgrasp.train.train` on dataset samples (`--dataset DIR`, a labeled dataset; default: a synthetic
labeled dataset in the real formats, `simgrasp.data.synthetic`, 4 scenes x 2 views): sample loading,
sampling, augmentation and label mapping, the forward pass, per-seed assignment, GraspNet's loss with the
baseline loss, backward and Adam, for N optimizer steps; it extrapolates the time of an epoch of 100 scenes
x 8 views = 800 samples, and times `NetworkPlanner` inference on the dataset's clouds.
"""

from __future__ import annotations

import os

# Spinning OpenMP workers thrash when other jobs share the cores (measured: 2 threads ran 5-10x
# slower than 1 with the default policy on the shared 2-core machine); passive waiting fixes that.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import platform
import statistics
import sys
import time

import torch

from simgrasp.losses import LOSSES
from simgrasp.model import CONFIGS, build_model, decode_grasps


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
        logits = out[key]
        flat = logits.reshape(-1, logits.shape[-1])  # classes (bins, angles) are the last dim
        labels = torch.randint(-1, flat.shape[1], (flat.shape[0],), generator=g)  # some missing
        return ce(flat, labels)

    return term("objectness_logits") + term("view_logits") + 0.2 * (
        term("score_logits") + term("angle_logits") + term("width_logits") + term("tolerance_logits"))


def bench(name: str, batch: int, steps: int, infer: int, seed: int = 0) -> dict[str, float]:
    cfg = CONFIGS[name]
    g = torch.Generator().manual_seed(seed)
    model = build_model(cfg, seed=seed)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    clouds = torch.stack([synthetic_cloud(cfg.num_points, g) for _ in range(batch)])
    times, ctimes = [], []
    for i in range(steps + 1):  # first step is a warm-up
        t0, c0 = time.perf_counter(), time.process_time()
        out = model(clouds)
        loss = head_loss(out, g)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t0)
        ctimes.append(time.process_time() - c0)
    train = times[1:] if steps > 0 else times
    ctrain = ctimes[1:] if steps > 0 else ctimes
    model.eval()
    one = clouds[:1]
    itimes, citimes = [], []
    with torch.no_grad():
        for i in range(infer + 1):
            t0, c0 = time.perf_counter(), time.process_time()
            rows = decode_grasps(model(one), cfg, topk=50)
            itimes.append(time.perf_counter() - t0)
            citimes.append(time.process_time() - c0)
    inf = itimes[1:] if infer > 0 else itimes
    cinf = citimes[1:] if infer > 0 else citimes
    step_s = statistics.median(train)
    res = {
        "config": name, "points": cfg.num_points, "seeds": cfg.num_seeds, "views": cfg.num_view,
        "params_m": sum(p.numel() for p in model.parameters()) / 1e6, "batch": batch,
        "step_s": step_s, "train_samples_s": batch / step_s, "infer_ms": 1000 * statistics.median(inf),
        "n_train": len(train), "n_infer": len(inf), "rows": rows.shape[0],
        # CPU seconds of this process: with other jobs on the cores, wall time overstates the cost.
        "step_cpu_s": statistics.median(ctrain), "infer_cpu_ms": 1000 * statistics.median(cinf),
        "threads": torch.get_num_threads(),
    }
    print(f"# {name}: step {step_s:.2f} s (batch {batch}, {len(train)} timed), {res['train_samples_s']:.2f} "
          f"samples/s, inference {res['infer_ms']:.0f} ms/cloud ({len(inf)} timed)", file=sys.stderr)
    return res


def bench_epoch(dataset: str | None, steps: int, batch: int, threads: int, infer: int) -> dict[str, float]:
    """A real training epoch's throughput (cpu config) and planner inference on dataset clouds."""
    import tempfile
    from pathlib import Path

    from simgrasp.data import DataConfig, GraspDataset
    from simgrasp.data.synthetic import write_synthetic_dataset
    from simgrasp.model import CPU
    from simgrasp.train import NetworkPlanner, TrainConfig, train

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(dataset) if dataset else write_synthetic_dataset(Path(tmp) / "ds", n_scenes=4, n_views=2,
                                                                     points_per_view=30_000, grasp_points=48,
                                                                     grid_views=60, grid_angles=6)
        cfg = TrainConfig(net="cpu", loss="baseline", batch_size=batch, threads=threads, epochs=1)
        ds = GraspDataset(root, CPU, DataConfig(num_points=CPU.num_points, augment=True))
        t0 = time.perf_counter()
        for i in range(min(len(ds), 4)):
            ds[i]
        load_s = (time.perf_counter() - t0) / min(len(ds), 4)
        warm = train(ds, cfg, Path(tmp) / "warm", progress=False, max_steps=1)  # warm-up (first-call costs)
        del warm
        t0, c0 = time.perf_counter(), time.process_time()
        s = train(ds, cfg, Path(tmp) / "run", progress=False, max_steps=steps)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        samples = s["steps"] * batch
        # Inference through the planner (sampling + eval forward + decode + world frame) on dataset clouds.
        cfg1 = cfg.replace(epochs=1)
        train(GraspDataset(root, CPU, DataConfig(num_points=CPU.num_points), scene_ids=[ds.samples[0][0]],
                           views=[ds.samples[0][1]]), cfg1, Path(tmp) / "one", progress=False)
        planner = NetworkPlanner(Path(tmp) / "one", topk=50, threads=threads)
        times = []
        for i in range(infer + 1):
            sid, view = ds.samples[i % len(ds)]
            pts, _ = ds.scenes.cloud(sid, view)
            T = ds.camera_poses(sid)[view]
            from simgrasp.core.transforms import invert_T
            Tcw = invert_T(T)
            cam = pts.astype("float64") @ Tcw[:3, :3].T + Tcw[:3, 3]
            t1 = time.perf_counter()
            planner.plan_cloud(cam, T)
            times.append(time.perf_counter() - t1)
    res = {"dataset": str(dataset or "synthetic (4 scenes x 2 views, 30 000 points a view)"),
           "epoch_samples_s": samples / wall, "epoch_cpu_s_per_sample": cpu / samples,
           "epoch_800_min": 800 / (samples / wall) / 60, "load_ms": 1000 * load_s, "samples": samples,
           "planner_ms": 1000 * statistics.median(times[1:] if infer else times), "n_infer": max(infer, 1)}
    print(f"# real epoch (cpu config): {res['epoch_samples_s']:.2f} samples/s over {samples} samples "
          f"({res['epoch_cpu_s_per_sample']:.2f} CPU s a sample), sample loading {res['load_ms']:.0f} ms; "
          f"100 scenes x 8 views: {res['epoch_800_min']:.1f} min; planner {res['planner_ms']:.0f} ms/cloud",
          file=sys.stderr)
    return res


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", nargs="+", default=["cpu", "graspnet"], choices=sorted(CONFIGS))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--batch", type=int, default=2, help="training batch of the cpu config")
    ap.add_argument("--steps", type=int, default=5, help="timed training steps of the cpu config")
    ap.add_argument("--infer", type=int, default=5, help="timed inferences of the cpu config")
    ap.add_argument("--epoch-steps", type=int, default=8, help="optimizer steps of the real-epoch run (0: skip)")
    ap.add_argument("--dataset", default=None, help="labeled dataset for the real-epoch run (default: synthetic)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    load0 = os.getloadavg()[0]
    rows = []
    for name in args.configs:
        if name == "graspnet":  # one forward/backward at 20 000 points is the requirement; it is slow
            rows.append(bench(name, batch=1, steps=0, infer=1))
        else:
            rows.append(bench(name, batch=args.batch, steps=args.steps, infer=args.infer))
    epoch = bench_epoch(args.dataset, args.epoch_steps, args.batch, args.threads, args.infer) \
        if args.epoch_steps > 0 and "cpu" in args.configs else None
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, OMP_WAIT_POLICY="
          f"{os.environ.get('OMP_WAIT_POLICY')}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, 1-min load average {load0:.1f} at start, "
          f"{os.getloadavg()[0]:.1f} at end (other jobs share the cores)")
    print("| config | threads | points | seeds | V | params (M) | batch | train step wall s (CPU s) | "
          "train samples/s | inference ms/cloud wall (CPU) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['config']} | {r['threads']} | {r['points']} | {r['seeds']} | {r['views']} | {r['params_m']:.2f} | "
              f"{r['batch']} | {r['step_s']:.2f} ({r['step_cpu_s']:.2f}), n={r['n_train']} | "
              f"{r['train_samples_s']:.2f} | {r['infer_ms']:.0f} ({r['infer_cpu_ms']:.0f}), n={r['n_infer']} |")

    if epoch is not None:
        print()
        print("| real epoch, cpu config (dataset) | train samples/s (wall) | CPU s / sample | "
              "100 scenes x 8 views | sample loading ms | planner ms/cloud (wall) |")
        print("|---|---|---|---|---|---|")
        print(f"| {epoch['dataset']}, {epoch['samples']} samples | {epoch['epoch_samples_s']:.2f} | "
              f"{epoch['epoch_cpu_s_per_sample']:.2f} | {epoch['epoch_800_min']:.1f} min | {epoch['load_ms']:.0f} | "
              f"{epoch['planner_ms']:.0f}, n={epoch['n_infer']} |")


if __name__ == "__main__":
    main()
