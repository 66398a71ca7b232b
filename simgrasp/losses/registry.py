"""Named losses with one calling convention, and the resolution of a loss name to its full record.

Owns `LOSSES`: name → callable ``loss(logits (N, C), labels (N,) long, **params) -> scalar`` where a
label of −1 marks a missing label. Every entry also accepts ``mask`` ((N,) bool, False = padding or
"not supervised here": the row is ignored entirely) and ``reduction`` ("mean" default, "sum",
"none" = per-row (N,) with ignored rows 0). How each treats missing labels (−1):

* ``baseline``: cross entropy on labeled rows; missing rows are masked out (GraspNet's loss with the
  missing label simply absent).
* ``robust-paper``, ``robust-hard``, ``robust-teacher``: the paper's L_m = λ1·L_w + λ2·L_u (Eq. (2))
  with the three readings of its soft pseudo-target ŝ (docs/design.md §8): ŝ from the student's
  detached prediction (the paper, literally: a confidence penalty toward uniform), ŝ on the one-hot
  argmax (a smoothed hard pseudo-label) and ŝ from an EMA teacher's prediction (``teacher_logits``).
  Params gamma, xi, lambda1, lambda2; with ``delta=`` the labeled rows use the noisy-label loss L_n of
  Eq. (3) (params delta, alpha1, alpha2) instead of CE, as the paper applies it to OperationNet.
  ``robust`` is the name of the variant chosen from measurements, `DEFAULT_ROBUST`
  (docs/benchmarks.md, "Robust-loss variant"); it always resolves to that explicit name.
* ``fixmatch``: CE on labeled rows + lambda_u·L_p (hard pseudo-labels, γ = 0.95) on missing rows.
* ``sce``, ``gce``, ``ls``: symmetric CE (α = 0.1, β = 1, A = ln 1e-4), generalized CE (q = 0.7), label
  smoothing (δ = 0.9) on labeled rows; missing rows are masked out like ``baseline``.

Means: the labeled term is averaged over the labeled rows and the unlabeled term over all missing
rows (FixMatch-style), then the terms are added with their weights.

`resolve_loss(name, params, noisy_delta)` (defined without torch in `simgrasp.losses.spec`, with the
names and parameter defaults, and re-exported here) returns a `ResolvedLoss`: the registry entry that runs, what
was asked for, and every parameter with its default filled in (target variant, γ, ξ, λ1, λ2, δ, α1,
α2, and the baselines' own); training writes its `as_dict()` into RUN/config.json and results tables
print it (`ResolvedLoss.label`).
"""

from __future__ import annotations

import functools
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
from simgrasp.losses.spec import (  # the torch-free schema (names, parameters, resolve_loss), re-exported
    DEFAULT_ROBUST,
    PARAM_DEFAULTS,
    RECORD_FIELDS,
    ROBUST_DEFAULTS,
    ROBUST_VARIANTS,
    ResolvedLoss,
    resolve_loss,
)

__all__ = ["DEFAULT_ROBUST", "LOSSES", "PARAM_DEFAULTS", "RECORD_FIELDS", "ROBUST_DEFAULTS", "ROBUST_VARIANTS",
           "HeadLoss", "ResolvedLoss", "fixmatch_loss", "get_loss", "resolve_loss", "robust_loss"]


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
    loss.__wrapped__ = fn  # type: ignore[attr-defined]  # its parameters are the loss's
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
    target: str = "hard",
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
    unl, _ = unlabeled_loss(logits, gamma, xi, target=target, teacher_logits=teacher_logits,  # type: ignore[arg-type]  # target is validated by unlabeled_loss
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


def _robust_variant(target: str) -> HeadLoss:
    fn = functools.partial(robust_loss, target=target)
    fn.__doc__ = f"robust_loss with target={target!r} (docs/design.md §8)."
    return fn


LOSSES: dict[str, HeadLoss] = {
    "baseline": _labeled_only(cross_entropy),
    "robust": _robust_variant(ROBUST_VARIANTS[DEFAULT_ROBUST]),
    **{name: _robust_variant(t) for name, t in ROBUST_VARIANTS.items()},
    "fixmatch": fixmatch_loss,  # type: ignore[dict-item]  # fixmatch's parameters differ from HeadLoss's names; called by keyword
    "sce": _labeled_only(symmetric_cross_entropy),
    "gce": _labeled_only(generalized_cross_entropy),
    "ls": _labeled_only(label_smoothing_cross_entropy),
}

def get_loss(name: str) -> HeadLoss:
    """The registered loss `name` (an InputError lists the choices)."""
    try:
        return LOSSES[name]
    except KeyError:
        raise InputError(f"unknown loss {name!r}; choose one of {sorted(LOSSES)}") from None
