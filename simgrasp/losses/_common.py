"""Shared plumbing of the loss functions: input checks, masks and reductions.

Owns the rules every loss in `simgrasp.losses` follows: logits are (N, C) with C >= 2, labels are
(N,) integers, masks are (N,) booleans (True = the sample takes part), and reductions are
``"mean"`` (over the samples that take part, the default), ``"sum"`` or ``"none"`` (per sample, with
excluded samples set to 0).
"""

from __future__ import annotations

import math

import torch

from simgrasp.core.errors import InputError

REDUCTIONS = ("mean", "sum", "none")


def check_logits(logits: torch.Tensor, name: str = "logits") -> int:
    """Validate (N, C) logits and return C."""
    if not isinstance(logits, torch.Tensor):
        raise InputError(f"{name} must be a torch.Tensor, got {type(logits).__name__}")
    if logits.dim() != 2:
        raise InputError(f"{name} must have shape (N, C), got {tuple(logits.shape)}; flatten leading dims")
    if logits.shape[1] < 2:
        raise InputError(f"{name} has C={logits.shape[1]} classes; these losses need C >= 2")
    if not logits.is_floating_point():
        raise InputError(f"{name} must be a floating tensor, got {logits.dtype}")
    return int(logits.shape[1])


def check_labels(labels: torch.Tensor, n: int, num_classes: int, name: str = "labels",
                 allow_missing: bool = False) -> None:
    """Validate (N,) integer labels in [0, C) (or -1 for missing when `allow_missing`)."""
    if not isinstance(labels, torch.Tensor) or labels.dtype not in (torch.int64, torch.int32, torch.int16,
                                                                    torch.int8, torch.uint8):
        raise InputError(f"{name} must be an integer torch.Tensor (long), got "
                         f"{getattr(labels, 'dtype', type(labels).__name__)}")
    if labels.shape != (n,):
        raise InputError(f"{name} has shape {tuple(labels.shape)}, expected ({n},) to match the logits")
    if labels.numel():
        lo = -1 if allow_missing else 0
        if int(labels.min()) < lo or int(labels.max()) >= num_classes:
            raise InputError(f"{name} must lie in [{lo}, {num_classes}); got range "
                             f"[{int(labels.min())}, {int(labels.max())}]"
                             + (" (-1 marks a missing label)" if allow_missing else ""))


def check_mask(mask: torch.Tensor | None, n: int, device: torch.device, name: str = "mask") -> torch.Tensor:
    """A boolean (N,) mask; None means every sample takes part."""
    if mask is None:
        return torch.ones(n, dtype=torch.bool, device=device)
    if not isinstance(mask, torch.Tensor) or mask.shape != (n,):
        raise InputError(f"{name} must be a (N,)={n} tensor, got {tuple(getattr(mask, 'shape', ()))}")
    return mask.to(device=device, dtype=torch.bool)


def check_reduction(reduction: str) -> None:
    if reduction not in REDUCTIONS:
        raise InputError(f"reduction={reduction!r}; choose one of {REDUCTIONS}")


def check_unit_interval(value: float, name: str, *, open_low: bool = False, open_high: bool = False) -> float:
    """Validate a constant in [0, 1] (ends optionally open) and return it as float."""
    v = float(value)
    bad_low = v <= 0.0 if open_low else v < 0.0
    bad_high = v >= 1.0 if open_high else v > 1.0
    if bad_low or bad_high or math.isnan(v):
        lo = "(" if open_low else "["
        hi = ")" if open_high else "]"
        raise InputError(f"{name}={value} must lie in {lo}0, 1{hi}")
    return v


def masked_logits(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """`logits` with the rows outside `mask` replaced by zeros (their gradient is exactly zero).

    Every loss applies this to its inputs before computing per-sample terms. Zeroing only the per-sample
    losses (`reduce`) keeps an inf/NaN of an excluded row out of the value, but not out of the gradient:
    the chain rule multiplies the zero upstream gradient by that row's non-finite local derivative
    (0 * NaN = NaN), and the NaN reaches every shared weight of the network.
    """
    return torch.where(mask[:, None], logits, torch.zeros((), dtype=logits.dtype, device=logits.device))


def reduce(per_sample: torch.Tensor, mask: torch.Tensor, reduction: str,
           denominator: torch.Tensor | float | None = None) -> torch.Tensor:
    """Reduce per-sample losses over the masked samples.

    Excluded samples are zeroed with `torch.where` (not multiplied), so an inf/NaN in an excluded
    sample never leaks into the result. Its gradient is kept finite only if the inputs of excluded rows
    were made finite first (`masked_logits`, which every loss here applies). `denominator` overrides the
    count used by ``"mean"`` (FixMatch-style means divide by all unlabeled samples, not just the confident
    ones). An empty selection gives 0 (still attached to the graph) rather than NaN.
    """
    check_reduction(reduction)
    zero = torch.zeros((), dtype=per_sample.dtype, device=per_sample.device)
    masked = torch.where(mask, per_sample, zero)
    if reduction == "none":
        return masked
    total = masked.sum()
    if reduction == "sum":
        return total
    count = mask.sum() if denominator is None else denominator
    count = torch.as_tensor(count, dtype=per_sample.dtype, device=per_sample.device)
    return total / count.clamp(min=1.0)
