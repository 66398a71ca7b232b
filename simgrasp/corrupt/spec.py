"""The vocabulary of corruption models: their inputs, outputs, parameter specs and selection helpers.

This module owns what every corruption model reads and returns (numpy only), so that the model
functions (`simgrasp.corrupt.unit_models`, `simgrasp.corrupt.row_models`) and the registry
(`simgrasp.corrupt.models`) share one definition.

Two kinds of model (docs/design.md §7):

* *unit* models (the paper's `missing` and `noisy`, and the MAR models by object and by visibility)
  act on **ground-truth units**: one unit is one (grasp point, view) pair of the candidate grid with
  all its A x D (angle, depth) cells, failures, collisions and empty grasps included. They read a
  `CleanGrid` (grid sizes, which object each point is on, visibility) and return a `UnitObserved`:
  which units are hidden and which have their rotation and width scaled. They never see a score, so
  the selection is independent of every label by construction (MCAR).
* *row* models (everything beyond the paper that changes label values, and the old MNAR `missing-valid`)
  act on the rows of the label table (the valid cells): `CleanLabels` in, `Observed` out.

Scores are friction coefficients mu (GraspNet's semantics: smaller is a better grasp); NaN means "no mu
of the list succeeds" (a failure). A *success label* is a finite score.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from simgrasp.core.errors import InputError

DEFAULT_MAX_WIDTH = 0.10  # m, the gripper's largest opening (GripperGeometry.max_width, GraspNet's)
UNIT = "point-view"  # the ground-truth unit of unit models: (grasp point, view) with its A x D cells
ROW = "row"  # row models: one valid cell of the label table


# --- unit models -----------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CleanGrid:
    """What unit models may read of one scene: the unit grid (P grasp points x V views) and, per point,
    its object (`point_object_id` (P,)) and, for models that need it, whether a camera sees it."""

    n_points: int
    n_views: int
    point_object_id: np.ndarray  # (P,) int
    visible: np.ndarray | None = None  # (P,) bool

    def __post_init__(self) -> None:
        if self.point_object_id.shape != (self.n_points,):
            raise InputError(f"CleanGrid.point_object_id has shape {self.point_object_id.shape}, "
                             f"expected ({self.n_points},)")
        if self.visible is not None and self.visible.shape != (self.n_points,):
            raise InputError(f"CleanGrid.visible has shape {self.visible.shape}, expected ({self.n_points},)")

    @property
    def shape(self) -> tuple[int, int]:
        return (self.n_points, self.n_views)

    @property
    def n_units(self) -> int:
        return self.n_points * self.n_views


@dataclass(frozen=True, eq=False)
class UnitObserved:
    """A unit model's output, (P, V) bool each: `hidden` units are missing ground truth (every cell and
    every target they feed); `scaled` units have their rotation and width multiplied by the overlay's
    factor; `selected` = the units the model acted on (hidden or scaled)."""

    hidden: np.ndarray
    scaled: np.ndarray
    selected: np.ndarray


# --- row models ------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CleanLabels:
    """The clean label arrays of one scene that row models read (rows aligned with the label table).

    `score` is the clean score being corrupted (physical, analytic or hybrid); `score_analytic` is the
    analytic one (for `analytic-as-truth`); `visible` (bool per row: the grasp point is seen by some
    camera view) is filled by the driver only for models that need it.
    """

    object_id: np.ndarray  # (N,) int
    angle_index: np.ndarray  # (N,) int, angle value = angle_index * pi / n_angles
    width: np.ndarray  # (N,) float32, m
    score: np.ndarray  # (N,) float32, mu (NaN: failure)
    n_angles: int
    friction: tuple[float, ...] = ()  # the mu list `score` lives on (flips to success draw from it)
    max_width: float = DEFAULT_MAX_WIDTH
    score_analytic: np.ndarray | None = None  # (N,) float32
    visible: np.ndarray | None = None  # (N,) bool

    def __post_init__(self) -> None:
        n = len(self.object_id)
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray) and v.shape != (n,):
                raise InputError(f"CleanLabels.{f.name} has shape {v.shape}, expected ({n},)")
        if self.n_angles < 1:
            raise InputError(f"CleanLabels.n_angles = {self.n_angles}: must be >= 1")
        if n and (self.angle_index.min() < 0 or self.angle_index.max() >= self.n_angles):
            raise InputError(f"CleanLabels.angle_index must lie in [0, {self.n_angles - 1}]")
        object.__setattr__(self, "friction", tuple(float(m) for m in self.friction))

    def __len__(self) -> int:
        return len(self.object_id)


@dataclass(frozen=True, eq=False)
class Observed:
    """What the annotator would have recorded, row for row with the clean labels (row models).

    observed False: the row is unobserved (missing); its `angle_index` is -1 and `width` / `score` are
    NaN, and readers must use `observed`, not NaN, to tell missing rows (a NaN score is also a
    legitimate "failure" label). `selected`: the rows the model acted on (dropped or perturbed);
    `changed`: observed rows whose values differ from the clean ones (computed by `finalize`).
    `center_offset` (N,3) float32, m, world frame: observed grasp point minus clean one (None: zero).
    """

    observed: np.ndarray  # (N,) bool
    angle_index: np.ndarray  # (N,) int16
    width: np.ndarray  # (N,) float32
    score: np.ndarray  # (N,) float32
    selected: np.ndarray  # (N,) bool
    changed: np.ndarray | None = None  # (N,) bool
    center_offset: np.ndarray | None = None  # (N,3) float32


# --- parameters ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ParamSpec:
    """One model parameter: kind "float" in [low, high] (fractions and factors: [0, 1]) or "choice"."""

    name: str
    default: Any
    help: str
    kind: str = "float"
    low: float = 0.0
    high: float = 1.0
    choices: tuple[str, ...] = ()
    optional: bool = False  # None is allowed (and means what `help` says)

    def describe(self) -> str:
        rng = "{" + ", ".join(self.choices) + "}" if self.kind == "choice" else f"[{self.low:g}, {self.high:g}]"
        return f"{self.name} in {rng}{' or none' if self.optional else ''} (default {self.default}): {self.help}"

    def validate(self, model: str, value: Any) -> Any:
        """The value, parsed from a string if need be, or an InputError naming the parameter and its range."""
        where = f"corruption model {model!r}: parameter {self.name!r}"
        if isinstance(value, str) and self.optional and value.strip().lower() in ("none", "null", ""):
            value = None
        if value is None:
            if self.optional:
                return None
            raise InputError(f"{where} is required; {self.describe()}")
        if self.kind == "choice":
            if str(value) not in self.choices:
                raise InputError(f"{where} = {value!r}; allowed: {', '.join(self.choices)}")
            return str(value)
        if isinstance(value, bool):
            raise InputError(f"{where} = {value!r} is not a number; allowed range [{self.low:g}, {self.high:g}]")
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{where} = {value!r} is not a number; "
                             f"allowed range [{self.low:g}, {self.high:g}]") from None
        if not (math.isfinite(x) and self.low <= x <= self.high):
            raise InputError(f"{where} = {value!r} is outside the allowed range [{self.low:g}, {self.high:g}]")
        return x


SELECTION = ParamSpec("selection", "exact",
                      "exact: round(kappa*N) of the N units (or rows) per scene; bernoulli: each with prob. kappa",
                      kind="choice", choices=("exact", "bernoulli"))


def kappa_param(help: str, default: float | None = 0.5, optional: bool = False) -> ParamSpec:
    return ParamSpec("kappa", default, help, optional=optional)


@dataclass(frozen=True)
class ModelSpec:
    """A registered corruption model. `unit` is UNIT (reads a CleanGrid, returns a UnitObserved) or ROW
    (reads CleanLabels, returns Observed)."""

    name: str
    fn: Callable[..., Any]
    params: tuple[ParamSpec, ...]
    summary: str
    unit: str = ROW
    needs: tuple[str, ...] = ()  # extra inputs: "visible", "score_analytic"
    score_source: str | None = None  # the clean score it requires ("physical"), None: any
    paper: bool = False  # one of the paper's protocols (sections 5.1 / 5.2)
    param_index: dict[str, ParamSpec] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.unit not in (UNIT, ROW):
            raise InputError(f"model {self.name!r}: unit {self.unit!r}; use {UNIT!r} or {ROW!r}")
        object.__setattr__(self, "param_index", {p.name: p for p in self.params})

    def usage(self) -> str:
        kind = "per (point, view) unit" if self.unit == UNIT else "per label-table row"
        lines = [f"{self.name}: {self.summary} [{kind}]"]
        lines += [f"    {p.describe()}" for p in self.params] or ["    (no parameters)"]
        return "\n".join(lines)


# --- selection and angle helpers --------------------------------------------------------------------------


def select_rows(rng: np.random.Generator, n: int, kappa: float, selection: str = "exact") -> np.ndarray:
    """(n,) bool: a uniformly random subset, exactly round(kappa*n) items or Bernoulli(kappa) each."""
    if selection == "bernoulli":
        return rng.random(n) < kappa
    k = int(np.rint(kappa * n))
    mask = np.zeros(n, dtype=bool)
    if k:
        mask[rng.choice(n, size=k, replace=False)] = True
    return mask


def select_within(rng: np.random.Generator, pool: np.ndarray, kappa: float, selection: str) -> np.ndarray:
    """(N,) bool: a fraction kappa of the items where `pool` is True (exact count or Bernoulli)."""
    out = np.zeros(len(pool), dtype=bool)
    idx = np.flatnonzero(pool)
    out[idx[select_rows(rng, len(idx), kappa, selection)]] = True
    return out


def rebin_index(position: np.ndarray, n_angles: int) -> np.ndarray:
    """Nearest grid index of angles given in grid steps (angle / (pi / A)), ties to the larger angle; the
    grid is pi-periodic (a parallel jaw is symmetric under a half turn), so A wraps to 0."""
    return (np.floor(np.asarray(position, dtype=np.float64) + 0.5).astype(np.int64) % n_angles).astype(np.int16)


def rebin_angle(angle: np.ndarray, n_angles: int) -> np.ndarray:
    """Nearest grid index of in-plane angles in rad (see `rebin_index`)."""
    return rebin_index(np.asarray(angle, dtype=np.float64) / (np.pi / n_angles), n_angles)


def scaled_angle_index(angle_index: np.ndarray, factor: float, n_angles: int) -> np.ndarray:
    """The paper's noisy rotation: angle index a (angle a*pi/A) multiplied by `factor` and re-binned
    (index floor(factor*a + 1/2), computed on the index so that ties do not depend on float rounding)."""
    return rebin_index(factor * np.asarray(angle_index, dtype=np.float64), n_angles)


def scaled_width(width: np.ndarray, factor: float, max_width: float = DEFAULT_MAX_WIDTH) -> np.ndarray:
    """The paper's noisy width: width * factor, clipped to [0, max_width] (float32, m)."""
    return np.clip(factor * np.asarray(width, dtype=np.float64), 0.0, max_width).astype(np.float32)
