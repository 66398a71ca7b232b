"""Named losses with one calling convention, for a training loop that swaps losses by name.

Owns `LOSSES`: name → callable ``loss(logits (N, C), labels (N,) long, **params) -> scalar`` where a
label of −1 marks a missing label. Every entry also accepts ``mask`` ((N,) bool, False = padding or
"not supervised here": the row is ignored entirely) and ``reduction`` ("mean" default, "sum",
"none" = per-row (N,) with ignored rows 0). How each treats missing labels (−1):

* ``baseline``: cross entropy on labeled rows; missing rows are masked out (GraspNet's loss with the
  missing label simply absent).
* ``robust``: the paper. Missing rows go through `missing_label_loss` (L_u, Eq. (2), with params
  gamma, xi, lambda1, lambda2, target, teacher_logits ((N, C), rows aligned with `logits`)).
  The labeled rows use CE (L_w), or with ``delta=`` given the noisy-label loss L_n of Eq. (3)
  (params delta, alpha1, alpha2) — the paper applies L_n to OperationNet under noisy labels.
* ``fixmatch``: CE on labeled rows + lambda_u·L_p (hard pseudo-labels, γ = 0.95) on missing rows.
* ``sce``, ``gce``, ``ls``: symmetric CE (α = 0.1, β = 1, A = −4), generalized CE (q = 0.7), label
  smoothing (δ = 0.9) on labeled rows; missing rows are masked out like ``baseline``.

Means: the labeled term is averaged over the labeled rows and the unlabeled term over all missing
rows (FixMatch-style), then the terms are added with their weights.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import torch

from simgrasp.core.errors import InputError
from simgrasp.losses._common import check_labels, check_logits, check_mask, check_reduction
from simgrasp.losses.baselines import (
    cross_entropy,
    generalized_cross_entropy,
    hard_pseudo_label_loss,
    label_smoothing_cross_entropy,
    symmetric_cross_entropy,
)
from simgrasp.losses.robust import noisy_label_loss, unlabeled_loss


class HeadLoss(Protocol):
    def __call__(self, logits: torch.Tensor, labels: torch.Tensor, **params) -> torch.Tensor: ...


def _split(logits: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor | None):
    c = check_logits(logits)
    check_labels(labels, logits.shape[0], c, allow_missing=True)
    valid = check_mask(mask, logits.shape[0], logits.device)
    labeled = valid & (labels >= 0)
    unlabeled = valid & (labels < 0)
    # Missing labels become class 0 only so the per-row code can index; those rows are masked out.
    safe = torch.where(labels >= 0, labels.long(), torch.zeros_like(labels.long()))
    return safe, labeled, unlabeled


def _labeled_only(fn: Callable[..., torch.Tensor]) -> HeadLoss:
    def loss(logits: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor | None = None,
             reduction: str = "mean", **params) -> torch.Tensor:
        safe, labeled, _ = _split(logits, labels, mask)
        return fn(logits, safe, mask=labeled, reduction=reduction, **params)

    loss.__doc__ = f"{fn.__name__} on labeled rows; missing labels (-1) and masked rows are ignored."
    loss.__name__ = f"labeled_{fn.__name__}"
    loss.__wrapped__ = fn  # type: ignore[attr-defined]  # its parameters are the loss's (check_loss_params)
    return loss


def _combine(lab: torch.Tensor, unl: torch.Tensor, w_lab: float, w_unl: float, reduction: str) -> torch.Tensor:
    # With reduction="none" both are (N,) with zeros outside their rows, so the sum is row-aligned.
    return w_lab * lab + w_unl * unl


def robust_loss(
    logits: torch.Tensor,
    labels: torch.Tensor,
    mask: torch.Tensor | None = None,
    reduction: str = "mean",
    gamma: float = 0.95,
    xi: float = 0.9,
    lambda1: float = 1.0,
    lambda2: float = 1.0,
    target: str = "paper",
    teacher_logits: torch.Tensor | None = None,
    delta: float | None = None,
    alpha1: float = 1.0,
    alpha2: float = 1.0,
) -> torch.Tensor:
    """The paper's loss on one head: λ1·(L_w or L_n) on labeled rows + λ2·L_u on missing rows."""
    check_reduction(reduction)
    safe, labeled, unlabeled = _split(logits, labels, mask)
    if delta is None:
        lab = cross_entropy(logits, safe, mask=labeled, reduction=reduction)
    else:
        lab = noisy_label_loss(logits, safe, delta, alpha1, alpha2, mask=labeled, reduction=reduction)
    if teacher_logits is not None and teacher_logits.shape != logits.shape:
        raise InputError(f"teacher_logits has shape {tuple(teacher_logits.shape)}, expected "
                         f"{tuple(logits.shape)} (rows aligned with logits)")
    unl, _ = unlabeled_loss(logits, gamma, xi, target=target, teacher_logits=teacher_logits,
                            unlabeled_mask=unlabeled, reduction=reduction)
    return _combine(lab, unl, lambda1, lambda2, reduction)


def fixmatch_loss(logits: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor | None = None,
                  reduction: str = "mean", gamma: float = 0.95, lambda_u: float = 1.0) -> torch.Tensor:
    """CE on labeled rows + lambda_u·L_p (hard pseudo-labels with threshold γ) on missing rows."""
    check_reduction(reduction)
    safe, labeled, unlabeled = _split(logits, labels, mask)
    lab = cross_entropy(logits, safe, mask=labeled, reduction=reduction)
    unl = hard_pseudo_label_loss(logits, gamma, mask=unlabeled, reduction=reduction)
    return _combine(lab, unl, 1.0, lambda_u, reduction)


LOSSES: dict[str, HeadLoss] = {
    "baseline": _labeled_only(cross_entropy),
    "robust": robust_loss,
    "fixmatch": fixmatch_loss,
    "sce": _labeled_only(symmetric_cross_entropy),
    "gce": _labeled_only(generalized_cross_entropy),
    "ls": _labeled_only(label_smoothing_cross_entropy),
}


# Arguments the training loop passes itself; never user parameters.
_CALL_ARGUMENTS = ("logits", "labels", "mask", "reduction", "teacher_logits")


def check_loss_params(name: str, params: dict) -> None:
    """An InputError unless every parameter is one that loss `name` takes, with a value of its type
    (numbers for numeric parameters): checked when a config is made, before any data is read."""
    import inspect

    fn = get_loss(name)
    sig = inspect.signature(getattr(fn, "__wrapped__", fn))
    known = {n: p.default for n, p in sig.parameters.items()
             if n not in _CALL_ARGUMENTS and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
    for key, value in params.items():
        if key not in known:
            raise InputError(f"--loss-param {key}={value!r}: loss {name!r} has no parameter {key!r}; its "
                             f"parameters: {', '.join(sorted(known)) or 'none'}")
        default = known[key]
        numeric = (isinstance(default, (int, float)) and not isinstance(default, bool)) or key == "delta"
        if numeric and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise InputError(f"--loss-param {key}={value!r}: loss {name!r} takes a number for {key!r}")
        if isinstance(default, str) and not isinstance(value, str):
            raise InputError(f"--loss-param {key}={value!r}: loss {name!r} takes a name for {key!r}")


def get_loss(name: str) -> HeadLoss:
    """The registered loss `name` (an InputError lists the choices)."""
    try:
        return LOSSES[name]
    except KeyError:
        raise InputError(f"unknown loss {name!r}; choose one of {sorted(LOSSES)}") from None
