"""CoACD settings for imports, chosen by measurement: time against the fidelity of the hulls.

For every input of a real-mesh corpus (scripts/make_import_corpus.py) that goes through CoACD (not
convex, not made of convex pieces), the repaired collision mesh is decomposed with each setting,
cold cache, each run in a child process bounded by `--limit` CPU seconds; times are CPU seconds of
that process (comparable under load). Fidelity:

* volume ratio = volume of the union of the hulls / volume of the mesh (1 is exact; CoACD's hulls
  enclose the mesh, so excess volume is space a gripper or another object cannot enter);
* trial agreement = the share of top-down trials (`--grasps` per object, `TrialConfig.fast()`, the
  object alone on the table) whose outcome equals the outcome with the finest setting's hulls.

    .venv/bin/python scripts/bench_coacd_settings.py --corpus /tmp/import_corpus --json bench_coacd.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import trimesh

SETTINGS = {  # name -> ImportConfig overrides
    "coacd-default": {"coacd_threshold": 0.05, "coacd_resolution": 2000, "coacd_mcts_iterations": 150,
                      "coacd_mcts_depth": 3},
    "chosen": {"coacd_threshold": 0.08, "coacd_resolution": 1000, "coacd_mcts_iterations": 60, "coacd_mcts_depth": 2},
    "coarse": {"coacd_threshold": 0.16, "coacd_resolution": 500, "coacd_mcts_iterations": 20, "coacd_mcts_depth": 2},
}


def coacd_inputs(corpus: Path, cfg) -> list[tuple[str, trimesh.Trimesh]]:
    """(name, repaired collision mesh) of every corpus input that would go through CoACD."""
    from simgrasp.assets.objects import is_convex
    from simgrasp.assets.prepare import prepare_source
    from simgrasp.assets.sources import discover
    from simgrasp.core.errors import MeshError

    out = []
    for src in discover([corpus]):
        if src.kind == "reject":
            continue
        try:
            prep = prepare_source(src, cfg, {})
        except MeshError:
            continue
        if prep.pieces is None and not is_convex(prep.collision):
            m = prep.collision.copy()
            m.apply_translation(-m.center_mass)
            out.append((src.path.stem, m))
    return out


def _trial_outcomes(mesh: trimesh.Trimesh, hulls: list[trimesh.Trimesh], n: int, seed: int) -> np.ndarray:
    """Outcomes of `n` top-down trials on the object alone (rest pose: as modelled, on the table)."""
    from simgrasp.assets.library import Library, write_manifest
    from simgrasp.assets.objects import write_object
    from simgrasp.core.grasp import GraspSet
    from simgrasp.physics.config import TrialConfig
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.trials import run_trials
    from simgrasp.scenes.spec import SceneObject, SceneSpec

    with tempfile.TemporaryDirectory() as tmp:
        rec = write_object(Path(tmp), "obj", "imported", "bench", {}, 0, mesh, 500.0, 0.8, pieces=hulls)
        write_manifest(Path(tmp), [rec])
        lib = Library.load(tmp)
        z = -float(trimesh.load(lib.path(rec.collision_mesh), process=False).bounds[0, 2])
        spec = SceneSpec(0, 0, "bench", "bench", lib.hash, (SceneObject("obj", (0.0, 0.0, z), (1.0, 0, 0, 0), 0.8,
                                                                        rec.mass_kg),), settled=True)
        rng = np.random.default_rng(seed)
        ext = np.asarray(rec.extents_m)
        yaw = rng.uniform(0, np.pi, n)
        x = np.tile([0.0, 0.0, -1.0], (n, 1))  # approach straight down
        y = np.c_[np.cos(yaw), np.sin(yaw), np.zeros(n)]  # closing direction
        R = np.stack([x, y, np.cross(x, y)], axis=2)  # columns: the grasp frame's axes in the world
        t = np.c_[rng.uniform(-0.25, 0.25, n) * ext[0], rng.uniform(-0.25, 0.25, n) * ext[1],
                  np.full(n, z + 0.25 * ext[2])]
        gs = GraspSet(score=np.ones(n), width=np.full(n, 0.095), height=np.full(n, 0.02), depth=np.full(n, 0.02),
                      rotation=R, translation=t, object_id=np.zeros(n, np.int64))
        res = run_trials(TrialModel(spec, lib, TrialConfig.fast()), gs)
        return np.asarray(res.outcome)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, required=True)
    ap.add_argument("--limit", type=float, default=120.0, help="seconds per CoACD run")
    ap.add_argument("--grasps", type=int, default=0, help="top-down trials per object (0: volume ratio only)")
    ap.add_argument("--max-meshes", type=int, default=8)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    from simgrasp.assets.decompose import DecompositionTimeout, convex_decomposition
    from simgrasp.assets.importer import ImportConfig

    base = ImportConfig(progress=False)
    meshes = coacd_inputs(args.corpus, base)[: args.max_meshes]
    rows, load0 = [], os.getloadavg()[0]
    for name, mesh in meshes:
        ref_outcomes = None
        for sname, over in SETTINGS.items():
            dcfg = replace(base, **over).decomposition
            stats: dict[str, float] = {}
            with tempfile.TemporaryDirectory() as cache:
                t0 = time.perf_counter()
                try:
                    hulls = convex_decomposition(mesh, dcfg, cache_dir=Path(cache), time_limit_s=args.limit,
                                                 stats=stats)
                except DecompositionTimeout as exc:
                    rows.append({"mesh": name, "setting": sname, "s": round(stats.get("coacd_child_cpu_s", 0), 1),
                                 "wall_s": round(time.perf_counter() - t0, 1), "outcome": str(exc)})
                    print(json.dumps(rows[-1]))
                    continue
                wall = time.perf_counter() - t0
            dt = stats.get("coacd_child_cpu_s", wall)  # CPU seconds of CoACD's process: load-independent
            union = trimesh.boolean.union(hulls, engine="manifold") if len(hulls) > 1 else hulls[0]
            row = {"mesh": name, "setting": sname, "s": round(dt, 2), "wall_s": round(wall, 1), "hulls": len(hulls),
                   "volume_ratio": round(float(union.volume / mesh.volume), 3)}
            if args.grasps:
                out = _trial_outcomes(mesh, hulls, args.grasps, seed=0)
                ref_outcomes = out if ref_outcomes is None else ref_outcomes
                row["trial_agreement"] = round(float(np.mean(out == ref_outcomes)), 3)
                row["trial_successes"] = int((out == 0).sum())
            rows.append(row)
            print(json.dumps(row))
    summary = {"command": f"scripts/bench_coacd_settings.py --corpus CORPUS --limit {args.limit:g} "
               f"--grasps {args.grasps} --max-meshes {args.max_meshes}",
               "load_average": [round(load0, 1), round(os.getloadavg()[0], 1)], "meshes": [n for n, _ in meshes]}
    for sname in SETTINGS:
        ok = [r for r in rows if r["setting"] == sname and "hulls" in r]
        summary[sname] = {"finished": f"{len(ok)}/{len(meshes)}",
                          "median_s": round(statistics.median(r["s"] for r in ok), 2) if ok else None,
                          "total_s": round(sum(r["s"] for r in rows if r["setting"] == sname), 1),
                          "median_volume_ratio": (round(statistics.median(r["volume_ratio"] for r in ok), 3)
                                                  if ok else None)}
    print(json.dumps(summary, indent=1))
    if args.json:
        args.json.write_text(json.dumps({"summary": summary, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
