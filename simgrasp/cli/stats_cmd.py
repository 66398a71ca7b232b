"""`simgrasp stats DATASET [--corruption NAME]`: what a labelled dataset (and an overlay of it) holds.

* per split and object: label counts, success rates, analytic-vs-physics agreement per mu
  (`simgrasp.labels.quality`);
* per score source (analytic, physical, hybrid): known and positive cells, where the positives come
  from (physics trial or analytic force closure) and the graspable targets (`simgrasp.corrupt.unit_stats`);
* with --corruption NAME: the overlay's invariants on the ground truth (`simgrasp.corrupt.corruption_stats`)
  and, for unit overlays, on the targets the network receives (`simgrasp.data.invariants`).

Only argument parsing and printing live here; nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("stats", help="label counts, success rates, score sources and corruption invariants",
                       description="Figures of a labelled dataset; with --corruption NAME also the overlay's "
                       "invariants (hidden fraction, positive rates, changed targets).")
    s.add_argument("dataset", type=Path)
    s.add_argument("--json", type=Path, default=None, metavar="PATH",
                   help="also write every figure as JSON to PATH ('-': print JSON instead of the tables)")
    s.add_argument("--corruption", default=None, help="also report corruption overlay NAME")
    s.add_argument("--score", choices=("hybrid", "physical", "analytic"), default=None,
                   help="score source of the target-level check (default: training's default, hybrid)")
    s.add_argument("--views", type=int, nargs="+", default=None,
                   help="camera views whose samples the target-level check reads (default: every view)")
    s.add_argument("--no-targets", action="store_true", help="skip the target-level check (it reads every sample)")
    s.set_defaults(func=_stats)


def _source_table(counts: dict) -> str:
    from simgrasp.labels.quality import format_table

    rows = [{"source": k, **v} for k, v in counts.items()]
    return format_table(rows, ["source", "cells", "known", "unknown", "positive", "positive_physics",
                               "positive_analytic", "graspable_targets", "determined_targets"])


def _stats(args: argparse.Namespace) -> int:
    from simgrasp.corrupt.unit_stats import add_unit_counts, score_source_counts
    from simgrasp.io.atomic import atomic_write_json
    from simgrasp.io.labels import labeled_scene_ids, load_scene_labels
    from simgrasp.labels.quality import dataset_quality, format_table

    if args.corruption is not None:  # a missing overlay is named before any figure is computed
        from simgrasp.io.overlays import read_overlay_meta

        read_overlay_meta(args.dataset, args.corruption)
    quiet = args.json is not None and str(args.json) == "-"
    out = (lambda *a: None) if quiet else print
    q = dataset_quality(args.dataset)
    counts = ["candidates", "collision_free", "valid", "force_closed", "verified", "invalid", "success", "fail",
              "success_rate", "success_rate_weighted"]
    out(f"{args.dataset}: {q['scenes']} labeled scenes\n")
    out("per split and object (success rate over verified trials; weighted: reweighted to all valid candidates)")
    out(format_table(q["objects"], ["split", "object"] + counts))
    out("\nper split")
    out(format_table(q["splits"], ["split"] + counts))
    out("\nanalytic vs physical labels: force closure at mu (fc) against physical success at mu, verified trials")
    out(format_table(q["agreement"], ["split", "mu", "n", "fc_success", "fc_fail", "nofc_success", "nofc_fail",
                                      "agreement", "precision", "recall", "success_given_no_fc"]))
    sources: dict = {}
    for sid in labeled_scene_ids(args.dataset):
        add_unit_counts(sources, score_source_counts(load_scene_labels(args.dataset, sid)))
    q["score_sources"] = sources
    out("\nscore sources over every cell of the candidate grid (positive: 1.1 - mu > 0; physical knows verified "
        "cells and certain failures only; hybrid: physical where verified, analytic elsewhere)")
    out(_source_table(sources))
    if args.corruption is not None:
        q["corruption"] = _corruption(args, out)
    if args.json is not None:
        if quiet:
            json.dump(q, sys.stdout, indent=1, default=str)
            sys.stdout.write("\n")
        else:
            atomic_write_json(args.json, q)
    return 0


def _corruption(args: argparse.Namespace, out) -> dict:
    from simgrasp.corrupt import corruption_stats, format_corruption_stats

    cq = corruption_stats(args.dataset, args.corruption)
    out(f"\ncorruption overlay {args.corruption!r}")
    out(format_corruption_stats(cq))
    if cq["unit"] == "point-view" and not args.no_targets:
        import os

        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch is imported
        from simgrasp.data.invariants import format_target_invariants, target_invariants
        from simgrasp.io.overlays import DEFAULT_SCORE_SOURCE

        inv = target_invariants(args.dataset, args.corruption, score=args.score or DEFAULT_SCORE_SOURCE,
                                views=args.views)
        cq["targets"] = inv
        for line in format_target_invariants(inv, cq["model"]):
            out(line)
    return cq
