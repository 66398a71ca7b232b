"""Named losses with one calling convention, and the resolution of a loss name to its full record.

Owns `LOSSES`: name → callable ``loss(logits (N, C), labels (N,) long, **params) -> scalar`` where a
label of −1 marks a missing label. Every entry also accepts ``mask`` ((N,) bool, False = padding or
"not supervised here": the row is ignored entirely) and ``reduction`` ("mean" default, "sum",
"none" = per-row (N,) with ignored rows 0). How each treats missing labels (−1):

* ``baseline``: cross entropy on labeled rows; missing rows are masked out (GraspNet's loss with the
  missing label simply absent).
* ``robust-paper``, ``robust-hard``, ``robust-teacher``: the paper's L_m = λ1·L_w + λ2·L_u (Eq. (2))
  with the three readings of its soft pseudo-target ŝ (DESIGN section 8): ŝ from the student's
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

`resolve_loss(name, params, noisy_delta)` returns a `ResolvedLoss`: the registry entry that runs, what
was asked for, and every parameter with its default filled in (target variant, γ, ξ, λ1, λ2, δ, α1,
α2, and the baselines' own); training writes its `as_dict()` into RUN/config.json and results tables
print it (`ResolvedLoss.label`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import torch

from simgrasp.core.errors import InputError
from simgrasp.losses._common import check_labels, check_logits, check_mask, check_reduction
from simgrasp.losses.baselines import (
    SCE_LOG_CLAMP,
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


ROBUST_VARIANTS = {"robust-paper": "paper", "robust-hard": "hard", "robust-teacher": "teacher"}
# Chosen from measurements (docs/benchmarks.md, "Robust-loss variant"); `--loss robust` resolves to it.
DEFAULT_ROBUST = "robust-hard"


def _robust_variant(target: str) -> HeadLoss:
    fn = functools.partial(robust_loss, target=target)
    fn.__doc__ = f"robust_loss with target={target!r} (DESIGN section 8)."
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

# Every parameter each loss family takes, with its default (the record lists all of them). γ = 0.95 is
# FixMatch's (the paper gives none). ξ: 0.9 for the paper and teacher readings; 0.99 for the smoothed
# hard pseudo-label, whose target puts ξ on the argmax: with ξ < γ it pulls every confident row below its
# own γ mask (docs/benchmarks.md, "Robust-loss variant").
ROBUST_DEFAULTS = {"gamma": 0.95, "xi": 0.9, "lambda1": 1.0, "lambda2": 1.0, "alpha1": 1.0, "alpha2": 1.0}
PARAM_DEFAULTS: dict[str, dict[str, Any]] = {
    "baseline": {},
    "fixmatch": {"gamma": 0.95, "lambda_u": 1.0},
    "sce": {"alpha": 0.1, "beta": 1.0, "log_clamp": SCE_LOG_CLAMP},
    "gce": {"q": 0.7},
    "ls": {"delta": 0.9},
    "robust-paper": dict(ROBUST_DEFAULTS),
    "robust-hard": {**ROBUST_DEFAULTS, "xi": 0.99},
    "robust-teacher": dict(ROBUST_DEFAULTS),
}
RECORD_FIELDS = ("target", "gamma", "xi", "lambda1", "lambda2", "delta", "alpha1", "alpha2")


@dataclass(frozen=True)
class ResolvedLoss:
    """A loss name resolved: `name` is the registry entry that runs, `requested` what was asked for,
    `params` every parameter passed to every head (defaults filled, sorted), `delta` the noisy-label δ
    applied to the OperationNet heads (robust variants only; None: L_n off)."""

    name: str
    requested: str
    params: tuple[tuple[str, Any], ...]
    delta: float | None = None

    @property
    def family(self) -> str:
        return "robust" if self.name in ROBUST_VARIANTS else self.name

    @property
    def target(self) -> str | None:
        return ROBUST_VARIANTS.get(self.name)

    def as_dict(self) -> dict[str, Any]:
        """The record written with a run: loss, family, requested, target variant, γ, ξ, λ1, λ2, δ, α1, α2
        (None where the loss has no such parameter) and every parameter ("params")."""
        p = dict(self.params)
        rec: dict[str, Any] = {"loss": self.name, "family": self.family, "requested": self.requested}
        for k in RECORD_FIELDS:
            rec[k] = self.target if k == "target" else (self.delta if k == "delta" and self.family == "robust"
                                                        else p.get(k))
        rec["params"] = p
        return rec

    def label(self) -> str:
        """One line for results tables, e.g. "robust-hard (gamma 0.95, xi 0.99, lambda 1/1, delta -, alpha 1/1)"."""
        r = self.as_dict()
        if self.family != "robust":
            inner = ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in r["params"].items())
            return f"{self.name} ({inner})" if inner else self.name
        d = "-" if self.delta is None else f"{self.delta:g}"
        return (f"{self.name} (gamma {r['gamma']:g}, xi {r['xi']:g}, lambda {r['lambda1']:g}/{r['lambda2']:g}, "
                f"delta {d}, alpha {r['alpha1']:g}/{r['alpha2']:g})")


def resolve_loss(name: str, params: Mapping[str, Any] | None = None, noisy_delta: float | None = None
                 ) -> ResolvedLoss:
    """The `ResolvedLoss` of loss `name` with `params` (defaults filled in; an InputError names a bad name
    or parameter). "robust" resolves to `DEFAULT_ROBUST`, or with params target=T to "robust-T".
    `noisy_delta` (the paper's L_n on OperationNet) is allowed for the robust variants only."""
    params = dict(params or {})
    requested = name
    if name == "robust":
        name = f"robust-{params.pop('target')}" if "target" in params else DEFAULT_ROBUST
    elif name in ROBUST_VARIANTS and "target" in params and params.pop("target") != ROBUST_VARIANTS[name]:
        raise InputError(f"loss {name!r} fixes target={ROBUST_VARIANTS[name]!r}; drop the target parameter or "
                         f"use loss robust-<target>")
    if name not in PARAM_DEFAULTS:
        raise InputError(f"unknown loss {requested!r}; choose one of {sorted(LOSSES)} "
                         f"(robust targets: {', '.join(ROBUST_VARIANTS.values())})")
    defaults = PARAM_DEFAULTS[name]
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise InputError(f"loss {name!r} has no parameter {unknown[0]!r}; its parameters: "
                         f"{', '.join(defaults) or 'none'}")
    for key, value in params.items():  # checked when a config is made, before any data is read
        default = defaults[key]
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            try:
                float(value)
                ok = not isinstance(value, bool)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise InputError(f"--loss-param {key}={value!r}: loss {name!r} takes a number for {key!r}")
        if isinstance(default, str) and not isinstance(value, str):
            raise InputError(f"--loss-param {key}={value!r}: loss {name!r} takes a name for {key!r}")
    if noisy_delta is not None and name not in ROBUST_VARIANTS:
        raise InputError(f"noisy_delta applies the paper's L_n, which belongs to the robust losses; got {name!r}")
    full = {k: (float(params[k]) if isinstance(v, float) else params[k]) if k in params else v
            for k, v in defaults.items()}
    return ResolvedLoss(name=name, requested=requested, params=tuple(sorted(full.items())),
                        delta=None if noisy_delta is None else float(noisy_delta))




def get_loss(name: str) -> HeadLoss:
    """The registered loss `name` (an InputError lists the choices)."""
    try:
        return LOSSES[name]
    except KeyError:
        raise InputError(f"unknown loss {name!r}; choose one of {sorted(LOSSES)}") from None
