"""Validation of a trained run on held-out labelled scenes: clean-label metrics and the robust gate's table.

Owns `validate_run(run, dataset, scene_ids, ...)`, what the choices of an experiment are read from (the
test sets choose nothing):

* clean-label metrics, less noisy than AP because they score every (object seed, depth) row rather
  than the top grasps: `score_auc`, the ROC AUC of the network's graspable probability (score bins > 0
  at its predicted angle) against the clean label (graspable: clean best score > 0), and `angle_acc`,
  the share of clean-graspable rows whose predicted angle class is the clean best angle;
  `objectness_acc` on every seed. Views are the network's own (no label guides the crop).
* with `corruption` (an overlay of the dataset) the gate table: per head of `LU_HEADS` and γ, on the
  hidden rows L_u takes (`head_rows`), the coverage (confident / hidden rows) and the pseudo-labels'
  accuracy against the hidden truth (`gate_counts`), which simgrasp knows and the paper could not.

The run's own data settings (score source, far seeds, supervision) are used; BatchNorm is in eval mode.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from simgrasp.core.errors import InputError
from simgrasp.data import DataConfig, GraspDataset, collate, seed_targets
from simgrasp.model import build_model
from simgrasp.train.checkpoint import load_checkpoint
from simgrasp.train.loss import DIAG_GAMMAS, LU_HEADS, OUTPUT_OF, gate_counts, head_rows
from simgrasp.train.planner import _net_from_dict

GATE_GAMMAS = (0.3, *DIAG_GAMMAS)


def roc_auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """ROC AUC by the rank statistic (Mann-Whitney U, ties counted half); NaN without both classes."""
    scores = np.asarray(scores, dtype=float)
    positive = np.asarray(positive, dtype=bool)
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    order = np.argsort(scores, kind="mergesort")
    ranks = np.empty(len(scores), dtype=float)
    s = scores[order]
    i = 0
    while i < len(s):  # average ranks over ties
        j = i
        while j + 1 < len(s) and s[j + 1] == s[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    u = ranks[positive].sum() - n_pos * (n_pos + 1) / 2.0
    return float(u / (n_pos * n_neg))


@torch.no_grad()
def validate_run(run: str | Path, dataset: str | Path, scene_ids: Sequence[int], views: Sequence[int] | None = None,
                 corruption: str | None = None, gammas: Sequence[float] = GATE_GAMMAS,
                 batch_size: int = 2) -> dict[str, Any]:
    """Clean-label validation metrics of RUN/checkpoint.pt on `scene_ids` of `dataset` and, with
    `corruption`, the gate table (see the module docstring)."""
    run = Path(run)
    if not scene_ids:
        raise InputError("validate_run: give the held-out scene ids (the scenes the run did not train on)")
    doc = load_checkpoint(run / "checkpoint.pt")
    conf = doc["config"]
    trained_on = conf.get("scene_ids")
    if trained_on is not None and set(trained_on) & set(scene_ids):
        raise InputError(f"validate_run: scenes {sorted(set(trained_on) & set(scene_ids))[:5]} are training scenes "
                         f"of {run}; validate on held-out scenes")
    net = _net_from_dict(doc["net"])
    model = build_model(net, seed=0)
    model.load_state_dict(doc["model"])
    model.eval()
    data = conf.get("data", {})
    far = data.get("far_seeds", conf.get("far_seeds", "missing"))
    dcfg = DataConfig(num_points=net.num_points, score=data.get("score", conf.get("score")), far_seeds=far,
                      assign_radius=data.get("assign_radius", 0.01))
    ds = GraspDataset(dataset, net, dcfg, corruption=corruption, scene_ids=list(scene_ids),
                      views=None if views is None else list(views))
    supervision = conf.get("supervision", "best-angle")
    probs, pos, ang_hit, ang_n, obj_hit, obj_n = [], [], 0, 0, 0, 0
    keys = ("rows", "confident", "judged", "correct", "judged_pos", "correct_pos")
    gate = {h: {f"{g:g}": dict.fromkeys(keys, 0) for g in gammas} for h in LU_HEADS}
    for i in range(0, len(ds), batch_size):
        batch = collate([ds[j] for j in range(i, min(i + batch_size, len(ds)))])
        out = model(batch["points"])
        t = seed_targets(batch, out, far)
        pred_angle = out["angle_logits"].argmax(-1)  # (B, S, D)
        at = pred_angle[..., None, None].expand(*pred_angle.shape, 1, out["score_logits"].shape[-1])
        p_grasp = 1.0 - torch.softmax(out["score_logits"].gather(3, at)[:, :, :, 0].float(), -1)[..., 0]
        clean_best = t["bscore_clean"]
        known = clean_best >= 0
        probs.append(p_grasp[known].numpy())
        pos.append((clean_best[known] > 0).numpy())
        graspable = t["angle_clean"] >= 0
        ang_hit += int(((pred_angle == t["angle_clean"]) & graspable).sum())
        ang_n += int(graspable.sum())
        obj = out["objectness_logits"].argmax(-1)
        obj_hit += int((obj == t["objectness"]).sum())
        obj_n += int(t["objectness"].numel())
        if corruption is not None:
            for head, r in head_rows(out, t, supervision).items():
                if head not in LU_HEADS:
                    continue
                logits = r.logits(out[OUTPUT_OF[head]]).float()
                unl = r.mask & (r.labels < 0)
                for g in gammas:
                    c = gate_counts(logits, r.truth, unl, g, "hard")
                    acc = gate[head][f"{g:g}"]
                    for k in acc:
                        acc[k] += c[k]
    p, y = np.concatenate(probs), np.concatenate(pos)
    res: dict[str, Any] = {"run": str(run), "scenes": list(scene_ids), "samples": len(ds), "rows": len(p),
                           "score_auc": roc_auc(p, y), "positive_share": float(y.mean()) if len(y) else float("nan"),
                           "angle_acc": ang_hit / ang_n if ang_n else float("nan"), "angle_rows": ang_n,
                           "objectness_acc": obj_hit / obj_n if obj_n else float("nan"), "steps": int(doc["step"])}
    if corruption is not None:
        res["corruption"] = corruption
        res["gate"] = {h: {g: {**c, "coverage": c["confident"] / c["rows"] if c["rows"] else float("nan"),
                               "accuracy": c["correct"] / c["judged"] if c["judged"] else float("nan"),
                               "accuracy_pos": c["correct_pos"] / c["judged_pos"] if c["judged_pos"] else float("nan")}
                           for g, c in per.items()} for h, per in gate.items()}
    return res
