"""The methods of an experiment: named loss configurations, all in one table (`METHODS`).

A method is what changes between the rows of one corruption in the paper's tables: the training loss
and its parameters. Everything else (network, data, schedule, evaluation) is the experiment's and is
the same for every method. Each entry maps onto the loss registry (`simgrasp.losses.LOSSES`, through
`TrainConfig.loss`, `loss_params` and `noisy_delta`); `resolve_method` returns the record of every
parameter that will run (the loss function's defaults filled in), which keys the cell and is printed
in every table.

Adapting to a change of the loss registry touches only this module: the `METHODS` table and
`_resolve`, which uses the registry's `simgrasp.losses.resolve_loss` where it exists (explicit variant
names such as "robust" -> "robust-hard", every default filled, the registry's own record kept under
"registry") and otherwise reads the defaults of the functions the registry wraps.

Parameter values are the paper's where it states them (γ and ξ of Eq. (1)-(2), λ1 = λ2 = 1) and the
reference papers' otherwise (FixMatch γ = 0.95; SCE α = 0.1, β = 1.0 on CIFAR-10; GCE q = 0.7); the
paper gives no δ for L_n ("the parameters setting is the same as Section 5.1"), so δ = 0.9 = ξ.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from simgrasp.core.errors import ConfigError, InputError

# Arguments of a registered loss that are data, not parameters.
_DATA_ARGS = frozenset({"logits", "labels", "mask", "reduction", "teacher_logits", "logits_unlabeled"})


@dataclass(frozen=True)
class Method:
    """One named loss configuration: registry loss, parameter overrides, and the paper's L_n δ."""

    name: str
    loss: str  # a `simgrasp.losses.LOSSES` name
    params: tuple[tuple[str, Any], ...] = ()  # overrides of the loss's defaults (sorted pairs)
    noisy_delta: float | None = None  # robust loss: L_n with this δ on the OperationNet heads
    table: str = "any"  # the corruption it addresses: "missing", "noisy" or "any"
    summary: str = ""


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method(
            "baseline",
            "baseline",
            table="any",
            summary="GraspNet's loss; missing labels masked out (the paper's baseline [45])",
        ),
        # The paper's L_m (Eq. 1-2) for missing labels. `robust` is the registry's default variant; the
        # others pin the pseudo-target variant by name (docs/design.md §8).
        Method(
            "robust",
            "robust",
            table="missing",
            summary="paper L_m = λ1·L_w + λ2·L_u, the registry's default pseudo-target variant",
        ),
        Method(
            "robust-paper",
            "robust",
            (("target", "paper"),),
            table="missing",
            summary="paper L_m, ŝ from the detached prediction (the paper literally)",
        ),
        Method(
            "robust-hard",
            "robust",
            (("target", "hard"),),
            table="missing",
            summary="paper L_m, ŝ built on the one-hot argmax (smoothed hard pseudo-label)",
        ),
        Method(
            "robust-teacher",
            "robust",
            (("target", "teacher"),),
            table="missing",
            summary="paper L_m, ŝ from an EMA teacher",
        ),
        # The paper's L_n (Eq. 3) for noisy labels, on the OperationNet heads (angle, score, width).
        Method(
            "robust-noisy",
            "robust",
            (("alpha1", 1.0), ("alpha2", 1.0)),
            noisy_delta=0.9,
            table="noisy",
            summary="paper L_n = α1·L_ce + α2·L_rce with s built on the label (δ) on OperationNet",
        ),
        # Reference baselines (docs/design.md §8).
        Method(
            "fixmatch",
            "fixmatch",
            (("gamma", 0.95),),
            table="missing",
            summary="hard pseudo-labels with threshold γ (the paper's L_p, FixMatch)",
        ),
        Method("sce", "sce", table="noisy", summary="symmetric cross entropy (Wang et al. 2019)"),
        Method("gce", "gce", table="noisy", summary="generalized cross entropy (Zhang & Sabuncu 2018)"),
        Method("ls", "ls", table="noisy", summary="label smoothing"),
    )
}


def get_method(name: str) -> Method:
    """The method `name` of `METHODS` (a ConfigError lists the choices)."""
    try:
        return METHODS[name]
    except KeyError:
        raise ConfigError(f"experiment: unknown method {name!r}; choose from {', '.join(METHODS)}") from None


def _loss_defaults(loss: str) -> dict[str, Any]:
    """Every parameter of registry loss `loss` with its default (what runs when nothing is overridden),
    read from the functions the registry wraps (for a registry without `resolve_loss`)."""
    from simgrasp import losses as L

    fns = {
        "baseline": L.cross_entropy,
        "robust": L.robust_loss,
        "fixmatch": L.fixmatch_loss,
        "sce": L.symmetric_cross_entropy,
        "gce": L.generalized_cross_entropy,
        "ls": L.label_smoothing_cross_entropy,
    }
    if loss not in fns or loss not in L.LOSSES:
        raise ConfigError(f"experiment: loss {loss!r} has no known parameters; losses: {sorted(L.LOSSES)}")
    out = {}
    for p in inspect.signature(fns[loss]).parameters.values():  # type: ignore[arg-type]  # a function from a dict of losses
        if p.name not in _DATA_ARGS and p.default is not inspect.Parameter.empty:
            out[p.name] = p.default
    if loss == "robust":
        out.pop("delta", None)  # given as noisy_delta (OperationNet heads only), never to every head
    return out


def _resolve(
    m: Method, given: dict[str, Any], delta: float | None
) -> tuple[str, dict[str, Any], dict | None]:
    """(registry loss that runs, every parameter, the registry's own record or None).

    Through `simgrasp.losses.resolve_loss` where the registry has it (it names the variant, e.g.
    "robust" -> "robust-hard", and fills every default); otherwise from the wrapped functions' defaults.
    """
    from simgrasp import losses as L

    resolve = getattr(L, "resolve_loss", None)
    if resolve is not None:
        try:
            res = resolve(m.loss, given, delta)
        except InputError as exc:
            raise ConfigError(f"experiment: method {m.name!r}: {exc}") from None
        return res.name, dict(res.params), res.as_dict()
    params = _loss_defaults(m.loss)
    bad = sorted(set(given) - set(params))
    if bad:
        raise ConfigError(
            f"experiment: method {m.name!r} (loss {m.loss!r}) has no parameter {bad[0]!r}; "
            f"its parameters: {', '.join(sorted(params)) or 'none'}"
        )
    if delta is not None and m.loss != "robust":
        raise ConfigError(
            f"experiment: method {m.name!r}: noisy_delta applies the paper's L_n of loss 'robust'"
        )
    return m.loss, {**params, **given}, None


def resolve_method(method: Method | str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The resolved record of a method: the loss that runs, every parameter (defaults filled in), δ of L_n.

    `overrides` (an experiment's `[methods.NAME]` table) change parameters of the loss; unknown names are
    an error. The record is JSON-ready, keys sorted.
    """
    m = get_method(method) if isinstance(method, str) else method
    given = {**dict(m.params), **dict(overrides or {})}
    delta = given.pop("noisy_delta", m.noisy_delta)
    loss, params, registry = _resolve(m, given, None if delta is None else float(delta))
    rec = {
        "method": m.name,
        "loss": loss,
        "params": dict(sorted(params.items())),
        "noisy_delta": None if delta is None else float(delta),
        "table": m.table,
        "summary": m.summary,
    }
    if registry is not None:
        rec["registry"] = registry
    return rec


def target_of(record: Mapping[str, Any]) -> str | None:
    """The pseudo-target variant a resolved robust method runs ("paper", "hard", "teacher"; else None)."""
    reg = record.get("registry") or {}
    return reg.get("target") or record["params"].get("target")


def train_fields(record: Mapping[str, Any]) -> dict[str, Any]:
    """The `TrainConfig` fields of a resolved method record: its loss choice (loss, parameters, δ)."""
    from simgrasp.losses.spec import loss_from_name

    try:
        loss = loss_from_name(record["loss"], record["params"], record["noisy_delta"])
    except InputError as exc:
        raise ConfigError(f"experiment: method {record['method']!r}: {exc}") from None
    return {"loss": loss}


def describe_params(record: Mapping[str, Any]) -> str:
    """One line of the resolved parameters, for the tables: 'robust: gamma=0.95, lambda1=1, …, δ=0.9'."""
    items = [f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in record["params"].items()]
    if record.get("noisy_delta") is not None:
        items.append(f"noisy_delta={record['noisy_delta']:g}")
    return f"{record['loss']}: " + (", ".join(items) if items else "no parameters")
