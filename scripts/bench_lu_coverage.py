"""Benchmark: which fraction of each head's missing rows the robust loss's γ mask keeps, for several γ.

For trained runs (RUN/checkpoint.pt of `simgrasp train` or scripts/bench_supervision.py) on a dataset
under a missing overlay, the rows of every head whose ground truth is hidden (`simgrasp.train.loss.
head_rows`, the rows L_u takes) are collected over the first --samples training samples (each labeled
seed cropped along its best observed view, as in training), and the fraction whose pseudo-label
confidence max p̂ (the student's softmax; the EMA teacher's for robust-teacher runs) exceeds each γ is
reported per head. The paper gives no γ; FixMatch's 0.95 is this package's default.

    PYTHONPATH=. .venv/bin/python scripts/bench_lu_coverage.py --dataset TRAIN --overlay missing-0.5 \
        --run RUN1 --run RUN2 --json out.json
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import json
from pathlib import Path

import torch

from simgrasp.data import DataConfig, GraspDataset, collate, label_view_index, seed_targets
from simgrasp.losses import EMATeacher
from simgrasp.model import build_model
from simgrasp.train import load_checkpoint, loss_record
from simgrasp.train.loss import HEADS, OUTPUT_OF, head_rows
from simgrasp.train.planner import _net_from_dict

GAMMAS = (0.5, 0.7, 0.8, 0.9, 0.95)


@torch.no_grad()
def coverage(run: Path, dataset: Path, overlay: str, samples: int) -> dict:
    doc = load_checkpoint(run / "checkpoint.pt")
    net = _net_from_dict(doc["net"])
    model = build_model(net, seed=0)
    model.load_state_dict(doc["model"])
    model.eval()
    rec = loss_record(run)
    teacher = None
    if rec.get("target") == "teacher" and doc.get("teacher") is not None:
        teacher = EMATeacher(model)
        teacher.load_state_dict(doc["teacher"])
    conf = doc["config"]
    ds = GraspDataset(dataset, net, DataConfig(num_points=net.num_points, score=conf["score"]), corruption=overlay)
    counts = {h: {"rows": 0, **{str(g): 0 for g in GAMMAS}} for h in HEADS}
    for i in range(min(samples, len(ds))):
        b = collate([ds[i]])
        out = model(b["points"], view_fn=lambda o, bb=b: label_view_index(bb, o, 0.5))
        t = seed_targets(b, out)
        src = out if teacher is None else teacher(b["points"], view_index=out["view_index"])
        for head, r in head_rows(out, t, conf.get("supervision", "graspnet")).items():
            unl = r.mask & (r.labels < 0)
            p = torch.softmax(r.logits(src[OUTPUT_OF[head]]).float(), -1).max(-1).values[unl]
            counts[head]["rows"] += int(unl.sum())
            for g in GAMMAS:
                counts[head][str(g)] += int((p > g).sum())
    return {"run": str(run), "loss": rec["loss"], "steps": int(doc["step"]), "samples": min(samples, len(ds)),
            "coverage": {h: {g: (c[g] / c["rows"] if c["rows"] else None)
                             for g in map(str, GAMMAS)} | {"rows": c["rows"]}
                         for h, c in counts.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", type=Path, required=True)
    ap.add_argument("--overlay", default="missing-0.5")
    ap.add_argument("--run", type=Path, action="append", required=True)
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    res = []
    for run in args.run:
        r = coverage(run, args.dataset, args.overlay, args.samples)
        res.append(r)
        for h, c in r["coverage"].items():
            if c["rows"]:
                print(f"{r['loss']:16s} {h:10s} rows {c['rows']:7d} " + " ".join(
                    f"γ{g}: {c[g]:.3f}" for g in map(str, GAMMAS)), flush=True)
    if args.json:
        args.json.write_text(json.dumps({"samples": args.samples, "results": res}, indent=1))


if __name__ == "__main__":
    main()
