"""Which analytic geometry predicts MuJoCo: the contact rule and exact primitives.

On settled piles (`scenes/<family>.toml`, seen objects), every object's candidates are labelled three
ways (`simgrasp.candidates.label_scene_analytic`):

* `crossing`    - a finger's ray may cross the grasp centre (simgrasp's rule), exact primitives;
* `graspnetapi` - each finger searches only its own half of the grasp line (graspnetAPI's rule), exact
  primitives;
* `mesh`        - the crossing rule on the tessellated collision mesh (analytic version 1's geometry).

Study "rule": the *one-sided* candidates (valid under `crossing`, no contact under `graspnetapi`: the
object lies wholly on one side of the grasp centre) and, as a control, two-sided valid candidates
(the same contacts under both rules). A sample of each is executed in MuJoCo at the target's own
friction (`TrialConfig.reference()` by default); each rule predicts success iff it finds force
closure at that friction, and the script reports how often each rule's prediction is right.

Study "primitives": valid candidates on primitive objects (sphere, ellipsoid, cylinder, capsule, box)
whose force-closure score differs between `mesh` and `crossing` (exact), per primitive type, and a
sample of those executed in MuJoCo (which simulates the exact primitive), scored the same way.

    .venv/bin/python scripts/bench_label_geometry.py --scenes 8 --per-group 150 --json /tmp/geometry.json

Trials are deterministic: the figures do not depend on machine load (only the timings do).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simgrasp.assets.library import Library
from simgrasp.candidates import CandidateConfig, label_scene_analytic


def make_piles(library: Library, family: str, count: int, n_objects: int, seed: int) -> list:
    """Settled scenes of the family's config (seen split, `n_objects` objects each)."""
    from simgrasp.core.rng import derive_seed
    from simgrasp.scenes.config import load_scene_config
    from simgrasp.scenes.settle import make_scene

    cfg = dataclasses.replace(load_scene_config(ROOT / "scenes" / f"{family}.toml"), split="seen",
                              n_objects=(n_objects, n_objects))
    out = []
    for i in range(count):
        res = make_scene(cfg, library, i, derive_seed(seed, i))
        if res.spec is not None:
            out.append(res.spec)
    return out


def run(spec, library, lab, rows, trial_cfg) -> np.ndarray:
    """Success (bool) of trials of label rows `rows` at each target's friction in the scene."""
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.results import SUCCESS
    from simgrasp.physics.trials import run_trials

    if not len(rows):
        return np.zeros(0, dtype=bool)
    g = lab.to_graspset("graspnet", mask=rows)
    res = run_trials(TrialModel(spec, library, trial_cfg), g, g.object_id)
    return res.outcome == SUCCESS


def predicts(fc: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """A rule's prediction of success at friction mu: force closure at or below it."""
    return np.isfinite(fc) & (fc <= mu + 1e-9)


def _accuracy(pred: np.ndarray, ok: np.ndarray) -> dict:
    n = len(ok)
    return {"n": n, "accuracy": float(np.mean(pred == ok)) if n else None,
            "predicted_success": int(pred.sum()), "success_when_predicted": int((pred & ok).sum()),
            "success_when_not_predicted": int((~pred & ok).sum())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--family", default="pile")
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--objects", type=int, default=5)
    ap.add_argument("--per-group", type=int, default=150, help="executed candidates per group (all scenes)")
    ap.add_argument("--trial", default="reference", choices=["reference", "fast"])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    from simgrasp.physics.config import TrialConfig

    t0 = time.perf_counter()
    lib = Library.load(None)
    trial_cfg = dataclasses.replace(getattr(TrialConfig, args.trial)(), threads=args.threads)
    base = CandidateConfig()
    configs = {"crossing": base.replace(contact_rule="crossing"),
               "graspnetapi": base.replace(contact_rule="graspnetapi"),
               "mesh": base.replace(contact_rule="crossing", exact_primitives=False)}
    specs = make_piles(lib, args.family, args.scenes, args.objects, args.seed)
    rng = np.random.default_rng(args.seed)
    k = max(1, args.per_group // max(1, len(specs)))
    counts = {"valid_crossing": 0, "one_sided": 0, "two_sided": 0}
    prim = {}
    groups = {"one_sided": [], "two_sided": [], "primitive_changed": []}
    for spec in specs:
        labs = {n: label_scene_analytic(spec, lib, c) for n, c in configs.items()}
        cr, fi, me = labs["crossing"], labs["graspnetapi"], labs["mesh"]
        mu = np.array([spec.objects[i].friction for i in cr.object_id], dtype=np.float64)
        one = cr.valid & ~np.isfinite(fi.contact_width) & ~fi.too_wide
        two = cr.valid & fi.valid
        counts["valid_crossing"] += int(cr.valid.sum())
        counts["one_sided"] += int(one.sum())
        counts["two_sided"] += int(two.sum())
        kinds = np.array([(lib.get(o.name).primitive or {}).get("type", "") for o in spec.objects])[cr.object_id]
        both = cr.valid & me.valid & (kinds != "")
        f_ex, f_me = cr.fc_score.astype(float), me.fc_score.astype(float)
        diff = both & ~((np.isnan(f_ex) & np.isnan(f_me)) | (f_ex == f_me))
        for kind in np.unique(kinds[both]):
            m = both & (kinds == kind)
            e = prim.setdefault(str(kind), {"valid": 0, "differ": 0, "mesh_worse": 0, "mesh_better": 0})
            a, b = np.nan_to_num(f_ex[m], nan=9.0), np.nan_to_num(f_me[m], nan=9.0)
            e["valid"] += int(m.sum())
            e["differ"] += int((a != b).sum())
            e["mesh_worse"] += int((b > a).sum())
            e["mesh_better"] += int((b < a).sum())
        for name, mask in (("one_sided", one), ("two_sided", two), ("primitive_changed", diff)):
            rows = np.flatnonzero(mask)
            rows = np.sort(rng.choice(rows, min(k, len(rows)), replace=False)) if len(rows) else rows
            if not len(rows):
                continue
            ok = run(spec, lib, cr, rows, trial_cfg)
            groups[name].append({"ok": ok, "mu": mu[rows], "crossing": cr.fc_score[rows].astype(float),
                                 "graspnetapi": fi.fc_score[rows].astype(float),
                                 "mesh": me.fc_score[rows].astype(float)})
        print(f"[bench] scene {spec.scene_id}: one-sided {int(one.sum())} of {int(cr.valid.sum())} valid; "
              f"primitive fc differs on {int(diff.sum())} of {int(both.sum())}", file=sys.stderr, flush=True)

    out = {"family": args.family, "scenes": len(specs), "objects": args.objects, "trial": args.trial,
           "counts": counts, "one_sided_share": counts["one_sided"] / max(1, counts["valid_crossing"]),
           "primitive_fc_change": prim}
    for name, parts in groups.items():
        if not parts:
            continue
        cat = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
        ok = cat["ok"]
        entry = {"executed": len(ok), "success_rate": float(ok.mean())}
        # Which labels predict the trial: the two rules, or (primitives) the mesh against the exact shape.
        preds = ({"crossing": cat["crossing"], "graspnetapi": cat["graspnetapi"]} if name != "primitive_changed"
                 else {"mesh": cat["mesh"], "exact": cat["crossing"]})
        for r, fc in preds.items():
            entry[r] = _accuracy(predicts(fc, cat["mu"]), ok)
        out[name] = entry
    out["wall_s"] = time.perf_counter() - t0
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
