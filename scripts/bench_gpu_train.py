"""Benchmark: training steps per second on a GPU (bf16 autocast) against the CPU, on one labelled dataset.

Runs `simgrasp.train.fit` for --warmup + --steps optimizer steps per device (the warm-up steps are
not timed: CUDA context, kernel selection, the first neighbour plans) and reports steps/s and
samples/s. It is prepared for a machine with a GPU; without one the cuda row says so and only the CPU
row is measured.

    PYTHONPATH=. .venv/bin/python scripts/bench_gpu_train.py --dataset runs/le100/data/train \
        --net cpu --steps 40 --warmup 5 --devices cuda cpu --json /tmp/bench_gpu.json

A dataset small enough to carry to the GPU machine: `simgrasp generate` a few piles there, or copy a
labelled dataset folder (docs/benchmarks.md, "Training on a GPU").
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import torch

from simgrasp.train import TrainConfig, fit


def bench(dataset: Path, device: str, net: str, steps: int, warmup: int, batch: int, threads: int) -> dict:
    if device == "cuda" and not torch.cuda.is_available():
        return {"device": device, "available": False}
    cfg = TrainConfig(net=net, device=device, epochs=1000, batch_size=batch, threads=threads, augment=True,
                      bn_recalibrate_samples=0, lr_decay_steps=(), lr_decay_rates=(), loader_workers=0)
    with tempfile.TemporaryDirectory() as tmp:
        fit(dataset, cfg, Path(tmp) / "warm", progress=False, max_steps=warmup)
        if device == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        fit(dataset, cfg, Path(tmp) / "timed", progress=False, max_steps=steps)
        if device == "cuda":
            torch.cuda.synchronize()
        wall = time.perf_counter() - t0
    out = {"device": device, "available": True, "steps": steps, "batch_size": batch, "wall_s": wall,
           "steps_per_s": steps / wall, "samples_per_s": steps * batch / wall, "net": net, "threads": threads}
    if device == "cuda":
        out["gpu"] = torch.cuda.get_device_name(0)
        out["max_memory_gib"] = torch.cuda.max_memory_allocated() / 2**30
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", type=Path, required=True)
    ap.add_argument("--net", default="cpu", choices=("cpu", "cpu-small", "graspnet"))
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--batch-size", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--devices", nargs="+", default=["cuda", "cpu"], choices=("cuda", "cpu"))
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    rows = [bench(args.dataset, d, args.net, args.steps, args.warmup, args.batch_size, args.threads)
            for d in args.devices]
    doc = {"machine": platform.node(), "torch": torch.__version__, "cpu_count": os.cpu_count(), "rows": rows}
    print(json.dumps(doc, indent=1))
    if args.json:
        args.json.write_text(json.dumps(doc, indent=1))


if __name__ == "__main__":
    main()
