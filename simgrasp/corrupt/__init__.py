"""Layer 5: corruption overlays of a labelled dataset (missing and noisy ground truth, docs/design.md §7).

`models` holds the registry `MODELS` of pure corruption functions: unit models over (grasp point, view)
ground-truth units (`unit_models`: the paper's missing and noisy, MAR by object / visibility) and row
models over label-table rows (`row_models`); `dataset.corrupt_scene` corrupts and writes one scene of an
overlay (format: `simgrasp.io.overlays`; the corrupt stage, `simgrasp.stages.corrupt`, runs it over a
dataset); `stats.corruption_stats` measures an overlay against its clean labels and
`unit_stats` checks the invariants. Generation side: never imports torch (or mujoco).
"""

from simgrasp.corrupt.dataset import CorruptConfig
from simgrasp.corrupt.models import (
    MODEL_CHOICES,
    MODELS,
    CleanGrid,
    CleanLabels,
    CorruptionModel,
    Observed,
    UnitObserved,
    apply_model,
    apply_unit_model,
    corruption_model,
    get_model,
    resolve_params,
)
from simgrasp.corrupt.stats import corruption_stats, format_corruption_stats
from simgrasp.io.overlays import ObservedLabels, UnitMasks, observed_labels, unit_masks

__all__ = ["MODELS", "MODEL_CHOICES", "CleanGrid", "CleanLabels", "CorruptConfig", "CorruptionModel", "Observed",
           "ObservedLabels", "UnitMasks", "UnitObserved", "apply_model", "apply_unit_model", "corruption_model",
           "corruption_stats", "format_corruption_stats", "get_model", "observed_labels", "resolve_params",
           "unit_masks"]
