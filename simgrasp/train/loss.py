"""GraspNet's training loss on simgrasp labels, with any registered classification loss, and its metrics.

Owns `graspnet_loss`: L = L_obj + L_view + w·(L_score + L_angle + L_width + L_tol) (w = 0.2, GraspNet),
each term the selected `simgrasp.losses.LOSSES` entry on that head's rows (`head_rows`; see
`simgrasp.data.assign` for the targets and what -1 / -2 mean), and `EpochMetrics`, the per-epoch
accumulator of loss components, accuracies (also against the CLEAN labels on the rows the overlay hid
or changed), the supervised cells by score source and the rows each head's L_u covers.

Rows per head (`TrainConfig.supervision`; graspnet-baseline's models/loss.py for "graspnet"):

* objectness: every seed. view: every template view of every object seed.
* angle: every (object seed, depth); labeled where the seed's grasp point has a graspable best angle
  there (the graspable mask), unlabeled (-1) where its ground truth is missing.
* score, width, tolerance: one row per (object seed, depth), the logits read at the target cell: the
  clean best angle (graspable rows) or, where the ground truth is missing, the angle the network
  predicts (what decoding reads). "graspnet" supervises the graspable rows only; "best-angle" also
  gives the score head a 0 target at the predicted angle of observed non-graspable rows; "all-cells"
  (before issue 11) supervises score, width and tolerance at every (depth, angle) cell of the view.
* rows whose ground truth is missing take part in the unlabeled term L_u of the robust losses (the
  baseline masks them). For the heads supervised on graspable rows only, a missing row enters L_u
  only where the network itself predicts a grasp there (argmax score bin > 0 at its predicted angle):
  the labeled rows' graspable mask with the unknown label replaced by the network's own prediction.

The robust losses get the EMA teacher's logits (target "teacher"), gathered at the same cells, and,
with `noisy_delta`, the noisy-label loss L_n on the angle, score and width heads (the paper's
OperationNet).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Any

import torch

from simgrasp.core.errors import InputError
from simgrasp.data.grid import IGNORE, MISSING, SOURCE_NAMES
from simgrasp.losses import ROBUST_VARIANTS, confident_rows, get_loss
from simgrasp.train.config import TrainConfig

HEADS = ("objectness", "view", "score", "angle", "width", "tol")
OUTPUT_OF = {"objectness": "objectness_logits", "view": "view_logits", "score": "score_logits",
             "angle": "angle_logits", "width": "width_logits", "tol": "tolerance_logits"}
OPERATION_HEADS = ("angle", "score", "width")  # the paper's OperationNet: L_n applies here
CELL_HEADS = ("score", "width", "tol")
BEST_OF = {"score": "bscore", "width": "bwidth", "tol": "btol"}


@dataclass(frozen=True)
class HeadRows:
    """One head's loss rows: labels (N,) (-1 missing), mask (N,) (False: not supervised), the gather
    that takes (…, K) logits of that head to (N, K) rows, the score source of each row (-1: n/a) and
    `hidden` (N,): the rows whose ground truth is missing, before any gating."""

    labels: torch.Tensor
    mask: torch.Tensor
    cell: torch.Tensor | None  # (B, S, D) angle class the cell heads are read at; None: no gather
    source: torch.Tensor
    hidden: torch.Tensor

    def logits(self, t: torch.Tensor) -> torch.Tensor:
        if self.cell is not None:
            t = t.gather(3, self.cell[..., None, None].expand(*self.cell.shape, 1, t.shape[-1]))[:, :, :, 0]
        return t.reshape(-1, t.shape[-1])


def _flat(codes: torch.Tensor, mask: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    c = codes.reshape(-1)
    m = c != IGNORE if mask is None else (c != IGNORE) & mask.reshape(-1)
    return torch.where(c < 0, torch.full_like(c, -1), c), m


def _gathered(t: torch.Tensor, cell: torch.Tensor) -> torch.Tensor:
    """(B, S, D, A) codes at (B, S, D) angle classes."""
    return t.gather(3, cell[..., None])[..., 0]


def head_rows(outputs: dict[str, torch.Tensor], targets: dict[str, torch.Tensor], supervision: str,
              version: str = "obs") -> dict[str, HeadRows]:
    """The loss rows of every head for one batch (see the module docstring)."""
    if supervision not in ("graspnet", "best-angle", "all-cells"):
        raise InputError(f"supervision={supervision!r}; use graspnet, best-angle or all-cells")
    rows = {}
    for head in ("objectness", "view"):
        codes = targets["objectness" if head == "objectness" else f"view_{version}"]
        lab, m = _flat(codes)
        rows[head] = HeadRows(lab, m, None, torch.full_like(lab, -1), (codes == MISSING).reshape(-1))
    with torch.no_grad():
        pred_angle = outputs["angle_logits"].detach().argmax(-1)  # (B, S, D)
        pseudo_graspable = _gathered(outputs["score_logits"].detach().argmax(-1), pred_angle) > 0
    angle = targets[f"angle_{version}"]
    lab, m = _flat(angle, (angle != MISSING) | pseudo_graspable)
    rows["angle"] = HeadRows(lab, m, None, torch.full_like(lab, -1), (angle == MISSING).reshape(-1))
    cell = targets[f"cell_{version}"]
    gather_at = torch.where(cell >= 0, cell, pred_angle)
    for head in CELL_HEADS:
        if supervision == "all-cells":
            codes = targets[f"{head}_{version}"]
            lab, m = _flat(codes)
            rows[head] = HeadRows(lab, m, None, targets["source"].reshape(-1), (codes == MISSING).reshape(-1))
            continue
        codes = targets[f"{BEST_OF[head]}_{version}"]
        gate = pseudo_graspable
        if head == "score" and supervision == "graspnet":  # graspable rows only
            codes = torch.where((codes == 0) & (cell < 0), torch.full_like(codes, IGNORE), codes)
        elif head == "score":  # best-angle: also a 0 at the predicted angle of observed non-graspable rows
            gate = torch.ones_like(pseudo_graspable)
        lab, m = _flat(codes, (codes != MISSING) | gate)
        rows[head] = HeadRows(lab, m, gather_at, _gathered(targets["source"], gather_at).reshape(-1),
                              (codes == MISSING).reshape(-1))
    return rows


def graspnet_loss(outputs: dict[str, torch.Tensor], targets: dict[str, torch.Tensor], config: TrainConfig,
                  teacher_outputs: dict[str, torch.Tensor] | None = None
                  ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """(total loss, terms): terms holds {head: loss term} and "diag/…" counts for `EpochMetrics`."""
    fn = get_loss(config.loss)
    base = config.params
    robust = config.loss in ROBUST_VARIANTS
    rows = head_rows(outputs, targets, config.supervision)
    clean = head_rows(outputs, targets, config.supervision, "clean")
    terms: dict[str, torch.Tensor] = {}
    for head in HEADS:
        r = rows[head]
        logits = r.logits(outputs[OUTPUT_OF[head]]).float()
        params = dict(base)
        teacher = None
        if robust:
            if teacher_outputs is not None:
                teacher = r.logits(teacher_outputs[OUTPUT_OF[head]]).float()
                params["teacher_logits"] = teacher
            if config.noisy_delta is not None and head in OPERATION_HEADS:
                params["delta"] = config.noisy_delta
        terms[head] = fn(logits, r.labels, mask=r.mask, **params)
        terms.update(_diagnostics(head, r, clean[head], logits, outputs[OUTPUT_OF[head]], teacher, config))
    w = config.head_weight
    total = terms["objectness"] + terms["view"] + w * (terms["score"] + terms["angle"] + terms["width"] + terms["tol"])
    return total, terms


@torch.no_grad()
def _diagnostics(head: str, r: HeadRows, c: HeadRows, logits: torch.Tensor, raw: torch.Tensor,
                 teacher: torch.Tensor | None, config: TrainConfig) -> dict[str, torch.Tensor]:
    """Counts of one head (summed by `EpochMetrics`): accuracy on labeled rows; accuracy against the clean
    label on rows the overlay hid or changed; missing rows, those L_u takes and those its γ mask keeps;
    for the score head the supervised rows by score source."""
    out: dict[str, torch.Tensor] = {}
    lab = r.mask & (r.labels >= 0)
    pred = logits.argmax(-1)
    out[f"diag/acc_hit_{head}"] = ((pred == r.labels) & lab).sum()
    out[f"diag/acc_n_{head}"] = lab.sum()
    if head != "objectness":
        pred_c = c.logits(raw).argmax(-1)
        changed = c.mask & (c.labels >= 0) & ~(r.mask & (r.labels == c.labels))
        out[f"diag/clean_hit_{head}"] = ((pred_c == c.labels) & changed).sum()
        out[f"diag/clean_n_{head}"] = changed.sum()
    unl = r.mask & (r.labels < 0)
    out[f"diag/lu_rows_{head}"] = r.hidden.sum()
    out[f"diag/lu_used_{head}"] = unl.sum()
    gamma = dict(config.loss_params).get("gamma")
    if gamma is not None:
        target = ROBUST_VARIANTS.get(config.loss, "hard")
        out[f"diag/lu_conf_{head}"] = confident_rows(logits, gamma, target, teacher, unlabeled_mask=unl).sum()
    if head == "score":
        for code, name in enumerate(SOURCE_NAMES):
            here = lab & (r.source == code)
            out[f"diag/sup_{name}"] = here.sum()
            out[f"diag/sup_{name}_positive"] = (here & (r.labels > 0)).sum()
    return out


class EpochMetrics:
    """Sums over an epoch: loss terms (mean per batch), accuracies (per labeled row, and against the clean
    label on rows the overlay hid or changed), supervised score rows by score source (`sup_*`), and per
    head the missing rows (`lu_rows_*`), those L_u takes (`lu_used_*`) and the fraction its γ mask
    keeps (`lu_cover_*` = confident / missing rows)."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = defaultdict(float)
        self.batches = 0

    @torch.no_grad()
    def add(self, total: torch.Tensor, terms: dict[str, torch.Tensor], outputs: dict[str, torch.Tensor],
            targets: dict[str, torch.Tensor]) -> None:
        self.batches += 1
        self.sums["loss"] += float(total)
        for k, t in terms.items():
            if k.startswith("diag/"):
                self.sums[k[len("diag/"):]] += float(t)
            else:
                self.sums[f"loss_{k}"] += float(t)
        self.sums["labeled_seed_hit"] += float(targets["labeled_seed"].sum())
        self.sums["labeled_seed_n"] += float(targets["object_seed"].sum())
        self.sums["missing_rows_hit"] += float((targets["score_obs"] == MISSING).sum())
        self.sums["missing_rows_n"] += float((targets["score_obs"] != IGNORE).sum())

    def summary(self) -> dict[str, Any]:
        s, n = self.sums, max(self.batches, 1)

        def ratio(a: str, b: str) -> float:
            return s[a] / s[b] if s.get(b) else float("nan")

        out: dict[str, Any] = {k: v / n for k, v in sorted(s.items()) if k.startswith("loss")}
        for head in HEADS:
            out[f"{head}_acc"] = ratio(f"acc_hit_{head}", f"acc_n_{head}")
            if head != "objectness":
                out[f"{head}_clean_acc_changed"] = ratio(f"clean_hit_{head}", f"clean_n_{head}")
                out[f"{head}_changed_rows"] = int(s.get(f"clean_n_{head}", 0))
            out[f"lu_rows_{head}"] = int(s.get(f"lu_rows_{head}", 0))
            out[f"lu_used_{head}"] = int(s.get(f"lu_used_{head}", 0))
            if f"lu_conf_{head}" in s:
                out[f"lu_cover_{head}"] = ratio(f"lu_conf_{head}", f"lu_rows_{head}")
        for k in sorted(s):
            if k.startswith("sup_"):
                out[k] = int(s[k])
        out["labeled_seed_frac"] = ratio("labeled_seed_hit", "labeled_seed_n")
        out["missing_rows_frac"] = ratio("missing_rows_hit", "missing_rows_n")
        return out
