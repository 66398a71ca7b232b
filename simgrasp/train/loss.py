"""GraspNet's training loss on simgrasp labels, with any registered classification loss, and its metrics.

Owns `graspnet_loss`: L = L_obj + L_view + w·(L_score + L_angle + L_width + L_tol) (w = 0.2, GraspNet),
each term the selected `simgrasp.losses.LOSSES` entry on that head's rows (`head_rows`; see
`simgrasp.data.assign` for the targets and what -1 / -2 mean), `gate_counts` (the robust gate's
coverage of the hidden rows and its pseudo-labels' accuracy against the hidden truth) and
`EpochMetrics`, the per-epoch accumulator of loss components, accuracies (also against the CLEAN labels
on the rows the overlay hid or changed), the supervised cells by score source and, per head, the rows
L_u covers and how often its pseudo-label is right.

Rows per head (`TrainConfig.supervision`; graspnet-baseline's models/loss.py for "graspnet"):

* objectness: every seed. view: every template view of every object seed.
* angle: every (object seed, depth); labeled where the seed's grasp point has a graspable best angle
  there (the graspable mask), unlabeled (-1) where its ground truth is hidden.
* score, width, tolerance: one row per (object seed, depth), the logits read at the target cell: the
  clean best angle (graspable rows) or, where the ground truth is hidden, the angle the network
  predicts (what decoding reads). "graspnet" supervises the graspable rows only; "best-angle" also
  gives the score head a 0 target at the predicted angle of observed non-graspable rows; "all-cells"
  (simgrasp's first supervision) supervises score, width and tolerance at every (depth, angle) cell of the view.

Hidden rows (the paper's "without ground truth"): a row whose observed code is MISSING while its clean
code is not, i.e. a label that exists and that the overlay hid. A row MISSING in both versions was never
labelled (an object seed beyond the assignment radius, an unverified physical score): it is left out of
every loss, L_u included (graspnet-baseline has no such rows; `far_seeds="nearest"` removes the
radius ones). The clean version is read only for that marker; its values never enter a loss.

The robust losses' L_u acts on the hidden rows of the heads the paper modifies (`LU_HEADS`: ApproachNet's
view scores, OperationNet's angle, score and width); objectness is never hidden and ToleranceNet keeps
GraspNet's loss (the paper: "we only modified the loss functions of ApproachNet and OperationNet"), so
their hidden rows are simply masked. One deviation is kept and measured (`lu_used_*` against `lu_rows_*`
per epoch): OperationNet's angle and width heads are supervised on graspable rows only, and a hidden
row's graspability is unknown, so L_u takes the hidden rows the network itself predicts graspable
(argmax score bin > 0 at its predicted angle); the score head under best-angle supervision takes every
hidden row. The robust losses get the EMA teacher's logits (target "teacher"), gathered at the same
cells, and, with `noisy_delta`, the noisy-label loss L_n on the angle, score and width heads (the paper's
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
LU_HEADS = ("view", "angle", "score", "width")  # the paper's ApproachNet and OperationNet: L_u applies here
# γ values at which every run (the baseline too) reports the gate's coverage and pseudo-label accuracy.
DIAG_GAMMAS = (0.5, 0.7, 0.9, 0.95)
CELL_HEADS = ("score", "width", "tol")
BEST_OF = {"score": "bscore", "width": "bwidth", "tol": "btol"}


@dataclass(frozen=True)
class HeadRows:
    """One head's loss rows: labels (N,) (-1 hidden), mask (N,) (False: not supervised), the gather
    that takes (…, K) logits of that head to (N, K) rows, the score source of each row (-1: n/a),
    `hidden` (N,): the rows whose label the overlay hid (observed MISSING, clean known), before any
    gating, and `truth` (N,): the clean code of the same row at the same cell (< 0: none), which only
    the diagnostics read."""

    labels: torch.Tensor
    mask: torch.Tensor
    cell: torch.Tensor | None  # (B, S, D) angle class the cell heads are read at; None: no gather
    source: torch.Tensor
    hidden: torch.Tensor
    truth: torch.Tensor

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


def _never_labelled(codes: torch.Tensor, clean: torch.Tensor) -> torch.Tensor:
    """`codes` with the rows MISSING in both versions (never labelled, nothing to hide) made IGNORE."""
    return torch.where((codes == MISSING) & (clean == MISSING), torch.full_like(codes, IGNORE), codes)


def head_rows(outputs: dict[str, torch.Tensor], targets: dict[str, torch.Tensor], supervision: str,
              version: str = "obs") -> dict[str, HeadRows]:
    """The loss rows of every head for one batch (see the module docstring)."""
    if supervision not in ("graspnet", "best-angle", "all-cells"):
        raise InputError(f"supervision={supervision!r}; use graspnet, best-angle or all-cells")
    rows = {}
    obj = targets["objectness"]
    lab, m = _flat(obj)
    rows["objectness"] = HeadRows(lab, m, None, torch.full_like(lab, -1), torch.zeros_like(m), obj.reshape(-1))
    clean_view = targets["view_clean"]
    codes = _never_labelled(targets[f"view_{version}"], clean_view)
    lab, m = _flat(codes)
    rows["view"] = HeadRows(lab, m, None, torch.full_like(lab, -1), (codes == MISSING).reshape(-1),
                            clean_view.reshape(-1))
    with torch.no_grad():
        pred_angle = outputs["angle_logits"].detach().argmax(-1)  # (B, S, D)
        pseudo_graspable = _gathered(outputs["score_logits"].detach().argmax(-1), pred_angle) > 0
    clean_angle = targets["angle_clean"]
    angle = _never_labelled(targets[f"angle_{version}"], clean_angle)
    lab, m = _flat(angle, (angle != MISSING) | pseudo_graspable)
    rows["angle"] = HeadRows(lab, m, None, torch.full_like(lab, -1), (angle == MISSING).reshape(-1),
                             clean_angle.reshape(-1))
    cell = targets[f"cell_{version}"]
    gather_at = torch.where(cell >= 0, cell, pred_angle)
    for head in CELL_HEADS:
        every_clean = targets[f"{head}_clean"]
        if supervision == "all-cells":
            codes = _never_labelled(targets[f"{head}_{version}"], every_clean)
            lab, m = _flat(codes)
            rows[head] = HeadRows(lab, m, None, targets["source"].reshape(-1), (codes == MISSING).reshape(-1),
                                  every_clean.reshape(-1))
            continue
        codes = _never_labelled(targets[f"{BEST_OF[head]}_{version}"], targets[f"{BEST_OF[head]}_clean"])
        gate = pseudo_graspable
        if head == "score" and supervision == "graspnet":  # graspable rows only
            codes = torch.where((codes == 0) & (cell < 0), torch.full_like(codes, IGNORE), codes)
        elif head == "score":  # best-angle: also a 0 at the predicted angle of observed non-graspable rows
            gate = torch.ones_like(pseudo_graspable)
        lab, m = _flat(codes, (codes != MISSING) | gate)
        rows[head] = HeadRows(lab, m, gather_at, _gathered(targets["source"], gather_at).reshape(-1),
                              (codes == MISSING).reshape(-1), _gathered(every_clean, gather_at).reshape(-1))
    return rows


@torch.no_grad()
def gate_counts(logits: torch.Tensor, truth: torch.Tensor, rows: torch.Tensor, gamma: float,
                target: str = "hard", teacher_logits: torch.Tensor | None = None) -> dict[str, int]:
    """What the robust gate μ(max p̂ > γ) does on `rows` (N,) bool of (N, C) `logits` (the hidden rows L_u
    takes): "rows", "confident" (the rows it keeps), "judged" (confident rows with a clean label,
    `truth` >= 0) and "correct" (judged rows whose pseudo-label, the argmax of the pseudo-source p̂ of
    `target`, equals the clean label); "judged_pos" / "correct_pos" the same on rows whose clean label
    is above class 0 (a grasp; class 0 = none dominates the score head's rows). Coverage = confident /
    hidden rows, accuracy = correct / judged."""
    conf = confident_rows(logits, gamma, target, teacher_logits, unlabeled_mask=rows)
    z = logits.detach() if teacher_logits is None or target != "teacher" else teacher_logits.detach()
    pseudo = z.argmax(-1)
    judged = conf & (truth >= 0)
    pos = conf & (truth > 0)
    return {"rows": int(rows.sum()), "confident": int(conf.sum()), "judged": int(judged.sum()),
            "correct": int((judged & (pseudo == truth)).sum()), "judged_pos": int(pos.sum()),
            "correct_pos": int((pos & (pseudo == truth)).sum())}


def graspnet_loss(outputs: dict[str, torch.Tensor], targets: dict[str, torch.Tensor], config: TrainConfig,
                  teacher_outputs: dict[str, torch.Tensor] | None = None
                  ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """(total loss, terms): terms holds {head: loss term} and "diag/…" counts for `EpochMetrics`."""
    fn = get_loss(config.loss_name)
    base = config.params
    robust = config.loss_name in ROBUST_VARIANTS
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
            if head in dict(config.head_gamma):
                params["gamma"] = float(dict(config.head_gamma)[head])
        mask = r.mask if head in LU_HEADS else r.mask & (r.labels >= 0)  # ToleranceNet: GraspNet's loss
        terms[head] = fn(logits, r.labels, mask=mask, **params)
        terms.update(_diagnostics(head, r, clean[head], logits, outputs[OUTPUT_OF[head]], teacher, config))
    w = config.head_weight
    total = terms["objectness"] + terms["view"] + w * (terms["score"] + terms["angle"] + terms["width"] + terms["tol"])
    return total, terms


@torch.no_grad()
def _diagnostics(head: str, r: HeadRows, c: HeadRows, logits: torch.Tensor, raw: torch.Tensor,
                 teacher: torch.Tensor | None, config: TrainConfig) -> dict[str, torch.Tensor]:
    """Counts of one head (summed by `EpochMetrics`): accuracy on labeled rows; accuracy against the clean
    label on rows the overlay hid or changed; hidden rows, those L_u takes, and per γ (the run's and
    `DIAG_GAMMAS`) those its mask keeps and how many of their pseudo-labels match the hidden truth
    (`gate_counts`); informative rows (a grasp exists) and the hidden ones among them (view, angle);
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
    if head in ("view", "angle"):
        # Informative rows: a grasp exists (view: a good grasp at that view; angle: a graspable depth).
        inf = r.truth > 0 if head == "view" else r.truth >= 0
        out[f"diag/inf_n_{head}"] = inf.sum()
        out[f"diag/inf_hidden_{head}"] = (inf & r.hidden).sum()
    if head in LU_HEADS:
        gamma = dict(config.head_gamma).get(head, dict(config.loss_params).get("gamma"))
        target = ROBUST_VARIANTS.get(config.loss_name, "hard")
        gates = [(f"g{g:g}", g) for g in DIAG_GAMMAS] + ([("", float(gamma))] if gamma is not None else [])
        for tag, g in gates:
            counts = gate_counts(logits, r.truth, unl, g, target, teacher)
            sfx = f"{head}_{tag}" if tag else head
            out[f"diag/lu_conf_{sfx}"] = torch.tensor(counts["confident"])
            out[f"diag/lu_judged_{sfx}"] = torch.tensor(counts["judged"])
            out[f"diag/lu_correct_{sfx}"] = torch.tensor(counts["correct"])
    if head == "score":
        for code, name in enumerate(SOURCE_NAMES):
            here = lab & (r.source == code)
            out[f"diag/sup_{name}"] = here.sum()
            out[f"diag/sup_{name}_positive"] = (here & (r.labels > 0)).sum()
    return out


class EpochMetrics:
    """Sums over an epoch: loss terms (mean per batch), accuracies (per labeled row, and against the clean
    label on rows the overlay hid or changed), supervised score rows by score source (`sup_*`), and per
    head the hidden rows (`lu_rows_*`), those L_u takes (`lu_used_*`), the fraction its γ mask keeps
    (`lu_cover_*` = confident / hidden rows, at the run's γ; `lu_cover_*_g<γ>` at `DIAG_GAMMAS`), the
    pseudo-labels' accuracy against the hidden truth (`lu_acc_*`, confident rows with a clean label) and
    the share of informative rows hidden (`hidden_informative_view`, `hidden_informative_angle`)."""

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
            for sfx in [head] + [f"{head}_g{g:g}" for g in DIAG_GAMMAS]:
                if f"lu_conf_{sfx}" in s:
                    out[f"lu_cover_{sfx}"] = ratio(f"lu_conf_{sfx}", f"lu_rows_{head}")
                    out[f"lu_acc_{sfx}"] = ratio(f"lu_correct_{sfx}", f"lu_judged_{sfx}")
            if f"inf_n_{head}" in s:
                out[f"hidden_informative_{head}"] = ratio(f"inf_hidden_{head}", f"inf_n_{head}")
        for k in sorted(s):
            if k.startswith("sup_"):
                out[k] = int(s[k])
        out["labeled_seed_frac"] = ratio("labeled_seed_hit", "labeled_seed_n")
        out["missing_rows_frac"] = ratio("missing_rows_hit", "missing_rows_n")
        return out
