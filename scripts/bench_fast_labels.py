"""fast() against the reference on label cells (what the label stage runs), with and without island sleep.

Per scene family (`--family`), `--scenes` settled scenes of scene seed `--seed` (split seen, the built-in
library), the analytic labels on the default grid, `--per-scene` valid cells drawn uniformly, each run as
a trial with the reference (`TrialConfig.reference()`), the former fast() (fast() + island sleep) and
fast(). Every trial either fast variant turns from a reference failure into a success is rerun on 9
replicas moved by 1 um with the reference and the former fast(): a stable reference failure fails on
every replica, a coin flip does not.

    .venv/bin/python scripts/bench_fast_labels.py --family pile --seed 2626 --scenes 3 --per-scene 150

Outcomes are deterministic (no timing is reported).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simgrasp.assets.library import Library
from simgrasp.candidates import label_scene_analytic
from simgrasp.core.rng import make_rng
from simgrasp.physics.config import TrialConfig
from simgrasp.physics.model import TrialModel
from simgrasp.physics.trials import run_trials


def _make_scenes():
    spec = importlib.util.spec_from_file_location("bench_one_rule", ROOT / "scripts" / "bench_one_rule.py")
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod.make_scenes


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--family", default="pile")
    ap.add_argument("--seed", type=int, default=2626)
    ap.add_argument("--scenes", type=int, default=3)
    ap.add_argument("--per-scene", type=int, default=150)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    lib = Library.load()
    scenes = _make_scenes()(args.family, lib, args.scenes, args.seed)
    rng = make_rng(args.seed, 9)
    configs = {"reference": TrialConfig.reference(),
               "former fast() (+ sleep)": dataclasses.replace(TrialConfig.fast(), sleep=True),
               "fast()": TrialConfig.fast()}
    report: dict = {"command": "scripts/bench_fast_labels.py " + " ".join(sys.argv[1:]), "scenes": []}
    for spec in scenes:
        al = label_scene_analytic(spec, lib)
        valid = np.flatnonzero(al.valid)
        pick = np.sort(rng.choice(valid, size=min(args.per_scene, len(valid)), replace=False))
        g = al.to_graspset("graspnet", mask=pick)
        res = {k: run_trials(TrialModel(spec, lib, c), g) for k, c in configs.items()}
        ref = res["reference"]
        row: dict = {"scene_id": int(spec.scene_id), "trials": len(g), "reference_successes": int(ref.success.sum()),
                     "flips": []}
        for name in ("former fast() (+ sleep)", "fast()"):
            other = res[name]
            row[name] = {"fail_to_success": np.flatnonzero(~ref.success & other.success).tolist(),
                         "success_to_fail": np.flatnonzero(ref.success & ~other.success).tolist()}
        for k in sorted(set(row["former fast() (+ sleep)"]["fail_to_success"]) | set(row["fast()"]["fail_to_success"])):
            reps = g[np.full(9, k)]
            reps = dataclasses.replace(reps, translation=reps.translation + np.random.default_rng(k).normal(
                scale=1e-6, size=reps.translation.shape))
            row["flips"].append({"row": int(k), "cell": int(pick[k]),
                                 "target_mass_kg": spec.objects[int(g.object_id[k])].mass_kg,
                                 "reference_replicas": run_trials(TrialModel(spec, lib, configs["reference"]),
                                                                  reps).reason_names,
                                 "former_fast_replicas": run_trials(
                                     TrialModel(spec, lib, configs["former fast() (+ sleep)"]), reps).reason_names})
        print(json.dumps(row), flush=True)
        report["scenes"].append(row)
        if args.out:
            args.out.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
