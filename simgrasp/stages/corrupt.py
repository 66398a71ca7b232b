"""The corrupt stage: `run_corrupt(config, inputs, out) -> CorruptReport` writes corruption overlay `out`
(DATASET/corruptions/NAME: observed labels under a corruption model) of a labelled dataset
(`simgrasp.corrupt.dataset.write_overlay`, one scene at a time); the clean labels are never modified.

The corruption model is a typed choice: one frozen dataclass per registered model
(`simgrasp.corrupt.models.MODELS`), made from the model's parameter specs, so its fields, defaults and
help cannot drift from the registry. On the command line each is a subcommand with its own flags:
`simgrasp corrupt DATA --name N missing --kappa 0.5`, `noisy --kappa 0.3 --factor 0.5` (the paper's
protocols over (point, view) ground-truth units, docs/design.md §7), `missing-valid` (the old MNAR rows),
`noisy-cells`, ... The values are checked against the model's spec before any label is read.
"""

from __future__ import annotations

import dataclasses
import functools
import operator
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal

from tyro.conf import Positional, arg, subcommand

from simgrasp.core.errors import InputError
from simgrasp.corrupt.models import MODELS, ModelSpec, ParamSpec, resolve_params
from simgrasp.stages.base import StageReport, elapsed

if TYPE_CHECKING:
    from simgrasp.corrupt.dataset import CorruptionConfig


@dataclass(frozen=True)
class CorruptionModel:
    """Base of the corruption-model choices: `kind` is the registered model's name."""

    kind: ClassVar[str]

    def params(self) -> dict[str, Any]:
        """The model's parameters, validated against its spec (an InputError names a bad one)."""
        return resolve_params(self.kind, {f.name: getattr(self, f.name) for f in dataclasses.fields(self)})


def _field_type(p: ParamSpec) -> Any:
    if p.kind == "choice":
        tp: Any = Literal[p.choices]  # type: ignore[valid-type]  # the spec's choices, known at run time
    else:
        tp = float
    where = "{" + ", ".join(p.choices) + "}" if p.kind == "choice" else f"[{p.low:g}, {p.high:g}]"
    return Annotated[tp | None if p.optional else tp, arg(help=f"{p.help}; in {where}")]


def _choice_class(spec: ModelSpec) -> type[CorruptionModel]:
    name = "".join(part.capitalize() for part in spec.name.split("-"))
    fields = [(p.name, _field_type(p), dataclasses.field(default=p.default)) for p in spec.params]
    cls = dataclasses.make_dataclass(name, fields, bases=(CorruptionModel,), frozen=True,
                                     namespace={"kind": spec.name, "__doc__": spec.summary, "__module__": __name__})
    return cls


MODEL_CHOICES: dict[str, type[CorruptionModel]] = {name: _choice_class(spec) for name, spec in MODELS.items()}

if TYPE_CHECKING:
    ModelArg = CorruptionModel
else:
    ModelArg = functools.reduce(operator.or_, (Annotated[cls, subcommand(name)] for name, cls in MODEL_CHOICES.items()))


def corruption_model(kind: str, **params: Any) -> CorruptionModel:
    """The choice of registered model `kind` with `params` (e.g. `corruption_model("missing", kappa=0.5)`)."""
    cls = MODEL_CHOICES.get(kind)
    if cls is None:
        raise InputError(f"unknown corruption model {kind!r}; known models: {', '.join(MODEL_CHOICES)}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(params) - names)
    if unknown:
        raise InputError(f"corruption model {kind!r}: unknown parameter {unknown[0]!r}; its parameters: "
                         f"{', '.join(sorted(names)) or 'none'}")
    return cls(**params)


@dataclass(frozen=True)
class CorruptInputs:
    """What the corrupt stage reads."""

    dataset: Positional[Path]
    """labelled dataset directory"""


@dataclass(frozen=True)
class CorruptConfig:
    """The corruption model with its parameters, the seed, the score source and whether to replace."""

    model: ModelArg
    """the corruption model, a subcommand with its own flags"""
    seed: int = 0
    """base seed (scene i uses derive_seed(seed, i))"""
    score: Literal["hybrid", "physical", "analytic"] | None = None
    ("row models: the clean score corrupted (default hybrid, or the one the model needs); unit models apply "
     "to every score source and this only picks the headline statistics")
    force: bool = False
    """replace an existing overlay of the same name"""

    def corruption(self) -> CorruptionConfig:
        """What the overlay's meta.json records (model, resolved parameters, score source, max width)."""
        from simgrasp.corrupt.dataset import CorruptionConfig
        from simgrasp.io.overlays import DEFAULT_SCORE_SOURCE

        spec = MODELS[self.model.kind]
        return CorruptionConfig(model=self.model.kind, params=self.model.params(),
                                score_source=self.score or spec.score_source or DEFAULT_SCORE_SOURCE)

    def check(self) -> None:
        """The model and its parameters, checked before any label is read."""
        self.corruption()


@dataclass(frozen=True)
class CorruptReport(StageReport):
    """What the overlay holds: the achieved ratios of its corruption (DATASET/corruptions/NAME/meta.json)."""

    overlay: str
    model: str
    params: Mapping[str, float | str | None]
    unit: str
    seed: int
    scenes: int
    ratios: Mapping[str, float | str | None]
    time_s: float = 0.0


def _overlay_name(inputs: CorruptInputs, out: Path) -> str:
    from simgrasp.io.overlays import check_name

    if Path(out).parent.resolve() != (Path(inputs.dataset) / "corruptions").resolve():
        raise InputError(f"corrupt: {out} is no overlay directory of {inputs.dataset}; give "
                         "DATASET/corruptions/NAME (an overlay name is one path component, e.g. missing-0.5)")
    return check_name(Path(out).name)


def run_corrupt(config: CorruptConfig, inputs: CorruptInputs, out: Path) -> CorruptReport:
    """Write overlay `out` (DATASET/corruptions/NAME) of `inputs.dataset`, every labelled scene with its
    own seed; `config.force` replaces an existing overlay of that name."""
    t0 = time.perf_counter()
    name = _overlay_name(inputs, out)
    corruption = config.corruption()
    from simgrasp.corrupt.dataset import write_overlay

    root = Path(inputs.dataset)
    meta = write_overlay(root, name, corruption, config.seed, overwrite=config.force)
    r = meta["ratios"]
    if meta["unit"] == "point-view":
        ratios = {"units": r["units"], "cells": r["cells"], "hidden": r["hidden"], "scaled": r["scaled"]}
    else:
        ratios = {"score_source": corruption.score_source, "rows": r["rows"], "missing": r["missing"],
                  "changed": r["changed"], "selected": r.get("selected")}
    return CorruptReport(overlay=str(root / "corruptions" / name), model=corruption.model,
                         params=dict(corruption.params), unit=meta["unit"], seed=config.seed,
                         scenes=len(meta["scenes"]), ratios=ratios, time_s=elapsed(t0))
