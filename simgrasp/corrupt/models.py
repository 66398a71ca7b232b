"""The registry of corruption models, their typed choices, and the functions that validate and run them.

This module owns `MODELS` (name -> `ModelSpec`: function, parameter specs, unit kind, extra inputs),
one frozen dataclass per model whose fields are its parameters (`CorruptionModel`, the choice a
`CorruptConfig` holds), and the entry points: `resolve_params` validates user parameters against a spec
and fills defaults; `apply_unit_model` runs a unit model on a scene's `CleanGrid`; `apply_model` runs a row model on a
scene's `CleanLabels` and fills `Observed.changed` (`finalize`). It reads and writes nothing: the dataset
driver (`simgrasp.corrupt.dataset`) feeds it one scene at a time and writes what it returns as an
overlay (`simgrasp.io.overlays`). The model maths live in `unit_models` (the paper's protocols and the
MAR models) and `row_models` (label-value noise and the old MNAR `missing-valid`); docs/design.md §7
lists them.

Selection. Models that corrupt "a fraction kappa" select an exact count by default: `round(kappa * N)`
of the N units (or rows) per scene, drawn uniformly without replacement (`selection="exact"`), so the
achieved ratio of a scene is within 1/(2N) of kappa and the selection depends on nothing but N.
`selection="bernoulli"` selects each independently with probability kappa. kappa = 0 is the identity.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Literal

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.corrupt import row_models as R
from simgrasp.corrupt import unit_models as U
from simgrasp.corrupt.spec import (
    DEFAULT_MAX_WIDTH,
    ROW,
    SELECTION,
    UNIT,
    CleanGrid,
    CleanLabels,
    ModelSpec,
    Observed,
    ParamSpec,
    UnitObserved,
    kappa_param,
    rebin_angle,
    rebin_index,
    select_rows,
)

__all__ = ["DEFAULT_MAX_WIDTH", "MODELS", "MODEL_CHOICES", "ROW", "UNIT", "CleanGrid", "CleanLabels", "CorruptionModel",
           "ModelSpec", "Observed", "ParamSpec", "UnitObserved", "apply_model", "apply_unit_model",
           "corruption_model", "finalize", "get_model", "rebin_angle", "rebin_index", "resolve_params",
           "select_rows"]

FACTOR = ParamSpec("factor", 0.5, "factor multiplying rotation and width (the paper's epsilon)")

MODELS: dict[str, ModelSpec] = {m.name: m for m in (
    ModelSpec("missing", U.missing,
              (kappa_param("fraction of (point, view) ground-truth units made unobserved (the paper's kappa1)"),
               SELECTION),
              "paper 5.1, missing completely at random over every grasp of the grid", unit=UNIT, paper=True),
    ModelSpec("noisy", U.noisy,
              (kappa_param("fraction of (point, view) units whose rotation and width are scaled (kappa2)"),
               FACTOR, SELECTION),
              "paper 5.2, rotation and width targets of a fraction kappa multiplied by factor; scores stay",
              unit=UNIT, paper=True),
    ModelSpec("missing-object", U.missing_object,
              (kappa_param("fraction of the scene's objects left unannotated"), SELECTION),
              "missing at random by object: whole objects unannotated", unit=UNIT),
    ModelSpec("missing-visibility", U.missing_visibility,
              (kappa_param("fraction of units hidden, invisible grasp points first (none: exactly the invisible "
                           "points' units)", default=None, optional=True),
               ParamSpec("tolerance", 0.01, "m: a point is seen by a view if |depth at its pixel - its depth| <= this",
                         high=0.1)),
              "missing at random by camera visibility", unit=UNIT, needs=("visible",)),
    ModelSpec("missing-valid", R.missing_valid,
              (kappa_param("fraction of the valid cells (label-table rows) made unobserved"), SELECTION),
              "MNAR (the pre-schema-2 'missing'): only valid cells can be hidden; never a default"),
    ModelSpec("noisy-cells", R.noisy_cells,
              (kappa_param("fraction of label-table rows scaled"), FACTOR, SELECTION),
              "rows moved to the scaled angle's cell (the pre-schema-2 'noisy'; scores change)"),
    ModelSpec("missing-best", R.missing_best, (kappa_param("fraction of each object's labels dropped, worst first"),),
              "missing not at random: only each object's best-scoring grasps annotated"),
    ModelSpec("flip-symmetric", R.flip_symmetric, (kappa_param("fraction of success labels flipped", default=0.2),
                                                   R.SUCCESS_SCORE, SELECTION),
              "symmetric flips of success labels"),
    ModelSpec("flip-asymmetric", R.flip_asymmetric,
              (ParamSpec("kappa_pos", 0.2, "fraction of successes turned to failures"),
               ParamSpec("kappa_neg", 0.0, "fraction of failures turned to successes"), R.SUCCESS_SCORE, SELECTION),
              "asymmetric flips of success labels"),
    ModelSpec("gaussian", R.gaussian,
              (kappa_param("fraction of labels perturbed", default=1.0),
               ParamSpec("sigma_width", 0.005, "m, std of width noise", high=0.1),
               ParamSpec("sigma_angle", 0.1, "rad, std of in-plane angle noise", high=math.pi),
               ParamSpec("sigma_center", 0.0, "m, std of grasp-centre noise per axis", high=0.1), SELECTION),
              "Gaussian noise on width, angle and grasp centre"),
    ModelSpec("analytic-as-truth", R.analytic_as_truth, (),
              "observed scores are the analytic ones, clean ones physical", needs=("score_analytic",),
              score_source="physical"),
)}


def get_model(name: str) -> ModelSpec:
    """The registered model, or an InputError listing the known names."""
    spec = MODELS.get(name)
    if spec is None:
        raise InputError(f"unknown corruption model {name!r}; known models: {', '.join(MODELS)}")
    return spec


def resolve_params(name: str, params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Validated parameters of model `name` with defaults filled in (strings are parsed)."""
    spec = get_model(name)
    params = dict(params or {})
    unknown = sorted(set(params) - set(spec.param_index))
    if unknown:
        known = ", ".join(spec.param_index) or "none"
        raise InputError(f"corruption model {name!r}: unknown parameter {unknown[0]!r}; its parameters: {known}")
    return {p.name: p.validate(name, params.get(p.name, p.default)) for p in spec.params}


def apply_unit_model(name: str, grid: CleanGrid, rng: np.random.Generator,
                     params: Mapping[str, Any] | None = None) -> UnitObserved:
    """Validate `params` and run unit model `name` on one scene's grid."""
    spec = get_model(name)
    if spec.unit != UNIT:
        raise InputError(f"corruption model {name!r} acts on label-table rows; use apply_model")
    obs = spec.fn(grid, rng, resolve_params(name, params))
    if obs.hidden.shape != grid.shape or obs.scaled.shape != grid.shape:
        raise InputError(f"corruption model {name!r} returned masks of shape {obs.hidden.shape}, expected {grid.shape}")
    return obs


def apply_model(name: str, labels: CleanLabels, rng: np.random.Generator,
                params: Mapping[str, Any] | None = None) -> Observed:
    """Validate `params`, run row model `name` on one scene's labels and fill `Observed.changed`."""
    spec = get_model(name)
    if spec.unit != ROW:
        raise InputError(f"corruption model {name!r} acts on (point, view) units; use apply_unit_model")
    return finalize(labels, spec.fn(labels, rng, resolve_params(name, params)))


def finalize(labels: CleanLabels, obs: Observed) -> Observed:
    """Missing rows get their sentinels (-1, NaN) and `changed` is computed from the values."""
    o = obs.observed
    angle = np.where(o, obs.angle_index, -1).astype(np.int16)
    width = np.where(o, obs.width, np.nan).astype(np.float32)
    score = np.where(o, obs.score, np.nan).astype(np.float32)
    same_score = (obs.score == labels.score) | (np.isnan(obs.score) & np.isnan(labels.score))
    diff = (obs.angle_index != labels.angle_index) | (obs.width != labels.width) | ~same_score
    if obs.center_offset is not None:
        diff |= np.any(obs.center_offset != 0, axis=1)
    return Observed(observed=o.astype(bool), angle_index=angle, width=width, score=score,
                    selected=obs.selected.astype(bool), changed=o & diff, center_offset=obs.center_offset)


# --- typed choices ---------------------------------------------------------------------------------------
# One frozen dataclass per registered model, its fields the model's parameters with the spec's defaults
# (tests/unit/corrupt check fields and defaults against MODELS); `params()` validates them against the
# spec. The command line makes each a subcommand named after the class (`MissingVisibility` ->
# `missing-visibility`): `simgrasp corrupt DATA --name N noisy --kappa 0.3 --factor 0.5`.

Selection = Literal["exact", "bernoulli"]
SuccessScore = Literal["random", "max"]


@dataclass(frozen=True)
class _Model:
    """Base of the model choices: `kind` is the registered model's name."""

    kind: ClassVar[str]

    def params(self) -> dict[str, Any]:
        """The parameters validated against the model's spec (an InputError names a bad one)."""
        return resolve_params(self.kind, {f.name: getattr(self, f.name) for f in fields(self)})


@dataclass(frozen=True)
class Missing(_Model):
    """paper 5.1: missing completely at random over every (point, view) unit of the grid"""

    kind: ClassVar[str] = "missing"
    kappa: float = 0.5
    """fraction of (point, view) ground-truth units made unobserved (the paper's kappa1), in [0, 1]"""
    selection: Selection = "exact"
    """exact: round(kappa*N) of the N units per scene; bernoulli: each with probability kappa"""


@dataclass(frozen=True)
class Noisy(_Model):
    """paper 5.2: rotation and width targets of a fraction kappa of the units multiplied by factor"""

    kind: ClassVar[str] = "noisy"
    kappa: float = 0.5
    """fraction of (point, view) units whose rotation and width are scaled (kappa2), in [0, 1]"""
    factor: float = 0.5
    """factor multiplying rotation and width (the paper's epsilon), in [0, 1]"""
    selection: Selection = "exact"
    """exact: round(kappa*N) of the N units per scene; bernoulli: each with probability kappa"""


@dataclass(frozen=True)
class MissingObject(_Model):
    """missing at random by object: whole objects unannotated"""

    kind: ClassVar[str] = "missing-object"
    kappa: float = 0.5
    """fraction of the scene's objects left unannotated, in [0, 1]"""
    selection: Selection = "exact"
    """exact: round(kappa*N) of the N objects per scene; bernoulli: each with probability kappa"""


@dataclass(frozen=True)
class MissingVisibility(_Model):
    """missing at random by camera visibility"""

    kind: ClassVar[str] = "missing-visibility"
    kappa: float | None = None
    """fraction of units hidden, invisible grasp points first (None: exactly the invisible points' units)"""
    tolerance: float = 0.01
    """m: a point is seen by a view if |depth at its pixel - its depth| <= this, in [0, 0.1]"""


@dataclass(frozen=True)
class MissingValid(_Model):
    """MNAR (the pre-schema-2 'missing'): only valid cells (label-table rows) can be hidden"""

    kind: ClassVar[str] = "missing-valid"
    kappa: float = 0.5
    """fraction of the valid cells (label-table rows) made unobserved, in [0, 1]"""
    selection: Selection = "exact"
    """exact: round(kappa*N) of the N rows per scene; bernoulli: each with probability kappa"""


@dataclass(frozen=True)
class NoisyCells(_Model):
    """rows moved to the scaled angle's cell (the pre-schema-2 'noisy'; scores change)"""

    kind: ClassVar[str] = "noisy-cells"
    kappa: float = 0.5
    """fraction of label-table rows scaled, in [0, 1]"""
    factor: float = 0.5
    """factor multiplying rotation and width (the paper's epsilon), in [0, 1]"""
    selection: Selection = "exact"
    """exact: round(kappa*N) of the N rows per scene; bernoulli: each with probability kappa"""


@dataclass(frozen=True)
class MissingBest(_Model):
    """missing not at random: only each object's best-scoring grasps annotated"""

    kind: ClassVar[str] = "missing-best"
    kappa: float = 0.5
    """fraction of each object's labels dropped, worst first, in [0, 1]"""


@dataclass(frozen=True)
class FlipSymmetric(_Model):
    """symmetric flips of success labels"""

    kind: ClassVar[str] = "flip-symmetric"
    kappa: float = 0.2
    """fraction of success labels flipped, in [0, 1]"""
    success_score: SuccessScore = "random"
    """mu given to a failure flipped to success: random (uniform from the list) or max (weakest)"""
    selection: Selection = "exact"
    """exact: round(kappa*N) of the N rows per scene; bernoulli: each with probability kappa"""


@dataclass(frozen=True)
class FlipAsymmetric(_Model):
    """asymmetric flips of success labels"""

    kind: ClassVar[str] = "flip-asymmetric"
    kappa_pos: float = 0.2
    """fraction of successes turned to failures, in [0, 1]"""
    kappa_neg: float = 0.0
    """fraction of failures turned to successes, in [0, 1]"""
    success_score: SuccessScore = "random"
    """mu given to a failure flipped to success: random (uniform from the list) or max (weakest)"""
    selection: Selection = "exact"
    """exact: round(kappa*N) of the N rows per scene; bernoulli: each with probability kappa"""


@dataclass(frozen=True)
class Gaussian(_Model):
    """Gaussian noise on width, angle and grasp centre"""

    kind: ClassVar[str] = "gaussian"
    kappa: float = 1.0
    """fraction of labels perturbed, in [0, 1]"""
    sigma_width: float = 0.005
    """m, std of width noise, in [0, 0.1]"""
    sigma_angle: float = 0.1
    """rad, std of in-plane angle noise, in [0, pi]"""
    sigma_center: float = 0.0
    """m, std of grasp-centre noise per axis, in [0, 0.1]"""
    selection: Selection = "exact"
    """exact: round(kappa*N) of the N rows per scene; bernoulli: each with probability kappa"""


@dataclass(frozen=True)
class AnalyticAsTruth(_Model):
    """observed scores are the analytic ones, clean ones physical"""

    kind: ClassVar[str] = "analytic-as-truth"


CorruptionModel = (Missing | Noisy | MissingObject | MissingVisibility | MissingValid | NoisyCells | MissingBest
                   | FlipSymmetric | FlipAsymmetric | Gaussian | AnalyticAsTruth)
MODEL_CHOICES: dict[str, type[_Model]] = {c.kind: c for c in (
    Missing, Noisy, MissingObject, MissingVisibility, MissingValid, NoisyCells, MissingBest, FlipSymmetric,
    FlipAsymmetric, Gaussian, AnalyticAsTruth)}


def corruption_model(kind: str, **params: Any) -> CorruptionModel:
    """The choice of registered model `kind` with `params` (e.g. `corruption_model("missing", kappa=0.5)`);
    an InputError names an unknown model or parameter."""
    get_model(kind)
    cls = MODEL_CHOICES[kind]
    names = [f.name for f in fields(cls)]
    unknown = sorted(set(params) - set(names))
    if unknown:
        raise InputError(f"corruption model {kind!r}: unknown parameter {unknown[0]!r}; its parameters: "
                         f"{', '.join(names) or 'none'}")
    return cls(**params)  # type: ignore[return-value]  # every MODEL_CHOICES value is a CorruptionModel member
