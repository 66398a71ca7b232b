"""Benchmark of the scenes stage: scenes per minute for 10-object piles with 8 views, and the per-scene
split between sampling, compiling, settling, rendering (incl. point clouds) and writing.

    .venv/bin/python scripts/bench_scenes.py --count 30 --workers 2

Writes into a temporary directory (removed afterwards) and prints a Markdown table for docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", type=Path, default=ROOT / "scenes" / "pile.toml")
    ap.add_argument("--count", type=int, default=30)
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--views", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-ply", action="store_true", help="skip the per-view PLY files")
    ap.add_argument("--library", type=Path, default=None)
    args = ap.parse_args()

    from simgrasp.stages.base import ParallelOptions
    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    cfg = ScenesConfig(count=args.count, seed=args.seed, views=args.views, n_objects=(args.objects, args.objects),
                       ply=not args.no_ply, no_progress=True, parallel=ParallelOptions(workers=args.workers))
    out = Path(tempfile.mkdtemp(prefix="bench_scenes_"))
    try:
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        rep = run_scenes(cfg, ScenesInputs(args.family, library=args.library), out / "ds")
        wall = time.perf_counter() - t0
        load1 = os.getloadavg()[0]
        size = sum(p.stat().st_size for p in (out / "ds").rglob("*") if p.is_file())
    finally:
        shutil.rmtree(out, ignore_errors=True)
    t = rep.timings_mean_s
    n = rep.scenes_accepted
    print(f"command: scripts/bench_scenes.py --count {args.count} --workers {args.workers} --views {args.views}"
          f" --objects {args.objects}{' --no-ply' if args.no_ply else ''}")
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}, load average {load0:.1f} -> {load1:.1f}")
    print(f"scenes: {n} accepted, {rep.attempts_rejected} rejected attempts {dict(rep.rejected_reasons)}")
    print(f"wall {wall:.1f} s -> {60.0 * args.count / wall:.1f} scenes/min, {size / max(n, 1) / 1e6:.1f} MB/scene")
    print()
    print("| per scene (mean, one worker's time) | s |")
    print("|---|---|")
    for k in ("sample_s", "compile_s", "settle_s", "render_s", "write_s", "total_s", "cpu_s"):
        print(f"| {k[:-2]} | {t.get(k, float('nan')):.3f} |")
    cpu = t.get("cpu_s", float("nan"))
    print(f"\nCPU-bound estimate on {args.workers} free cores: {60.0 * args.workers / cpu:.1f} scenes/min "
          f"(60 x workers / CPU s per accepted scene, rejected attempts included)")


if __name__ == "__main__":
    main()
