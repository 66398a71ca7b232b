"""Reference baselines for the robust losses (docs/design.md §8, "beyond the paper").

Owns: plain cross entropy, the paper's preliminary hard pseudo-label loss L_p (= FixMatch's
unlabeled term, γ = 0.95), symmetric cross entropy (Wang et al., ICCV 2019: α·CE + β·RCE with
log 0 clamped to A = ln 1e-4 ≈ −9.21, see `SCE_LOG_CLAMP`; CIFAR-10 defaults α = 0.1, β = 1.0),
generalized cross entropy (Zhang & Sabuncu, NeurIPS 2018: (1 − p_y^q)/q, q = 0.7) and plain
label-smoothing cross entropy. All take (N, C) logits, an optional (N,) boolean mask and a reduction
("mean" over the masked samples by default).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from simgrasp.core.errors import InputError
from simgrasp.losses._common import (
    check_labels,
    check_logits,
    check_mask,
    check_unit_interval,
    masked_logits,
    reduce,
)
from simgrasp.losses.robust import label_smoothing_targets, unlabeled_loss
from simgrasp.losses.spec import SCE_LOG_CLAMP  # SCE's A (why ln 1e-4: simgrasp.losses.spec)


def cross_entropy(logits: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor | None = None,
                  reduction: str = "mean") -> torch.Tensor:
    """Cross entropy −log p_y (the paper's L_w per sample) over the masked samples."""
    c = check_logits(logits)
    check_labels(labels, logits.shape[0], c)
    m = check_mask(mask, logits.shape[0], logits.device)
    logits = masked_logits(logits, m)
    return reduce(F.cross_entropy(logits, labels.long(), reduction="none"), m, reduction)


def hard_pseudo_label_loss(logits_unlabeled: torch.Tensor, gamma: float = 0.95,
                           mask: torch.Tensor | None = None, reduction: str = "mean") -> torch.Tensor:
    """The paper's preliminary L_p (section 4.1) = FixMatch's unlabeled loss:
    −1/N_u Σ_n μ(max p̂(n) > γ)·log p̂(argmax p̂(n) | n), the mean over all unlabeled samples.

    The pseudo-label comes from the detached prediction of the same logits (FixMatch uses a weakly
    augmented view; pass those logits if you have them).
    """
    loss, _ = unlabeled_loss(logits_unlabeled, gamma, xi=1.0, target="hard", unlabeled_mask=mask,
                             reduction=reduction)
    return loss


def symmetric_cross_entropy(logits: torch.Tensor, labels: torch.Tensor, alpha: float = 0.1,
                            beta: float = 1.0, log_clamp: float = SCE_LOG_CLAMP, mask: torch.Tensor | None = None,
                            reduction: str = "mean") -> torch.Tensor:
    """Symmetric cross entropy (Wang et al. 2019): α·CE + β·RCE, RCE = −Σ p log q with the one-hot q's
    log 0 clamped to A (`log_clamp`, default ln 1e-4 as in the reference code, see `SCE_LOG_CLAMP`),
    i.e. RCE = −A·(1 − p_y).

    Defaults α = 0.1, β = 1.0 are that paper's CIFAR-10 values.
    """
    c = check_logits(logits)
    check_labels(labels, logits.shape[0], c)
    m = check_mask(mask, logits.shape[0], logits.device)
    logits = masked_logits(logits, m)
    if log_clamp >= 0:
        raise InputError(f"log_clamp={log_clamp}; A must be negative (the reference code uses A = ln 1e-4 = -9.21)")
    ce = F.cross_entropy(logits, labels.long(), reduction="none")
    p_y = torch.softmax(logits, dim=1).gather(1, labels.long()[:, None])[:, 0]
    rce = -log_clamp * (1.0 - p_y)
    return reduce(alpha * ce + beta * rce, m, reduction)


def generalized_cross_entropy(logits: torch.Tensor, labels: torch.Tensor, q: float = 0.7,
                              mask: torch.Tensor | None = None, reduction: str = "mean") -> torch.Tensor:
    """Generalized cross entropy L_q = (1 − p_y^q)/q (Zhang & Sabuncu 2018), q in (0, 1]; q → 0 is CE,
    q = 1 is MAE. p_y^q is computed as exp(q·log p_y), finite for any logits."""
    c = check_logits(logits)
    check_labels(labels, logits.shape[0], c)
    m = check_mask(mask, logits.shape[0], logits.device)
    logits = masked_logits(logits, m)
    q = check_unit_interval(q, "q", open_low=True)
    log_py = F.log_softmax(logits, dim=1).gather(1, labels.long()[:, None])[:, 0]
    return reduce((1.0 - torch.exp(q * log_py)) / q, m, reduction)


def label_smoothing_cross_entropy(logits: torch.Tensor, labels: torch.Tensor, delta: float = 0.9,
                                  mask: torch.Tensor | None = None, reduction: str = "mean") -> torch.Tensor:
    """Plain label smoothing: −Σ s log p with s = δ on the label and (1 − δ)/(C − 1) elsewhere
    (the L_ce term of Eq. (3) alone; torch's label_smoothing=ε is δ = 1 − ε + ε/C)."""
    c = check_logits(logits)
    check_labels(labels, logits.shape[0], c)
    m = check_mask(mask, logits.shape[0], logits.device)
    logits = masked_logits(logits, m)
    s = label_smoothing_targets(labels, c, delta, dtype=logits.dtype)
    return reduce(-(s * F.log_softmax(logits, dim=1)).sum(dim=1), m, reduction)
