"""The loss vocabulary without torch: every loss name, each one's parameters with their defaults,
`resolve_loss`, which turns a name and parameters into the record a run writes (`ResolvedLoss`), and the
typed loss choices: one frozen dataclass per loss with its own fields (`LossChoice`; the command line
makes each a subcommand, `simgrasp train DATA --out RUN robust-paper --gamma 0.9`). The losses
themselves are `simgrasp.losses` (torch); keeping their schema here lets a command check a loss at once,
before torch is even imported."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from simgrasp.core.errors import InputError

ROBUST_VARIANTS = {"robust-paper": "paper", "robust-hard": "hard", "robust-teacher": "teacher"}
# Chosen from measurements (docs/benchmarks.md, "Robust-loss variant"); `simgrasp train ... robust` resolves to it.
DEFAULT_ROBUST = "robust-hard"


# SCE's A (the value of log 0 in RCE). The paper's text says "A = -4"; its reference implementation
# (SCELoss-Reproduce) clamps the one-hot label to [1e-4, 1] before the natural log, i.e. A = ln 1e-4 =
# -9.21 (the -4 is the base-10 exponent). The published alpha = 0.1, beta = 1.0 were tuned with that
# code, so the default follows the code; pass log_clamp=-4.0 for the text's value.
SCE_LOG_CLAMP = math.log(1e-4)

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


# `simgrasp.losses.LOSSES` has exactly these keys (tests/unit/losses).
LOSS_NAMES = ("baseline", "robust", *ROBUST_VARIANTS, "fixmatch", "sce", "gce", "ls")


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
        raise InputError(f"unknown loss {requested!r}; choose one of {sorted(LOSS_NAMES)} "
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
                ok = not isinstance(value, bool) and math.isfinite(float(value))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise InputError(f"loss {name!r}: {key} = {value!r}; give a number for {key!r} "
                                 "(finite: no nan or inf)")
        if isinstance(default, str) and not isinstance(value, str):
            raise InputError(f"loss {name!r}: {key} = {value!r}; give a name for {key!r}")
    if noisy_delta is not None and name not in ROBUST_VARIANTS:
        raise InputError(f"noisy_delta applies the paper's L_n, which belongs to the robust losses; got {name!r}")
    full = {k: (float(params[k]) if isinstance(v, float) else params[k]) if k in params else v
            for k, v in defaults.items()}
    return ResolvedLoss(name=name, requested=requested, params=tuple(sorted(full.items())),
                        delta=None if noisy_delta is None else float(noisy_delta))


# --- typed choices ---------------------------------------------------------------------------------------
# Each choice's defaults are PARAM_DEFAULTS' (tests/unit/losses checks them), so a choice resolves to the
# same record as its name with no parameters.


@dataclass(frozen=True)
class _LossChoice:
    """Base of the loss choices: `kind` is the loss name, `resolve()` its `ResolvedLoss`."""

    kind: ClassVar[str]

    def params(self) -> dict[str, Any]:
        """The loss parameters (every field but noisy_delta)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "noisy_delta"}

    def resolve(self) -> ResolvedLoss:
        """The record a run writes (defaults filled, ranges checked); an InputError names a bad value."""
        return resolve_loss(self.kind, self.params(), getattr(self, "noisy_delta", None))


@dataclass(frozen=True)
class Baseline(_LossChoice):
    """cross entropy with missing labels masked (GraspNet's loss)"""

    kind: ClassVar[str] = "baseline"


@dataclass(frozen=True)
class _Robust(_LossChoice):
    gamma: float = ROBUST_DEFAULTS["gamma"]
    """confidence gate: an unlabelled row enters L_u when its top probability is at least gamma"""
    xi: float = ROBUST_DEFAULTS["xi"]
    """weight of the pseudo-target's own class in the soft target"""
    lambda1: float = ROBUST_DEFAULTS["lambda1"]
    """weight of the labelled term L_w"""
    lambda2: float = ROBUST_DEFAULTS["lambda2"]
    """weight of the unlabelled term L_u"""
    alpha1: float = ROBUST_DEFAULTS["alpha1"]
    """with --noisy-delta: weight of L_n's cross-entropy term"""
    alpha2: float = ROBUST_DEFAULTS["alpha2"]
    """with --noisy-delta: weight of L_n's reverse term"""
    noisy_delta: float | None = None
    """apply the noisy-label loss L_n with this delta to the angle, score and width heads (noisy labels)"""


@dataclass(frozen=True)
class RobustPaper(_Robust):
    """the paper's L_m, soft pseudo-target from the student's detached prediction"""

    kind: ClassVar[str] = "robust-paper"


@dataclass(frozen=True)
class RobustHard(_Robust):
    """the paper's L_m, soft pseudo-target on the argmax (a smoothed hard pseudo-label)"""

    kind: ClassVar[str] = "robust-hard"
    xi: float = PARAM_DEFAULTS["robust-hard"]["xi"]
    """weight of the pseudo-target's own class in the soft target"""


@dataclass(frozen=True)
class RobustTeacher(_Robust):
    """the paper's L_m, soft pseudo-target from an EMA teacher's prediction"""

    kind: ClassVar[str] = "robust-teacher"


@dataclass(frozen=True)
class Robust(RobustHard):
    """the paper's L_m / L_n in the measured default variant (robust-hard; docs/benchmarks.md)"""

    kind: ClassVar[str] = "robust"


@dataclass(frozen=True)
class Fixmatch(_LossChoice):
    """cross entropy plus hard pseudo-labels on confident unlabelled rows (FixMatch)"""

    kind: ClassVar[str] = "fixmatch"
    gamma: float = PARAM_DEFAULTS["fixmatch"]["gamma"]
    """confidence threshold of a pseudo-label"""
    lambda_u: float = PARAM_DEFAULTS["fixmatch"]["lambda_u"]
    """weight of the pseudo-label term"""


@dataclass(frozen=True)
class Sce(_LossChoice):
    """symmetric cross entropy (alpha CE + beta reverse CE)"""

    kind: ClassVar[str] = "sce"
    alpha: float = PARAM_DEFAULTS["sce"]["alpha"]
    """weight of the cross-entropy term"""
    beta: float = PARAM_DEFAULTS["sce"]["beta"]
    """weight of the reverse cross-entropy term"""
    log_clamp: float = PARAM_DEFAULTS["sce"]["log_clamp"]
    """the value of log 0 in the reverse term (ln 1e-4; the paper's text: -4)"""


@dataclass(frozen=True)
class Gce(_LossChoice):
    """generalized cross entropy"""

    kind: ClassVar[str] = "gce"
    q: float = PARAM_DEFAULTS["gce"]["q"]
    """exponent q in (0, 1] (q -> 0: cross entropy, q = 1: mean absolute error)"""


@dataclass(frozen=True)
class Ls(_LossChoice):
    """cross entropy on label-smoothed targets"""

    kind: ClassVar[str] = "ls"
    delta: float = PARAM_DEFAULTS["ls"]["delta"]
    """probability kept on the labelled class"""


LossChoice = Baseline | Robust | RobustPaper | RobustHard | RobustTeacher | Fixmatch | Sce | Gce | Ls
LOSS_CHOICES: dict[str, type[_LossChoice]] = {c.kind: c for c in (Baseline, Robust, RobustPaper, RobustHard,
                                                                    RobustTeacher, Fixmatch, Sce, Gce, Ls)}


def loss_from_name(name: str, params: Mapping[str, Any] | None = None, noisy_delta: float | None = None
                   ) -> LossChoice:
    """The loss choice of a loss name and parameters (experiment files name their losses); "robust" with
    a target parameter is that variant. An InputError names an unknown loss or parameter."""
    params = dict(params or {})
    if name == "robust" and "target" in params:
        name = f"robust-{params.pop('target')}"
    if name in ROBUST_VARIANTS and params.pop("target", ROBUST_VARIANTS[name]) != ROBUST_VARIANTS[name]:
        raise InputError(f"loss {name!r} fixes target={ROBUST_VARIANTS[name]!r}; drop the target parameter or "
                         f"use loss robust-<target>")
    cls = LOSS_CHOICES.get(name)
    if cls is None:
        raise InputError(f"unknown loss {name!r}; choose one of {', '.join(LOSS_CHOICES)}")
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(params) - names)
    if unknown:
        raise InputError(f"loss {name!r} has no parameter {unknown[0]!r}; its parameters: "
                         f"{', '.join(sorted(names - {'noisy_delta'})) or 'none'}")
    if noisy_delta is not None:
        if "noisy_delta" not in names:
            raise InputError(f"noisy_delta applies the paper's L_n, which belongs to the robust losses; got {name!r}")
        params["noisy_delta"] = noisy_delta
    choice = cls(**params)
    choice.resolve()
    return choice  # type: ignore[return-value]  # every LOSS_CHOICES value is a LossChoice member
