"""`simgrasp train`: train the GraspNet network on a labeled dataset (optionally through a corruption
overlay) with the baseline or a robust loss; resumable.

Only argument parsing lives here; the loop is `simgrasp.train.train`. torch is imported inside the
handler; OMP_WAIT_POLICY=PASSIVE and the thread count come from the package's one policy
(`simgrasp.train.compute`): on shared cores OpenMP's spinning workers ran the network 5-10x slower
(docs/benchmarks.md, "Network").
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

# `robust` is the measured default variant (simgrasp.losses.DEFAULT_ROBUST); the three variants by name.
LOSS_CHOICES = ("baseline", "robust", "robust-paper", "robust-hard", "robust-teacher", "fixmatch", "sce", "gce", "ls")


def _param(text: str) -> tuple[str, object]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--loss-param {text!r}: use NAME=VALUE, e.g. gamma=0.9 or target=hard")
    k, v = text.split("=", 1)
    try:
        val: object = json.loads(v)
    except json.JSONDecodeError:
        val = v
    return k.strip(), val


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the GraspNet network on a labeled dataset (resumable)",
                       description="Train GraspNet-1Billion's baseline network (pure PyTorch) on DATASET's labels, "
                       "or on the observed labels of a corruption overlay, with the baseline loss or a robust one. "
                       "Writes RUN/checkpoint.pt after every epoch, RUN/metrics.csv, RUN/summary.json.")
    p.add_argument("dataset", type=Path, help="labeled dataset directory (`simgrasp generate` / `simgrasp label`)")
    p.add_argument("--corruption", default=None, help="train on overlay DATASET/corruptions/NAME (default: clean)")
    p.add_argument("--loss", choices=LOSS_CHOICES, required=True,
                   help="baseline = cross entropy with missing labels masked; robust = the paper's L_m / L_n in "
                   "the measured default variant (robust-hard); robust-paper / robust-hard / robust-teacher by name")
    p.add_argument("--loss-param", action="append", type=_param, default=[], metavar="NAME=VALUE",
                   help="a parameter of the loss, repeatable (robust-*: gamma, xi, lambda1, lambda2, alpha1, alpha2; "
                   "with --loss robust also target=paper|hard|teacher)")
    p.add_argument("--noisy-delta", type=float, default=None,
                   help="robust loss: apply L_n with this delta to the angle/score/width heads (noisy labels)")
    p.add_argument("--config", choices=("cpu", "cpu-small", "graspnet"), default="cpu",
                   help="network configuration (default cpu; cpu-small: 2048 points, docs/benchmarks.md)")
    p.add_argument("--out", type=Path, required=True, help="run directory (created; with --resume continued)")
    p.add_argument("--epochs", type=int, default=None,
                   help="epochs (default 18, graspnet-baseline's; lr decay steps scale with it)")
    p.add_argument("--batch-size", type=int, default=2)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--score", choices=("hybrid", "physical", "analytic"), default=None,
                   help="score labels: hybrid (default: physical where verified, analytic elsewhere), physical "
                   "(verified cells only) or analytic")
    p.add_argument("--supervision", choices=("graspnet", "best-angle", "all-cells"), default=None,
                   help="cells the score/width/tolerance heads learn from (default graspnet: graspable best-angle "
                   "cells of object seeds, as graspnet-baseline)")
    p.add_argument("--assign-radius", type=float, default=0.01, help="label assignment radius, m (default 0.01)")
    p.add_argument("--no-augment", action="store_true", help="no flip / rotation augmentation")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads (default: $SIMGRASP_THREADS, else 1; simgrasp.train.compute)")
    p.add_argument("--loader-workers", type=int, default=None,
                   help="processes building the next batches beside the training step (default 1; 0: none)")
    p.add_argument("--point-subsets", type=int, default=0,
                   help="K >= 1: each sample cycles over K fixed point subsets, so its neighbour plan is cached "
                        "(default 0: a fresh subset every epoch)")
    p.add_argument("--resume", action="store_true", help="continue RUN from its last completed epoch")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_train)


def _train(args: argparse.Namespace) -> int:
    # Before torch is imported (it reads the variable once, at start-up); the package root sets it too.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from simgrasp.train import TrainConfig, train
    from simgrasp.train.compute import DEFAULT_LOADER_WORKERS, choose_threads

    optional = {k: v for k, v in (("score", args.score), ("supervision", args.supervision)) if v is not None}
    cfg = TrainConfig(net=args.config, loss=args.loss, loss_params=tuple(sorted(args.loss_param)),
                      noisy_delta=args.noisy_delta, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
                      corruption=args.corruption, augment=not args.no_augment,
                      assign_radius=args.assign_radius, threads=choose_threads(args.threads),
                      loader_workers=DEFAULT_LOADER_WORKERS if args.loader_workers is None else args.loader_workers,
                      point_subsets=args.point_subsets, **optional)
    if args.epochs is not None:
        cfg = cfg.scaled_to(args.epochs)
    summary = train(args.dataset, cfg, args.out, resume=args.resume, progress=not args.no_progress)
    last = summary["last"] or {}
    print(json.dumps({"run": summary["run"], "epochs": summary["epochs"], "steps": summary["steps"],
                      "loss": cfg.loss_record, "score": cfg.score, "supervision": cfg.supervision,
                      "supervised_score_rows": {k: v for k, v in last.items() if k.startswith("sup_")},
                      "final_loss": last.get("loss"), "objectness_acc": last.get("objectness_acc")}, indent=2))
    return 0
