"""Benchmark: corrupting a 100-scene labelled dataset (`simgrasp.stages.corrupt.run_corrupt`).

Builds a temporary dataset of N scenes whose label files are copies of one scene's labels.npz in the
real format (`simgrasp.io.labels`): either a synthetic scene of realistic size (default: the default
candidate grid, 10 objects x 48 points x 60 views x 6 angles x 4 depths = 691 200 cells, a fraction
--valid of them valid label rows, --physics verified rows) or a real labelled scene (--source DATASET
--scene I). Then times `run_corrupt` for several models (each overlay written from scratch) and
prints a JSON summary. Models that need the scene's views (missing-visibility) are left out, since the
synthetic dataset has no views. Unit models (missing, noisy) also compute the invariants' counts over
every cell for the three score sources.

    .venv/bin/python scripts/bench_corrupt.py --scenes 100 --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from simgrasp.io import labels as L
from simgrasp.io.atomic import atomic_write_json
from simgrasp.io.meta import artifact_meta
from simgrasp.io.overlays import read_overlay_meta
from simgrasp.stages.corrupt import CorruptConfig, CorruptInputs, corruption_model, run_corrupt

MODELS = [
    ("missing", {"kappa": 0.5}),
    ("noisy", {"kappa": 0.5, "factor": 0.5}),
    ("missing-valid", {"kappa": 0.5}),
    ("missing-best", {"kappa": 0.5}),
    ("flip-symmetric", {"kappa": 0.2}),
    ("gaussian", {"kappa": 1.0, "sigma_center": 0.003}),
    ("analytic-as-truth", {}),
]


def synthetic_scene(rng: np.random.Generator, objects: int, points: int, views: int, angles: int, valid: float,
                    physics: int) -> L.SceneLabels:
    """One scene's labels in the real format with random but well-formed contents."""
    P, V, A, D = objects * points, views, angles, 4
    n = P * V * A * D
    mu = np.array([0.2, 0.4, 0.6, 0.8, 1.0, 1.2])
    flags = np.where(rng.random(n) < valid, 0, L.FLAG_COLLIDES | L.FLAG_COLLIDES_PATH).astype(np.uint8)
    fc = np.where(rng.random(n) < 0.6, mu[rng.integers(0, len(mu), n)], np.nan).astype(np.float32)
    cells = np.sort(rng.choice(np.flatnonzero(flags == 0), size=physics, replace=False))
    M = len(cells)
    arrays = {
        "views": np.tile([0.0, 0.0, 1.0], (V, 1)),
        "angles": np.arange(A) * np.pi / A,
        "depths": np.array([0.01, 0.02, 0.03, 0.04]),
        "R_object_grasp": np.broadcast_to(np.eye(3), (V, A, 3, 3)).copy(),
        "analytic_friction": mu,
        "physics_friction": mu[:5],
        "grasp_height": np.float64(0.02),
        "object_pose": np.broadcast_to(np.eye(4), (objects, 4, 4)).copy(),
        "object_point_offsets": np.arange(objects + 1) * points,
        "point_object_id": np.repeat(np.arange(objects), points),
        "points_object": rng.normal(0, 0.03, (P, 3)),
        "points_world": rng.normal(0, 0.1, (P, 3)),
        "fc_score": fc.reshape(P, V, A, D),
        "width": rng.uniform(0.01, 0.09, n).reshape(P, V, A, D),
        "flags": flags.reshape(P, V, A, D),
        "phys_cell": cells,
        "phys_score": np.where(rng.random(M) < 0.4, mu[rng.integers(0, 5, M)], np.nan),
        "phys_tested": np.full((M, 5), -1),
    }
    for name, (dtype, shape) in L.PHYS_ARRAYS.items():
        if name not in arrays:
            arrays[name] = np.zeros(tuple({"M": M, "Fp": 5}.get(s, s) for s in shape), dtype=dtype)
    return L.SceneLabels(**arrays)


def build_dataset(root: Path, scenes: int, source: Path | None, scene: int, args: argparse.Namespace) -> dict:
    """Copy one scene's labels.npz into `scenes` shards of a fresh dataset; returns its sizes."""
    if source is not None:
        src = Path(source) / "scenes" / f"scene_{scene:05d}" / L.LABELS_NPZ
        labels = L.read_scene_labels(src.parent)
    else:
        labels = synthetic_scene(np.random.default_rng(0), args.objects, args.points, args.views, args.angles,
                                 args.valid, args.physics)
    data = L.labels_npz_bytes(labels)
    rows = int(labels.valid.sum())
    for i in range(scenes):
        shard = root / "scenes" / f"scene_{i:05d}"
        shard.mkdir(parents=True)
        (shard / L.LABELS_NPZ).write_bytes(data)
        (shard / L.LABELS_JSON).write_text(json.dumps({"label_schema_version": L.LABELS_SCHEMA_VERSION}))
    atomic_write_json(root / L.LABELS_META, artifact_meta(L.LABELS_KIND, {"bench": True}, 0, None,
                                                          schema_version=L.LABELS_SCHEMA_VERSION))
    return {"cells_per_scene": labels.n_cells, "rows_per_scene": rows, "rows_total": rows * scenes,
            "labels_npz_mb_per_scene": round(len(data) / 1e6, 2),
            "source": str(source) if source else "synthetic"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3, help="runs per model (median reported)")
    ap.add_argument("--source", type=Path, default=None, help="copy this labelled dataset's scene instead")
    ap.add_argument("--scene", type=int, default=0)
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--points", type=int, default=48)
    ap.add_argument("--views", type=int, default=60)
    ap.add_argument("--angles", type=int, default=6)
    ap.add_argument("--valid", type=float, default=0.10, help="fraction of cells that are label rows")
    ap.add_argument("--physics", type=int, default=300, help="verified rows per scene")
    ap.add_argument("--out", type=Path, default=None, help="also write the summary JSON here")
    args = ap.parse_args()
    load_start = os.getloadavg()[0]
    tmp = Path(tempfile.mkdtemp(prefix="bench_corrupt_"))
    try:
        root = tmp / "dataset"
        t0 = time.perf_counter()
        info = build_dataset(root, args.scenes, args.source, args.scene, args)
        info["build_s"] = round(time.perf_counter() - t0, 2)
        results = {}
        for model, params in MODELS:
            walls, cpus = [], []
            for r in range(args.repeat):
                c0, w0 = time.process_time(), time.perf_counter()
                run_corrupt(CorruptConfig(corruption_model(model, **params), seed=r, force=True), CorruptInputs(root),
                            root / "corruptions" / "bench")
                meta = read_overlay_meta(root, "bench")
                walls.append(time.perf_counter() - w0)
                cpus.append(time.process_time() - c0)
            size = sum(p.stat().st_size for p in (root / "corruptions" / "bench").iterdir())
            results[model] = {"params": params, "wall_s_median": round(statistics.median(walls), 3),
                              "wall_s_all": [round(w, 3) for w in walls],
                              "cpu_s_median": round(statistics.median(cpus), 3),
                              "rows_per_s": round(info["rows_total"] / statistics.median(walls)),
                              "overlay_mb": round(size / 1e6, 3), "unit": meta["unit"]}
            r = meta["ratios"]
            if meta["unit"] == "point-view":  # unit models: hidden / scaled (point, view) units
                results[model].update(hidden=r["hidden"], scaled=r["scaled"])
            else:
                results[model].update(missing=r["missing"], changed=r["changed"])
            shutil.rmtree(root / "corruptions" / "bench")
        summary = {"scenes": args.scenes, **info, "models": results,
                   "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                               "load_avg_1m_start": round(load_start, 2),
                               "load_avg_1m_end": round(os.getloadavg()[0], 2)}}
        print(json.dumps(summary, indent=2))
        if args.out:
            args.out.write_text(json.dumps(summary, indent=2) + "\n")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
