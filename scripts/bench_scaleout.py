"""Scenes and labels per minute on the local process pool and on a local Ray instance, in one run.

Both backends run the same stage functions on the same config and seed (the script checks that they
write the same bytes), alternating `--repeats` times so that a change of machine load hits both; the
Ray instance is started once (its start-up time is reported on its own) and reused, as the CLI does.

    .venv/bin/python scripts/bench_scaleout.py --scenes 8 --workers 2 --repeats 2 --json bench_scaleout.json

Scenes: `scenes/pile.toml`, 10 objects, 8 views. Labels: the default candidate grid and physics budget
`--budget` per scene (warm candidate cache after the first repeat, as in a long run).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(p.relative_to(root).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def _one(backend: str, cfg, lcfg, out: Path, workers: int, threads: int) -> dict:
    from simgrasp.stages.base import ParallelOptions
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels
    from simgrasp.stages.scenes import ScenesInputs, run_scenes

    where = ParallelOptions(workers=workers, backend=backend)
    t0 = time.perf_counter()
    rep = run_scenes(dataclasses.replace(cfg, parallel=where), ScenesInputs(ROOT / "scenes" / "pile.toml"), out)
    t1 = time.perf_counter()
    lrep = run_labels(LabelsConfig(lcfg, threads=threads, no_progress=True, parallel=where), LabelsInputs(), out)
    t2 = time.perf_counter()
    n = rep.scenes_accepted
    return {"backend": backend, "scenes": n, "scenes_s": t1 - t0, "labels_s": t2 - t1,
            "scenes_per_min": 60 * n / (t1 - t0), "labels_per_min": 60 * lrep.scenes_labeled / (t2 - t1),
            "digest": _digest(out)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1, help="trial threads per labels worker")
    ap.add_argument("--budget", type=int, default=50, help="physics-verified candidates per scene")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    from simgrasp.labels.config import LabelConfig
    from simgrasp.runtime.parallel import ensure_ray
    from simgrasp.stages.scenes import ScenesConfig

    cfg = ScenesConfig(count=args.scenes, seed=0, views=8, n_objects=(10, 10), no_progress=True)
    lcfg = LabelConfig.for_grid("default", physics_budget=args.budget, label_seed=0)
    t0 = time.perf_counter()
    ensure_ray(workers=args.workers)
    ray_start = time.perf_counter() - t0
    tmp = Path(tempfile.mkdtemp(prefix="bench_scaleout_"))
    runs, load0 = [], os.getloadavg()[0]
    try:
        for r in range(args.repeats):
            for backend in ("process", "ray") if r % 2 == 0 else ("ray", "process"):
                out = tmp / f"{backend}-{r}"
                runs.append(_one(backend, cfg, lcfg, out, args.workers, args.threads))
                print(json.dumps({k: (round(v, 2) if isinstance(v, float) else v) for k, v in runs[-1].items()}))
                shutil.rmtree(out, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    summary = {"command": f"scripts/bench_scaleout.py --scenes {args.scenes} --workers {args.workers} "
               f"--threads {args.threads} --budget {args.budget} --repeats {args.repeats}",
               "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
               "load_average": [round(load0, 1), round(os.getloadavg()[0], 1)], "ray_start_s": round(ray_start, 1),
               "same_bytes": len({r["digest"] for r in runs}) == 1, "runs": runs}
    for b in ("process", "ray"):
        mine = [r for r in runs if r["backend"] == b]
        summary[b] = {k: round(statistics.median(r[k] for r in mine), 2) for k in ("scenes_per_min", "labels_per_min")}
    summary["ray_over_process"] = {k: round(summary["ray"][k] / summary["process"][k], 3)
                                   for k in ("scenes_per_min", "labels_per_min")}
    print(json.dumps({k: v for k, v in summary.items() if k != "runs"}, indent=1))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
