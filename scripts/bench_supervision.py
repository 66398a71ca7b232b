"""Benchmark: what the network learns under each supervision, score source and robust-loss variant.

A small fixed training of the cpu network (`simgrasp.train.fit`, one thread, the demo's lr schedule)
on a generated dataset, then an evaluation on held-out generated scenes against their CLEAN hybrid
labels (physical where verified, analytic elsewhere). Studies (--study, repeatable):

* supervision: every-cell supervision (simgrasp's first supervision) vs graspnet-baseline's graspable best-angle
  cells ("graspnet") vs the same plus 0 scores at the predicted angle of non-graspable rows
  ("best-angle"), on clean labels;
* score: the score source the network trains on (analytic, physical, hybrid), clean labels;
* robust: baseline vs robust-paper / robust-hard / robust-teacher on overlay --overlay (default a
  `missing` kappa1 = 0.5 overlay, written if absent).

Measured per run (held-out scenes, each labeled object seed cropped along its best clean view):
`auc_all` the score head's AUC between positive and negative cells (every known (depth, angle) cell),
`auc_decoded` the AUC at the cells decoding reads (the predicted angle of each depth), `angle_acc` the
angle accuracy on graspable (seed, depth) targets, and `auc_physics` the AUC at physics-verified cells
(each seed with a verified cell cropped along that cell's view; positives = physical successes).
From training: the last epoch's metrics (supervised rows by source, L_u coverage per head, accuracy
against the clean labels on hidden rows).

    PYTHONPATH=. .venv/bin/python scripts/bench_supervision.py --train TRAIN --val VAL --study supervision \
        --epochs 3 --json out.json
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.stats import rankdata

from simgrasp.data import DataConfig, GraspDataset, collate, label_view_index, seed_targets
from simgrasp.data.grid import SOURCE_PHYSICS
from simgrasp.losses.spec import loss_from_name
from simgrasp.model.bins import decode_bins
from simgrasp.train import TrainConfig, fit

STUDIES: dict[str, list[dict[str, Any]]] = {
    "supervision": [{"supervision": s} for s in ("all-cells", "graspnet", "best-angle")],
    "score": [{"score": s} for s in ("analytic", "physical", "hybrid")],
    "robust": [{"loss": name, "corruption": "OVERLAY"}
               for name in ("baseline", "robust-paper", "robust-hard", "robust-teacher")],
    # xi above gamma: the smoothed hard pseudo-label's top probability (xi) no longer sits below the
    # gamma mask (xi 0.9 < gamma 0.95 pulls confident rows out of their own mask).
    "robust-xi": [{"loss": "robust-hard", "loss_params": {"xi": 0.99}, "corruption": "OVERLAY"}],
}


def auc(score: np.ndarray, positive: np.ndarray) -> float | None:
    """Mann-Whitney AUC (ties count one half); None without both classes."""
    pos, n = int(positive.sum()), len(positive)
    if pos == 0 or pos == n:
        return None
    r = rankdata(score)
    return float((r[positive].sum() - pos * (pos + 1) / 2) / (pos * (n - pos)))


@torch.no_grad()
def evaluate(model: torch.nn.Module, ds: GraspDataset) -> dict[str, Any]:
    """Score AUCs and angle accuracy on every sample of `ds` (see the module docstring)."""
    net = ds.net
    model.eval()
    acc: dict[str, list[np.ndarray]] = {k: [] for k in ("all_p", "all_y", "dec_p", "dec_y", "ang", "phys_p",
                                                          "phys_y")}
    for i in range(len(ds)):
        b = collate([ds[i]])
        out = model(b["points"], view_fn=lambda o, bb=b: label_view_index(bb, o, 1.0))
        t = seed_targets(b, out)
        lab = t["labeled_seed"][..., None, None]
        pred = decode_bins(out["score_logits"], net.score_bins)
        code = t["score_clean"]
        known = (code >= 0) & lab
        acc["all_p"].append(pred[known].numpy())
        acc["all_y"].append((code[known] > 0).numpy())
        pa = out["angle_logits"].argmax(-1)
        pd = pred.gather(-1, pa[..., None])[..., 0]
        cd = code.gather(-1, pa[..., None])[..., 0]
        kd = (cd >= 0) & t["labeled_seed"][..., None]
        acc["dec_p"].append(pd[kd].numpy())
        acc["dec_y"].append((cd[kd] > 0).numpy())
        ga = t["angle_clean"] >= 0
        acc["ang"].append((pa[ga] == t["angle_clean"][ga]).numpy())
        # Physics pass: crop each seed along a view of its grasp point that holds a verified cell.
        seed = out["seed_inds"].long()
        gp = torch.gather(b["point_gp"], 1, seed)
        verified = (b["source"] == SOURCE_PHYSICS).any(-1).any(-1)  # (B, P', V)
        has = verified[torch.arange(gp.shape[0])[:, None], gp.clamp_min(0)]  # (B, S, V)
        view = torch.where(has.any(-1) & (gp >= 0), has.float().argmax(-1), out["view_index"])
        out2 = model(b["points"], view_index=view)
        t2 = seed_targets(b, out2)
        sel = (t2["source"] == SOURCE_PHYSICS) & (t2["score_clean"] >= 0) & t2["labeled_seed"][..., None, None]
        acc["phys_p"].append(decode_bins(out2["score_logits"], net.score_bins)[sel].numpy())
        acc["phys_y"].append((t2["score_clean"][sel] > 0).numpy())
    cat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in acc.items()}
    return {"auc_all": auc(cat["all_p"], cat["all_y"].astype(bool)), "cells_all": len(cat["all_y"]),
            "positives_all": int(cat["all_y"].sum()),
            "auc_decoded": auc(cat["dec_p"], cat["dec_y"].astype(bool)), "cells_decoded": len(cat["dec_y"]),
            "angle_acc": float(cat["ang"].mean()) if len(cat["ang"]) else None, "angle_targets": len(cat["ang"]),
            "auc_physics": auc(cat["phys_p"], cat["phys_y"].astype(bool)), "cells_physics": len(cat["phys_y"]),
            "positives_physics": int(cat["phys_y"].sum())}


def run_one(train_ds: Path, val: GraspDataset, out: Path, spec: dict[str, Any], epochs: int, seed: int
            ) -> dict[str, Any]:
    base = {"net": "cpu", "threads": 1, "seed": seed, "loader_workers": 0}
    fields = {k: v for k, v in spec.items() if k not in ("loss", "loss_params", "corruption")}
    loss = loss_from_name(spec.get("loss", "baseline"), spec.get("loss_params"))
    cfg = TrainConfig(**{**base, **fields}, loss=loss).scaled_to(epochs, decay="late")
    t0 = time.perf_counter()
    s = fit(train_ds, cfg, out, progress=False, corruption=spec.get("corruption"))
    train_s = time.perf_counter() - t0
    ev = evaluate(s.model, val)
    last = dict(s.last or {})
    keep = {k: v for k, v in last.items() if k.startswith(("sup_", "lu_", "loss")) or k.endswith("acc")
            or "clean_acc" in k}
    return {"spec": spec, "loss_record": cfg.loss_record, "supervision": cfg.supervision, "score": cfg.score,
            "steps": s.steps, "train_s": round(train_s, 1), "eval": ev, "train_last_epoch": keep}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train", type=Path, required=True, help="labeled training dataset")
    ap.add_argument("--val", type=Path, required=True, help="labeled held-out dataset (evaluation)")
    ap.add_argument("--study", action="append", choices=sorted(STUDIES), required=True)
    ap.add_argument("--only", action="append", default=None, help="run only specs whose values include this")
    ap.add_argument("--epochs", type=int, default=3, help="epochs (the demo's 'late' lr schedule)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--overlay", default="missing-0.5", help="overlay of the robust study (missing kappa1 0.5)")
    ap.add_argument("--runs", type=Path, default=Path("/tmp/bench_supervision_runs"))
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    if "robust" in args.study and not (args.train / "corruptions" / args.overlay).is_dir():
        from simgrasp.stages.corrupt import CorruptConfig, CorruptInputs, corruption_model, run_corrupt

        run_corrupt(CorruptConfig(corruption_model("missing", kappa=0.5), seed=args.seed), CorruptInputs(args.train),
                    args.train / "corruptions" / args.overlay)
    from simgrasp.model import get_config

    val = GraspDataset(args.val, get_config("cpu"), DataConfig(num_points=get_config("cpu").num_points,
                                                             score="hybrid"))
    results = []
    for study in args.study:
        for spec in STUDIES[study]:
            spec = {k: (args.overlay if v == "OVERLAY" else v) for k, v in spec.items()}
            if args.only and not any(str(v) in args.only for v in spec.values()):
                continue
            tag = "_".join(f"{v}" for v in spec.values()).replace("(", "").replace(")", "").replace("'", "")
            tag = tag.replace(", ", "-").replace(",", "")
            out = args.runs / f"{study}_{tag}_s{args.seed}"
            if out.exists():
                import shutil

                shutil.rmtree(out)
            r = run_one(args.train, val, out, spec, args.epochs, args.seed)
            r["study"] = study
            results.append(r)
            e = r["eval"]
            print(f"{study:12s} {tag:28s} steps {r['steps']:4d} auc_all {e['auc_all']} auc_decoded "
                  f"{e['auc_decoded']} angle_acc {e['angle_acc']} auc_physics {e['auc_physics']} "
                  f"({r['train_s']} s)", flush=True)
            if args.json is not None:
                doc = {"host": platform.node(), "torch_threads": 1, "epochs": args.epochs, "seed": args.seed,
                       "train": str(args.train), "val": str(args.val), "results": results}
                args.json.write_text(json.dumps(doc, indent=1, default=str))


if __name__ == "__main__":
    main()
