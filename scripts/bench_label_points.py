"""Label points per object: what a denser grid costs (analytic label time, label bytes) and what it buys
(how far an observed surface point, i.e. a network seed, lies from its nearest label point).

graspnet-baseline's `process_grasp_labels` gives every seed the labels of its nearest label point; a seed
far from every label point gets a label that is not its own. For each `--points` value, on the same settled
scenes of DATASET, cold candidate caches:

* analytic labels of every object of the scene (`label_scene_analytic`, one process), seconds a scene and
  CPU seconds;
* the label arrays' size (candidates x GraspNet's bytes a cell: offsets 12 + score 4 + tolerance 4 +
  collision 1);
* per view, for every object point of the observed cloud: distance to the nearest label point of the
  same object (median, 90th percentile, share within 5 mm);
* positives: cells valid and force-closed at mu <= 0.8, per object.

    .venv/bin/python scripts/bench_label_points.py DATASET --scenes 2 --views 4 --points 64,128,256,512
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simgrasp.assets.library import Library
from simgrasp.candidates import CandidateConfig, label_scene_analytic
from simgrasp.io.dataset import SceneDataset
from simgrasp.scenes.spec import SceneSpec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--views", type=int, default=4, help="views a scene whose clouds are measured")
    ap.add_argument("--points", default="64,128,256,512")
    ap.add_argument("--grid", choices=("default", "graspnet"), default="default")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    dset = SceneDataset(a.dataset)
    lib = Library.load(dset.meta.get("library_root"))
    sids = dset.scene_ids[: a.scenes]
    rows = []
    for n in [int(x) for x in a.points.split(",")]:
        with tempfile.TemporaryDirectory() as cache:
            make = CandidateConfig.graspnet if a.grid == "graspnet" else CandidateConfig
            cand = make(n_points=n, cache_dir=cache)
            wall, cpu, cells, dists, pos = [], [], 0, [], []
            for sid in sids:
                spec = SceneSpec.from_json(dset.scene_json(sid))
                t0, c0 = time.perf_counter(), time.process_time()
                al = label_scene_analytic(spec, lib, cand)
                wall.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
                cells += len(al.object_id)
                good = ~al.collides_path & ~al.empty & ~al.too_wide & (al.fc_score <= 0.8)
                pos += [int(good[al.object_id == i].sum()) for i in range(len(spec.objects))]
                views = dset.views(sid)
                for v in np.linspace(0, len(views["T_world_camera"]) - 1, a.views).round().astype(int):
                    pts, ids = dset.cloud(sid, int(v))
                    for i in range(len(spec.objects)):
                        obs = pts[ids == i]
                        sel = al.object_id == i
                        lab = np.unique(al.translation[sel], axis=0)
                        if len(obs) == 0 or len(lab) == 0:
                            continue
                        from scipy.spatial import cKDTree

                        d, _ = cKDTree(lab).query(obs)
                        dists.append(d)
            d = np.concatenate(dists)
            rows.append({"points": n, "scene_s": float(np.mean(wall)), "scene_cpu_s": float(np.mean(cpu)),
                         "cells_per_scene": cells / len(sids), "label_MB_per_scene": cells * 21 / len(sids) / 1e6,
                         "seed_dist_median_mm": 1e3 * float(np.median(d)),
                         "seed_dist_p90_mm": 1e3 * float(np.percentile(d, 90)),
                         "within_5mm": float((d <= 0.005).mean()), "positives_per_object": float(np.mean(pos))})
            print(json.dumps(rows[-1]), flush=True)
    doc = {"dataset": str(a.dataset), "scenes": sids, "grid": a.grid, "machine": platform.platform(),
           "cpu": platform.processor(), "rows": rows}
    if a.out:
        a.out.write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
