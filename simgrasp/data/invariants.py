"""The target-level invariants of a corruption overlay, checked on what the network receives.

Owns `target_invariants`: for every (scene, view) sample of a dataset under an overlay (`GraspDataset`,
the same code path training uses) it compares each head's observed targets with its clean targets:

* objectness comes from the cloud's segmentation and never reads an overlay (counted, always equal);
* view (per grasp point and template view), angle, cell, score, width and tolerance (per grasp point,
  template view and depth: the best-angle targets) and the every-cell score / width / tolerance grids.

A target is *identical* (observed = clean), *missing* (observed MISSING, clean known) or *changed*
(observed known and different from clean, or known where clean is not). docs/design.md §7's invariants:
under `missing` every head has 0 changed targets; under `noisy` only the angle and width targets may
change (score, view, cell, tolerance and objectness targets bit-identical), and the changed fractions of
rotation and width targets are reported. It also checks that the clean targets under the overlay are
the targets of the same sample without any overlay.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.data.config import DataConfig
from simgrasp.data.dataset import GraspDataset
from simgrasp.data.grid import MISSING
from simgrasp.model.config import NetConfig, get_config

TARGET_HEADS = {  # head -> sample key stem (observed: "<stem>_obs", clean: "<stem>_clean")
    "view": "view", "angle": "best_angle", "cell": "best_cell", "score": "best_score", "width": "best_width",
    "tol": "best_tol", "score_cells": "score", "width_cells": "width", "tol_cells": "tol",
}
NOISY_HEADS = ("angle", "width", "width_cells")  # the targets the paper's noisy protocol may change


def compare(obs: np.ndarray, clean: np.ndarray) -> dict[str, int]:
    """Counts of one target array: n (clean known), identical, missing (hidden), changed."""
    known = clean >= 0
    same = obs == clean
    hidden = (obs == MISSING) & known
    changed = ~same & ~hidden & ((obs >= 0) | known)
    return {"n": int(known.sum()), "identical": int((same & known).sum()), "missing": int(hidden.sum()),
            "changed": int(changed.sum())}


def target_invariants(dataset: str | Path, corruption: str, score: str = "hybrid", net: str | NetConfig = "cpu",
                      scene_ids: list[int] | None = None, views: list[int] | None = None) -> dict[str, Any]:
    """Per-head observed-vs-clean counts over every sample (see the module docstring) and the verdicts.

    Returns {"samples", "score", "heads": {head: counts}, "objectness": n, "clean_matches_unoverlaid",
    "missing_ok" (0 changed targets, every head), "noisy_ok" (only angle / width targets changed),
    "rotation_changed", "width_changed" (fractions of the clean angle / width targets)}.
    """
    cfg = net if isinstance(net, NetConfig) else get_config(net)
    data = DataConfig(num_points=cfg.num_points, score=score)
    ds = GraspDataset(dataset, cfg, data, corruption=corruption, scene_ids=scene_ids, views=views)
    plain = GraspDataset(ds.scenes, cfg, data, corruption=None, scene_ids=scene_ids, views=views)
    heads: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    objectness = 0
    clean_ok = True
    for i in range(len(ds)):
        s, p = ds[i], plain[i]
        objectness += int(s["objectness"].numel())
        for head, stem in TARGET_HEADS.items():
            o, c = s[f"{stem}_obs"].numpy(), s[f"{stem}_clean"].numpy()
            for k, v in compare(o, c).items():
                heads[head][k] += v
            clean_ok &= bool(np.array_equal(c, p[f"{stem}_obs"].numpy()))
    heads = {h: dict(v) for h, v in heads.items()}
    changed = {h: v["changed"] for h, v in heads.items()}
    out = {"dataset": str(dataset), "corruption": corruption, "score": score, "samples": len(ds), "heads": heads,
           "objectness": objectness, "clean_matches_unoverlaid": clean_ok,
           "missing_ok": clean_ok and not any(changed.values()),
           "noisy_ok": clean_ok and not any(v for h, v in changed.items() if h not in NOISY_HEADS)
           and all(heads[h]["missing"] == 0 for h in heads)}
    for h, name in (("angle", "rotation_changed"), ("width", "width_changed")):
        out[name] = round(heads[h]["changed"] / heads[h]["n"], 10) if heads[h]["n"] else None
    return out


def format_target_invariants(inv: dict[str, Any], model: str) -> list[str]:
    """The target-level lines of `simgrasp stats --corruption NAME`."""
    h = inv["heads"]
    parts = ", ".join(f"{k} {v['changed']}/{v['n']} changed {v['missing']} missing" for k, v in h.items())
    lines = [(f"  targets ({inv['samples']} network samples, {inv['score']} scores): {parts}; "
              f"objectness {inv['objectness']} (read from the cloud, no overlay input)")]
    clean = "ok" if inv["clean_matches_unoverlaid"] else "FAILED"
    lines.append(f"  invariant clean targets under the overlay = targets without it: {clean}")
    if model == "noisy":
        same = sum(v["changed"] for k, v in h.items() if k not in NOISY_HEADS)
        lines.append(f"  invariant score, view, cell, tolerance and objectness targets bit-identical to clean: "
                     f"{same} differ: {'ok' if inv['noisy_ok'] else 'FAILED'}")
        rot, wid = inv["rotation_changed"], inv["width_changed"]
        lines.append(f"  noisy rotation targets changed {h['angle']['changed']}/{h['angle']['n']} = "
                     f"{rot if rot is not None else float('nan'):.4f}, width targets changed "
                     f"{h['width']['changed']}/{h['width']['n']} = {wid if wid is not None else float('nan'):.4f}")
    else:
        total = sum(v["changed"] for v in h.values())
        lines.append(f"  invariant every target identical to clean or missing: {total} changed targets: "
                     f"{'ok' if inv['missing_ok'] else 'FAILED'}")
    return lines
