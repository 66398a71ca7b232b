"""Layer 5: the robust losses of "Robust Loss Functions for Object Grasping under Limited Ground Truth"
and reference baselines (pure torch, on logits; never imports mujoco).

Paper losses (`robust`): `soft_pseudo_targets` (Eq. 1), `missing_label_loss` (L_m = λ1·L_w + λ2·L_u,
L_u = Eq. 2), `label_smoothing_targets` and `noisy_label_loss` (Eq. 3). Baselines (`baselines`):
cross entropy, hard pseudo-labels / FixMatch, symmetric CE, generalized CE, label smoothing.
`EMATeacher` serves the "teacher" target variant; `LOSSES` maps names to one calling convention and
`resolve_loss` turns a name (``robust`` -> the chosen variant) into the record a run writes.

`simgrasp.losses.spec` is the torch-free part: the loss names, their parameters and defaults, and the
typed loss choices (`LossChoice`) a training config holds. This package imports torch only when one of
the torch names below is first used, so the command line can check a loss without loading torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from simgrasp.runtime.lazy import lazy_attributes

if TYPE_CHECKING:
    from simgrasp.losses.baselines import (
        cross_entropy,
        generalized_cross_entropy,
        hard_pseudo_label_loss,
        label_smoothing_cross_entropy,
        symmetric_cross_entropy,
    )
    from simgrasp.losses.registry import (
        DEFAULT_ROBUST,
        LOSSES,
        ROBUST_VARIANTS,
        ResolvedLoss,
        fixmatch_loss,
        get_loss,
        resolve_loss,
        robust_loss,
    )
    from simgrasp.losses.robust import (
        PSEUDO_TARGETS,
        MissingLabelComponents,
        confident_rows,
        label_smoothing_targets,
        missing_label_loss,
        noisy_label_loss,
        reverse_cross_entropy_smoothed,
        soft_pseudo_targets,
        unlabeled_loss,
    )
    from simgrasp.losses.teacher import EMATeacher

# Each public name and the module that defines it, imported on first use (PEP 562).
_WHERE = {
    **dict.fromkeys(("cross_entropy", "generalized_cross_entropy", "hard_pseudo_label_loss",
                     "label_smoothing_cross_entropy", "symmetric_cross_entropy"), "baselines"),
    **dict.fromkeys(("DEFAULT_ROBUST", "LOSSES", "ROBUST_VARIANTS", "ResolvedLoss", "fixmatch_loss", "get_loss",
                     "resolve_loss", "robust_loss"), "registry"),
    **dict.fromkeys(("PSEUDO_TARGETS", "MissingLabelComponents", "confident_rows", "label_smoothing_targets",
                     "missing_label_loss", "noisy_label_loss", "reverse_cross_entropy_smoothed",
                     "soft_pseudo_targets", "unlabeled_loss"), "robust"),
    "EMATeacher": "teacher",
}

__getattr__ = lazy_attributes(__name__, _WHERE)


__all__ = [
    "DEFAULT_ROBUST",
    "LOSSES",
    "PSEUDO_TARGETS",
    "ROBUST_VARIANTS",
    "EMATeacher",
    "MissingLabelComponents",
    "ResolvedLoss",
    "confident_rows",
    "cross_entropy",
    "fixmatch_loss",
    "generalized_cross_entropy",
    "get_loss",
    "hard_pseudo_label_loss",
    "label_smoothing_cross_entropy",
    "label_smoothing_targets",
    "missing_label_loss",
    "noisy_label_loss",
    "resolve_loss",
    "reverse_cross_entropy_smoothed",
    "robust_loss",
    "soft_pseudo_targets",
    "symmetric_cross_entropy",
    "unlabeled_loss",
]
