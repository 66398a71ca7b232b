"""Benchmark of the analytic label stage (simgrasp.candidates) on a 10-object pile.

Reports analytic candidates per second per core for the default grid and GraspNet's full grid, with
the time split into the object-frame stage (cold: computed; warm: read from the cache) and the
scene stage (table and neighbour collision). Runs single-threaded (numpy/BLAS and embree pinned to one
thread) so the figure is per core.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/bench_analytic.py [--scene-seed 0] [--grids default,graspnet]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "TBB_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simgrasp.assets.library import Library
from simgrasp.candidates import CandidateConfig, label_scene_analytic
from simgrasp.candidates.contacts import ray_engine_name
from simgrasp.scenes.spec import SceneObject, SceneSpec


def pile_scene(library: Library, n_objects: int, seed: int) -> tuple[SceneSpec, str]:
    """A settled 10-object pile from simgrasp.scenes when it can make one, else objects placed upright
    on a grid on the table (no overlap)."""
    try:
        from simgrasp.scenes.config import load_scene_config
        from simgrasp.scenes.settle import make_scene

        cfg = load_scene_config(ROOT / "scenes" / "pile.toml")
        import dataclasses

        cfg = dataclasses.replace(cfg, n_objects=(n_objects, n_objects))
        res = make_scene(cfg, library, 0, seed)
        spec = getattr(res, "spec", None)
        if spec is not None and len(spec.objects) == n_objects:
            return spec, "simgrasp.scenes.make_scene(pile.toml), settled in MuJoCo"
    except Exception as exc:  # noqa: BLE001 - the scenes stage may not be ready; fall back, say so
        print(f"[bench] scenes sampler unavailable ({type(exc).__name__}: {exc}); placing objects myself")
    rng = np.random.default_rng(seed)
    recs = [library.objects[i] for i in rng.choice(len(library.objects), n_objects, replace=False)]
    objs, x, y, row_h = [], -0.15, -0.15, 0.0
    for r in recs:
        ex = r.extents_m
        if x + ex[0] > 0.3:
            x, y, row_h = -0.15, y + row_h + 0.005, 0.0
        lo_z = -min(_vertices_z(library, r))
        objs.append(SceneObject(r.name, (x + ex[0] / 2, y + ex[1] / 2, lo_z), (1.0, 0.0, 0.0, 0.0), 0.6, r.mass_kg))
        x += ex[0] + 0.005
        row_h = max(row_h, ex[1])
    spec = SceneSpec(0, seed, "grid", "all", library.hash, tuple(objs))
    return spec, "objects upright on a grid on the table, 5 mm apart (own placement)"


def _vertices_z(library: Library, rec) -> np.ndarray:
    from simgrasp.assets.objects import load_mesh

    return load_mesh(library.root, rec.collision_mesh).vertices[:, 2]


def run(spec: SceneSpec, library: Library, cfg: CandidateConfig) -> dict:
    out = {}
    for phase in ("cold", "warm"):
        t = time.perf_counter()
        labels = label_scene_analytic(spec, library, cfg)
        out[phase] = {**labels.stats, "wall_s": time.perf_counter() - t}
        del labels
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene-seed", type=int, default=0)
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--grids", default="default,graspnet")
    ap.add_argument("--library", default=None)
    args = ap.parse_args()
    library = Library.load(args.library)
    spec, how = pile_scene(library, args.objects, args.scene_seed)
    print(f"[bench] scene: {how}; objects: {[o.name for o in spec.objects]}")
    results = {"scene": how, "objects": [o.name for o in spec.objects], "machine": platform.platform(),
               "cpus": os.cpu_count(), "ray_engine": ray_engine_name("auto"), "grids": {}}
    with tempfile.TemporaryDirectory() as tmp:  # a fresh cache, so "cold" really computes
        for name in args.grids.split(","):
            cfg = CandidateConfig.graspnet() if name == "graspnet" else CandidateConfig()
            cfg = cfg.replace(cache_dir=str(Path(tmp) / name))
            r = run(spec, library, cfg)
            grid = f"{cfg.n_points} pts x {cfg.n_views} views x {cfg.n_angles} angles x {len(cfg.depths)} depths"
            results["grids"][name] = {"grid": grid, **r}
            for phase, s in r.items():
                print(f"[bench] {name:8s} {phase}: {s['candidates']:>9d} candidates; "
                      f"wall: object {s['time_object_s']:6.1f} s "
                      f"+ scene {s['time_scene_s']:6.1f} s = {s['time_total_s']:6.1f} s; "
                      f"CPU: object {s['cpu_object_s']:6.1f} s "
                      f"+ scene {s['cpu_scene_s']:6.1f} s = {s['cpu_total_s']:6.1f} s, "
                      f"{s['candidates'] / s['cpu_total_s']:>8.0f} cand per CPU-s; "
                      f"collision-free {s['collision_free']}, "
                      f"valid {s['valid']}, force-closed valid {s['force_closed_valid']}")
    print(json.dumps(results, indent=1, default=float))


if __name__ == "__main__":
    main()
