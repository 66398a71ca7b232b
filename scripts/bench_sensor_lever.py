"""The sensor lever (`TrialConfig.sensors_at_segment_ends`): contact sensors off inside the rollouts and
evaluated once per segment, at its last step (the only step the engine reads).

Per scene family (pile, packed, bin; library mesh objects, split seen, scene seeds `--seed`), on the
candidate grasps of `scripts/bench_trials.py` (5 per object), the reference and fast() are each run with
the lever off and on, alternately `--repeats` times, on one thread: the script requires bit-identical
results (`TrialResults.equals`) and reports the CPU seconds of `run_trials` (this process, so load on
other cores does not count) and the speed-up of the lever per configuration, also per protocol segment
(approach, close, lift, shake + hold: the rollout calls' CPU time).

    .venv/bin/python scripts/bench_sensor_lever.py --scenes 4 --repeats 2 --out /tmp/sensor_lever.json
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simgrasp.assets.library import Library
from simgrasp.core.rng import make_rng
from simgrasp.physics.config import TrialConfig
from simgrasp.physics.model import TrialModel


def _bench_trials():
    spec = importlib.util.spec_from_file_location("bench_trials", ROOT / "scripts" / "bench_trials.py")
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--families", nargs="+", default=["pile", "packed", "bin"])
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--grasps", type=int, default=5, help="candidate grasps per object")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--seed", type=int, default=2626)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    bt = _bench_trials()
    lib = bt.mesh_library(Library.load())
    report: dict = {"command": "scripts/bench_sensor_lever.py " + " ".join(sys.argv[1:]),
                    "machine": f"{os.cpu_count()} CPU cores", "load_average_at_start": list(os.getloadavg()),
                    "families": {}}
    for fam in args.families:
        scenes = bt.make_scenes(ROOT / "scenes" / f"{fam}.toml", lib, args.scenes, 0, args.grasps, None, args.seed,
                                "seen")
        rng = make_rng(args.seed, 1)
        grasps = [bt.sample_grasps(sc, lib, args.grasps, rng) for sc in scenes]
        row: dict = {"scenes": len(scenes), "trials": int(sum(len(g) for g in grasps))}
        for name, base in (("reference", TrialConfig.reference()),
                           ("fast", dataclasses.replace(TrialConfig.fast(), sensors_at_segment_ends=False))):
            base = dataclasses.replace(base, threads=1)
            cfgs = {"off": base, "on": dataclasses.replace(base, sensors_at_segment_ends=True)}
            models = {k: [TrialModel(sc, lib, c) for sc in scenes] for k, c in cfgs.items()}
            cpu = {"off": [], "on": []}
            seg: dict = {"off": {}, "on": {}}
            results = {}
            for _ in range(args.repeats):
                for k in ("off", "on"):
                    with bt.segment_clock(cfgs[k]) as clock:
                        res, _wall, c = bt.run_config(models[k], grasps)
                    cpu[k].append(c)
                    for s, v in clock.items():
                        seg[k][s] = min(seg[k].get(s, np.inf), v["cpu_s"])
                    if k in results and not results[k].equals(res):
                        raise SystemExit(f"[{fam}] {name} {k}: a rerun differs (determinism broken)")
                    results[k] = res
            if not results["off"].equals(results["on"]):
                raise SystemExit(f"[{fam}] {name}: the sensor lever changed results")
            best = {k: min(v) for k, v in cpu.items()}
            row[name] = {"cpu_s_off": best["off"], "cpu_s_on": best["on"], "speedup": best["off"] / best["on"],
                         "bit_identical": True,
                         "segments_speedup": {s: seg["off"][s] / seg["on"][s] for s in seg["off"] if s in seg["on"]}}
            print(f"[{fam}] {name}: {row['trials']} trials, CPU {best['off']:.2f} s -> {best['on']:.2f} s "
                  f"({best['off'] / best['on']:.3f}x), segments {row[name]['segments_speedup']}", flush=True)
        report["families"][fam] = row
        if args.out:
            args.out.write_text(json.dumps(report, indent=1))
    report["load_average_at_end"] = list(os.getloadavg())
    if args.out:
        args.out.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    t0 = time.perf_counter()
    rc = main()
    print(f"{time.perf_counter() - t0:.0f} s")
    raise SystemExit(rc)
