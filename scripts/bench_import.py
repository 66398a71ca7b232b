"""Benchmark of `simgrasp assets import`: time per object, CoACD share, cached re-import.

Generates three representative meshes procedurally in a temporary folder (no downloads):
  can   convex cylinder, 64 sections (primitive-like: one hull, no CoACD)
  cup   non-convex revolved cup, 512 faces (CoACD)
  mug   non-convex mug with a handle, ~34k faces (the size of a YCB google_16k mesh: decimated
        to the collision face budget, then CoACD)
Each mesh is imported alone into a fresh library with an empty CoACD cache (cold), `--reps` times,
then once more with the warm cache (cached re-import). Prints a markdown table of medians.

    .venv/bin/python scripts/bench_import.py [--reps 3] [--json out.json]

Corpus mode: one cold import of a real-mesh corpus (scripts/make_import_corpus.py) with `--workers`,
reporting wall time, the CPU seconds of every item (worker + CoACD child processes), imported /
rejected counts, how the hulls were made and what was repaired. `--before` imports with the settings
of the first importer (CoACD's defaults 0.05 / 2000 / 150 / 3, no time limit, no reuse of convex
pieces, strict repair), bounded by `--max-minutes`:

    .venv/bin/python scripts/bench_import.py --corpus /tmp/import_corpus --workers 2 --json after.json
    .venv/bin/python scripts/bench_import.py --corpus /tmp/import_corpus --workers 2 --before --max-minutes 25
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from simgrasp.assets.importer import ImportConfig, import_meshes


def make_meshes(folder: Path) -> dict[str, Path]:
    """Write the benchmark meshes into `folder`; returns name -> file."""
    out: dict[str, Path] = {}
    out["can"] = folder / "can.stl"
    trimesh.creation.cylinder(radius=0.035, height=0.11, sections=64).export(out["can"])
    prof = np.array([[0, 0], [0.04, 0], [0.04, 0.09], [0.035, 0.09], [0.035, 0.006], [0, 0.006]])
    out["cup"] = folder / "cup.obj"
    trimesh.creation.revolve(prof, sections=64).export(out["cup"])
    t = np.linspace(0.0, 1.0, 40)
    outer = np.c_[np.full(40, 0.04), 0.09 * t]
    inner = np.c_[np.full(40, 0.035), 0.09 * t[::-1] * 0.933 + 0.006]
    body = trimesh.creation.revolve(np.vstack([[0, 0], outer, inner, [0, 0.006]]), sections=180)
    handle = trimesh.creation.torus(
        major_radius=0.025, minor_radius=0.006, major_sections=96, minor_sections=32
    )
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([0.055, 0.0, 0.045])
    out["mug"] = folder / "mug.obj"
    trimesh.boolean.union([body, handle], engine="manifold").export(out["mug"])
    return out


def bench(reps: int) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        meshes = make_meshes(tmp)
        for name, path in meshes.items():
            cold, stages = [], []
            faces = len(trimesh.load(path, force="mesh", process=False).faces)
            for r in range(reps):
                cfg = ImportConfig(cache_dir=tmp / f"cache-{name}-{r}", progress=False)
                t0 = time.perf_counter()
                rep = import_meshes([path], tmp / f"lib-{name}-{r}", cfg)
                cold.append(time.perf_counter() - t0)
                item = rep.items[0]
                if not item.ok:
                    raise SystemExit(f"{name}: {item.message}")
                stages.append(item.timings)
            t0 = time.perf_counter()
            rep = import_meshes([path], tmp / f"lib-{name}-0", cfg)  # last cold run's cache: warm now
            cached = time.perf_counter() - t0
            med = {
                k: statistics.median(s.get(k, 0.0) for s in stages)
                for k in ("load", "repair", "write", "coacd")
            }
            total = statistics.median(cold)
            rows.append(
                {
                    "mesh": name,
                    "faces": faces,
                    "hulls": rep.items[0].record.n_hulls,
                    "cold_s": total,
                    **{f"{k}_s": v for k, v in med.items()},
                    "coacd_share": med["coacd"] / total,
                    "cached_s": cached,
                    "message": rep.items[0].message,
                }
            )
    return rows


BEFORE = {"coacd_threshold": 0.05, "coacd_resolution": 2000, "coacd_mcts_iterations": 150, "coacd_mcts_depth": 3,
              "time_limit": 0.0, "no_reuse_pieces": True, "repair": "strict"}


def bench_corpus(corpus: Path, workers: int, before: bool, max_minutes: float) -> dict:
    """One cold import of `corpus` in a subprocess-free run; the summary (see the module docstring)."""
    import collections
    import os
    import signal
    from dataclasses import replace

    with tempfile.TemporaryDirectory() as tmp:
        cfg = ImportConfig(cache_dir=Path(tmp) / "cache", progress=False)
        cfg = replace(cfg, **BEFORE) if before else cfg
        load0 = os.getloadavg()[0]
        signal.signal(signal.SIGALRM, lambda *_: (_ for _ in ()).throw(TimeoutError()))
        signal.alarm(int(60 * max_minutes))
        t0 = time.perf_counter()
        try:
            rep = import_meshes([corpus], Path(tmp) / "lib", cfg, workers=workers)
            finished = True
        except TimeoutError:
            rep, finished = None, False
        finally:
            signal.alarm(0)
        wall = time.perf_counter() - t0
        n_done = len(list((Path(tmp) / "lib").glob("*/object.json")))
    out = {"corpus": str(corpus), "workers": workers, "settings": "before" if before else "after",
           "finished": finished, "wall_s": round(wall, 1), "load_average_start": round(load0, 1),
           "load_average_end": round(os.getloadavg()[0], 1), "objects_done": n_done}
    if rep is None:
        return out
    ok = [i for i in rep.items if i.ok]
    cpu = sum(i.timings.get("cpu", 0.0) for i in ok)
    out.update(n_inputs=len(rep.items), imported=rep.n_imported, rejected=rep.n_rejected,
               rejected_reasons=[f"{Path(i.path).name}: {i.message}" for i in rep.items if not i.ok],
               cpu_s_total=round(cpu, 1), cpu_bound_wall_2_cores_s=round(cpu / 2, 1),
               hulls_made_by=dict(collections.Counter(i.record.extra.get("hulls", {}).get("used", "?") for i in ok)),
               repaired=sum(1 for i in ok if any(w in " ".join(i.record.extra.get("repairs", []))
                                                   for w in ("MeshFix", "voxel remesh", "convex hull"))),
               slowest=[(Path(i.path).name, round(i.timings.get("cpu", 0.0), 1)) for i in
                        sorted(ok, key=lambda i: -i.timings.get("cpu", 0.0))[:8]])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--corpus", type=Path, default=None, help="import this corpus folder instead (corpus mode)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--before", action="store_true", help="corpus mode with the first importer's settings")
    ap.add_argument("--max-minutes", type=float, default=30.0, help="corpus mode: stop after this long")
    args = ap.parse_args()
    if args.corpus is not None:
        summary = bench_corpus(args.corpus, args.workers, args.before, args.max_minutes)
        print(json.dumps(summary, indent=1))
        if args.json:
            args.json.write_text(json.dumps(summary, indent=1))
        return 0
    rows = bench(args.reps)
    print(f"machine: {platform.machine()}, {platform.python_version()}, reps={args.reps} (medians)")
    print(
        "| mesh | faces in | hulls | import, cold (s) | load | repair+simplify | write (incl. CoACD) | CoACD | "
        "CoACD share | cached re-import (s) |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['mesh']} | {r['faces']} | {r['hulls']} | {r['cold_s']:.2f} | {r['load_s']:.2f} | "
            f"{r['repair_s']:.2f} | "
            f"{r['write_s']:.2f} | {r['coacd_s']:.2f} | {100 * r['coacd_share']:.0f}% | {r['cached_s']:.2f} |"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
