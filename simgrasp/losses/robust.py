"""The paper's robust losses (Deng, Zhang, Zhao, "Robust Loss Functions for Object Grasping under
Limited Ground Truth", section 4), on logits.

Owns: the soft pseudo-target of Eq. (1), the missing-label loss L_m = λ1·L_w + λ2·L_u (L_u is
Eq. (2)), the label-smoothed target s built on the label, and the noisy-label loss
L_n = α1·L_ce + α2·L_rce of Eq. (3). The exact readings and their pitfalls are docs/design.md §8:

* Eq. (1)/(2) literally build ŝ from the student's own detached prediction p̂. ŝ is affine in p̂, so
  the gradient of L_u with respect to the logits is p̂ − ŝ = (1 − a)(p̂ − 1/C), a = (Cξ − 1)/(C − 1):
  a confidence penalty that pushes towards uniform rather than sharpening. That reading is the
  ``target="paper"`` option; ``"hard"`` builds ŝ on the one-hot argmax (a smoothed hard pseudo-label)
  and ``"teacher"`` on an EMA teacher's prediction. Each is a named option, none is chosen silently.
* The paper writes s(c|d) = δ·p(c|d) + ..., built on the prediction, which would make L_n independent
  of the labels. Its experiment formulas take the label as argument, so s is built on the one-hot
  label q: s = δ·q + (1 − δ)/(C − 1)·(1 − q) (label smoothing). Then
  L_rce = −ln δ + (1 − p_y)·ln(δ(C − 1)/(1 − δ)), finite without a clamp for δ < 1.

All functions work on (N, C) logits through log_softmax, so they stay finite for logits of ±1e4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import torch
import torch.nn.functional as F

from simgrasp.core.errors import InputError
from simgrasp.losses._common import (
    check_labels,
    check_logits,
    check_mask,
    check_reduction,
    check_unit_interval,
    masked_logits,
    reduce,
)

PseudoTarget = Literal["paper", "hard", "teacher"]
PSEUDO_TARGETS = ("paper", "hard", "teacher")


def soft_pseudo_targets(probs: torch.Tensor, xi: float) -> torch.Tensor:
    """Paper Eq. (1): ŝ_m = ξ·p_m + (1 − ξ)/(C − 1)·(1 − p_m), along the last dim.

    `probs` (..., C) must sum to 1 along the last dim (a softmax or a one-hot); then ŝ sums to 1 too.
    ξ in [0, 1]; ξ = 1 returns `probs` unchanged. No gradient is cut here: callers detach.
    """
    c = probs.shape[-1]
    if c < 2:
        raise InputError(f"soft_pseudo_targets needs C >= 2 classes, got probs of shape {tuple(probs.shape)}")
    xi = check_unit_interval(xi, "xi")
    off = (1.0 - xi) / (c - 1)
    return xi * probs + off * (1.0 - probs)


def label_smoothing_targets(labels: torch.Tensor, num_classes: int, delta: float,
                            dtype: torch.dtype | None = None) -> torch.Tensor:
    """s = δ·q + (1 − δ)/(C − 1)·(1 − q) with q the one-hot of `labels` (docs/design.md §8's reading of the
    s(c|d) defined before Eq. (3), built on the label instead of the prediction).

    Returns (N, C) targets of `dtype` (default: torch's default dtype): δ on the label,
    (1 − δ)/(C − 1) elsewhere; rows sum to 1.
    Equals torch's ``label_smoothing=ε`` when δ = 1 − ε + ε/C.
    """
    if num_classes < 2:
        raise InputError(f"num_classes={num_classes}; label smoothing needs C >= 2")
    check_labels(labels, labels.shape[0] if labels.dim() == 1 else -1, num_classes)
    delta = check_unit_interval(delta, "delta")
    q = F.one_hot(labels.long(), num_classes).to(dtype or torch.get_default_dtype())
    return delta * q + (1.0 - delta) / (num_classes - 1) * (1.0 - q)


@dataclass(frozen=True)
class MissingLabelComponents:
    """Parts of L_m for logging (detached scalars, and counts)."""

    loss: float  # λ1·L_w + λ2·L_u
    l_w: float  # CE on labeled samples (mean over labeled)
    l_u: float  # Eq. (2) (mean over all unlabeled samples)
    mask_rate: float  # fraction of unlabeled samples with max p > γ
    n_labeled: int
    n_unlabeled: int
    target: str


def pseudo_source(logits_unlabeled: torch.Tensor, target: str, teacher_logits: torch.Tensor | None
                  ) -> torch.Tensor:
    """Detached probabilities that define both the γ mask and ŝ for the chosen target variant (the
    student's own prediction for "paper" and "hard", the teacher's for "teacher")."""
    if target not in PSEUDO_TARGETS:
        raise InputError(f"target={target!r}; choose one of {PSEUDO_TARGETS} (docs/design.md §8)")
    if target == "teacher":
        if teacher_logits is None:
            raise InputError('target="teacher" needs teacher_logits (an EMATeacher\'s logits on the '
                             "unlabeled samples)")
        if teacher_logits.shape != logits_unlabeled.shape:
            raise InputError(f"teacher_logits has shape {tuple(teacher_logits.shape)}, expected "
                             f"{tuple(logits_unlabeled.shape)} like logits_unlabeled")
        return torch.softmax(teacher_logits.detach().to(logits_unlabeled.dtype), dim=1)
    return torch.softmax(logits_unlabeled.detach(), dim=1)


def confident_rows(logits_unlabeled: torch.Tensor, gamma: float, target: str = "paper",
                   teacher_logits: torch.Tensor | None = None, unlabeled_mask: torch.Tensor | None = None
                   ) -> torch.Tensor:
    """(N,) bool: the rows whose L_u term the γ mask keeps, μ(max p̂ > γ), among the valid unlabeled rows
    (what `unlabeled_loss` uses; training reports the fraction per head)."""
    n = logits_unlabeled.shape[0]
    valid = check_mask(unlabeled_mask, n, logits_unlabeled.device, "unlabeled_mask")
    z = masked_logits(logits_unlabeled.detach(), valid)
    t = None if teacher_logits is None else masked_logits(teacher_logits.detach(), valid)
    conf = pseudo_source(z, target, t).max(dim=1).values
    return (conf > check_unit_interval(gamma, "gamma")) & valid


def unlabeled_loss(
    logits_unlabeled: torch.Tensor,
    gamma: float,
    xi: float,
    target: PseudoTarget = "paper",
    teacher_logits: torch.Tensor | None = None,
    unlabeled_mask: torch.Tensor | None = None,
    reduction: str = "mean",
) -> tuple[torch.Tensor, torch.Tensor]:
    """Paper Eq. (2): L_u = −1/N_u Σ_n μ(max p̂(n) > γ) · Σ_m ŝ_m log p̂_m.

    The mean runs over all (valid) unlabeled samples, confident or not (FixMatch-style). The mask and
    ŝ come from the detached student prediction ("paper"), its one-hot argmax ("hard"; ξ = 1 is then
    exactly the hard pseudo-label L_p) or the teacher ("teacher"). Returns (loss, confident mask).
    """
    c = check_logits(logits_unlabeled, "logits_unlabeled")
    n = logits_unlabeled.shape[0]
    valid = check_mask(unlabeled_mask, n, logits_unlabeled.device, "unlabeled_mask")
    gamma = check_unit_interval(gamma, "gamma")
    logits_unlabeled = masked_logits(logits_unlabeled, valid)
    if teacher_logits is not None and teacher_logits.shape == logits_unlabeled.shape:
        teacher_logits = masked_logits(teacher_logits, valid)
    src = pseudo_source(logits_unlabeled, target, teacher_logits)
    conf, arg = src.max(dim=1)
    confident = (conf > gamma) & valid
    base = F.one_hot(arg, c).to(src.dtype) if target == "hard" else src
    s_hat = soft_pseudo_targets(base, xi)
    per = -(s_hat * F.log_softmax(logits_unlabeled, dim=1)).sum(dim=1)
    # Denominator = all valid unlabeled samples, so unconfident ones count as zero loss (FixMatch).
    return reduce(per, confident, reduction, denominator=valid.sum()), confident


def missing_label_loss(
    logits_labeled: torch.Tensor,
    labels: torch.Tensor,
    logits_unlabeled: torch.Tensor,
    gamma: float = 0.95,
    xi: float = 0.9,
    lambda1: float = 1.0,
    lambda2: float = 1.0,
    target: PseudoTarget = "paper",
    teacher_logits: torch.Tensor | None = None,
    labeled_mask: torch.Tensor | None = None,
    unlabeled_mask: torch.Tensor | None = None,
    reduction: str = "mean",
    return_components: bool = False,
) -> torch.Tensor | tuple[torch.Tensor, MissingLabelComponents]:
    """The paper's missing-ground-truth loss L_m = λ1·L_w + λ2·L_u (section 4.1).

    L_w is cross entropy on the labeled samples (the unnumbered equation before L_p), L_u is Eq. (2)
    with the soft pseudo-target ŝ of Eq. (1); see `unlabeled_loss` for the target variants.

    Args:
        logits_labeled: (N_l, C) logits of samples with a label. `labels`: (N_l,) long in [0, C).
        logits_unlabeled: (N_u, C) logits of samples whose label is missing.
        gamma: confidence threshold γ of the mask μ(max p̂ > γ). The paper gives no value; 0.95 is
            FixMatch's. xi: ξ of Eq. (1) (no value in the paper; the registry's defaults are 0.9, and
            0.99 for robust-hard).
        lambda1, lambda2: the weights λ1, λ2 (paper: "weights"; default 1, 1).
        target: "paper" | "hard" | "teacher" (docs/design.md §8); "teacher" needs `teacher_logits` (N_u, C).
        labeled_mask, unlabeled_mask: optional (N,) booleans marking valid rows (padding = False);
            invalid rows contribute nothing and are not counted in the means.
        reduction: "mean" (per-term means: L_w over valid labeled, L_u over all valid unlabeled),
            "sum" (per-term sums, then weighted), or "none" (the weighted per-sample terms,
            λ1·ℓ_w for the labeled rows then λ2·mask·ℓ_u for the unlabeled rows, shape (N_l + N_u,)).
        return_components: also return a `MissingLabelComponents` for logging.
    """
    check_reduction(reduction)
    c = check_logits(logits_labeled, "logits_labeled")
    cu = check_logits(logits_unlabeled, "logits_unlabeled")
    if c != cu:
        raise InputError(f"logits_labeled has C={c} but logits_unlabeled has C={cu}; they must match")
    check_labels(labels, logits_labeled.shape[0], c)
    lmask = check_mask(labeled_mask, logits_labeled.shape[0], logits_labeled.device, "labeled_mask")
    ce = F.cross_entropy(masked_logits(logits_labeled, lmask), labels.long(), reduction="none")
    l_w = reduce(ce, lmask, reduction)
    l_u, confident = unlabeled_loss(logits_unlabeled, gamma, xi, target, teacher_logits, unlabeled_mask,
                                    reduction)
    if reduction == "none":
        loss = torch.cat([lambda1 * l_w, lambda2 * l_u.to(l_w.dtype)])
    else:
        loss = lambda1 * l_w + lambda2 * l_u
    if not return_components:
        return loss
    n_valid_u = int(check_mask(unlabeled_mask, logits_unlabeled.shape[0], logits_unlabeled.device).sum())
    comps = MissingLabelComponents(
        loss=float(loss.detach().sum()) if reduction == "none" else float(loss.detach()),
        l_w=float(l_w.detach().sum()) if reduction == "none" else float(l_w.detach()),
        l_u=float(l_u.detach().sum()) if reduction == "none" else float(l_u.detach()),
        mask_rate=float(confident.sum()) / max(n_valid_u, 1),
        n_labeled=int(lmask.sum()),
        n_unlabeled=n_valid_u,
        target=target,
    )
    return loss, comps


def _check_delta_for_rce(delta: float, alpha2: float) -> float:
    delta = check_unit_interval(delta, "delta", open_low=True)
    if delta == 1.0 and alpha2 != 0.0:
        # s is then the one-hot label: log s = −inf off the label, so L_rce = +inf for any p.
        raise InputError(
            "delta=1 makes s the one-hot label and L_rce = -Σ p log s infinite; use delta < 1 "
            "(robust for delta > 1/C), set alpha2=0 (plain cross entropy), or use the 'sce' loss, "
            "which clamps log 0 to A"
        )
    return delta


def reverse_cross_entropy_smoothed(logits: torch.Tensor, labels: torch.Tensor, delta: float) -> torch.Tensor:
    """Per-sample L_rce = −Σ_c p_c log s_c with s the label-smoothed target (Eq. (3)'s second term).

    log s takes two constants (log δ on the label, log((1 − δ)/(C − 1)) elsewhere), so it is exact and
    finite for 0 < δ < 1; it equals −ln δ + (1 − p_y)·ln(δ(C − 1)/(1 − δ)).
    """
    c = logits.shape[1]
    log_on = math.log(delta)
    log_off = math.log((1.0 - delta) / (c - 1)) if delta < 1.0 else -math.inf
    q = F.one_hot(labels.long(), c).to(torch.bool)
    log_s = torch.where(q, torch.full_like(logits, log_on), torch.full_like(logits, log_off))
    return -(torch.softmax(logits, dim=1) * log_s).sum(dim=1)


def noisy_label_loss(
    logits: torch.Tensor,
    labels: torch.Tensor,
    delta: float = 0.9,
    alpha1: float = 1.0,
    alpha2: float = 1.0,
    mask: torch.Tensor | None = None,
    reduction: str = "mean",
) -> torch.Tensor:
    """The paper's noisy-ground-truth loss, Eq. (3): L_n = α1·L_ce + α2·L_rce.

    L_ce = −Σ s log p and L_rce = −Σ p log s with s = `label_smoothing_targets(labels, C, δ)`
    (built on the label, docs/design.md §8). The paper's experiments use α1 = α2 = 1 (Table II's formula).
    δ in (0, 1]; the loss is noise-robust for δ > 1/C. δ = 1 is allowed only with α2 = 0 (then L_n
    is α1·CE), because L_rce is infinite there. `mask` (N,) selects the samples that take part.
    """
    c = check_logits(logits)
    check_labels(labels, logits.shape[0], c)
    m = check_mask(mask, logits.shape[0], logits.device)
    logits = masked_logits(logits, m)
    delta = _check_delta_for_rce(delta, alpha2)
    s = label_smoothing_targets(labels, c, delta, dtype=logits.dtype)
    l_ce = -(s * F.log_softmax(logits, dim=1)).sum(dim=1)
    per = alpha1 * l_ce
    if alpha2 != 0.0:
        per = per + alpha2 * reverse_cross_entropy_smoothed(logits, labels, delta)
    return reduce(per, m, reduction)
