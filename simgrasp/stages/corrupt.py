"""The corrupt stage: `run_corrupt(config, inputs, out) -> CorruptReport` writes corruption overlay `out`
(DATASET/corruptions/NAME: observed labels under a corruption model) of a labelled dataset
(`simgrasp.corrupt.corrupt_dataset`); the clean labels are never modified.

`--missing K1` and `--noisy K2 --factor EPS` are the paper's protocols over (point, view) ground-truth
units (docs/design.md §7); any registered model is `--model MODEL --param k=v ...` (the old row protocols:
`--model missing-valid` (MNAR) and `--model noisy-cells`). The model and its parameters are checked
against the model's spec (`simgrasp.corrupt.models.resolve_params`) before any label is read.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from tyro.conf import Positional, UseAppendAction

from simgrasp.core.errors import InputError
from simgrasp.stages.base import StageReport, elapsed


@dataclass(frozen=True)
class CorruptInputs:
    """What the corrupt stage reads."""

    dataset: Positional[Path | None] = None
    """labelled dataset directory"""


@dataclass(frozen=True)
class CorruptConfig:
    """The corruption model, its parameters and seed."""

    missing: str | None = None
    """paper 5.1: fraction K1 of (point, view) ground-truth units made missing, MCAR over every grasp"""
    noisy: str | None = None
    """paper 5.2: fraction K2 of units whose rotation and width targets are scaled (needs --factor)"""
    factor: str | None = None
    """with --noisy: factor EPS on rotation and width (epsilon)"""
    model: str | None = None
    """any registered model (see --list-models), parameters with --param"""
    param: Annotated[tuple[str, ...], UseAppendAction] = ()
    """with --model: a model parameter K=V, repeatable"""
    seed: int = 0
    """base seed (scene i uses derive_seed(seed, i))"""
    score: Literal["hybrid", "physical", "analytic"] | None = None
    ("row models: the clean score corrupted (default hybrid); unit models apply to every score source and "
     "this only picks the headline statistics")

    def model_and_params(self) -> tuple[str, dict[str, Any]]:
        """(model name, its validated parameters with defaults filled in); an InputError names the flag."""
        chosen = [f for f in ("missing", "noisy", "model") if getattr(self, f) is not None]
        if len(chosen) > 1:
            raise InputError(f"--{chosen[0]} and --{chosen[1]} exclude each other; choose one corruption")
        if self.factor is not None and self.noisy is None:
            raise InputError("--factor goes with --noisy K2 (for other models use --model MODEL --param factor=...)")
        if self.param and self.model is None:
            raise InputError("--param goes with --model MODEL")
        if self.missing is not None:
            model, params = "missing", {"kappa": self.missing}
        elif self.noisy is not None:
            if self.factor is None:
                raise InputError("--noisy K2 needs --factor EPS (the paper's epsilon in [0, 1])")
            model, params = "noisy", {"kappa": self.noisy, "factor": self.factor}
        elif self.model is not None:
            model, params = self.model, _params(self.param)
        else:
            raise InputError("corrupt: choose a corruption: --missing K1, --noisy K2 --factor EPS or --model MODEL")
        from simgrasp.corrupt.models import resolve_params

        return model, resolve_params(model, params)

    def check(self) -> None:
        """The model and its parameters, checked before any label is read."""
        self.model_and_params()


def _params(items: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for it in items:
        k, sep, v = it.partition("=")
        if not sep or not k.strip():
            raise InputError(f"--param {it!r}: write it as name=value, e.g. --param kappa=0.5")
        out[k.strip()] = v.strip()
    return out


@dataclass(frozen=True)
class CorruptReport(StageReport):
    """What the overlay holds: the achieved ratios of its corruption (DATASET/corruptions/NAME/meta.json)."""

    overlay: str
    model: str
    params: dict[str, Any]
    unit: str
    seed: int
    scenes: int
    ratios: dict[str, Any] = field(default_factory=dict)
    time_s: float = 0.0


def run_corrupt(config: CorruptConfig, inputs: CorruptInputs, out: str, *, overwrite: bool = False) -> CorruptReport:
    """Write overlay `out` of `inputs.dataset` (`overwrite`: replace an existing overlay of that name)."""
    t0 = time.perf_counter()
    if inputs.dataset is None:
        raise InputError("corrupt: give DATASET and --name NAME (or --list-models)")
    model, params = config.model_and_params()
    from simgrasp.corrupt.dataset import corrupt_dataset
    from simgrasp.corrupt.models import get_model
    from simgrasp.io.overlays import DEFAULT_SCORE_SOURCE

    score = config.score or get_model(model).score_source or DEFAULT_SCORE_SOURCE
    meta = corrupt_dataset(inputs.dataset, out, model, params, seed=config.seed, score_source=score,
                           overwrite=overwrite)
    r = meta["ratios"]
    if meta["unit"] == "point-view":
        ratios = {"units": r["units"], "cells": r["cells"], "hidden": r["hidden"], "scaled": r["scaled"]}
    else:
        ratios = {"score_source": score, "rows": r["rows"], "missing": r["missing"], "changed": r["changed"],
                  "selected": r.get("selected")}
    return CorruptReport(overlay=str(Path(inputs.dataset) / "corruptions" / out), model=model,
                         params=meta["config"]["params"], unit=meta["unit"], seed=config.seed,
                         scenes=len(meta["scenes"]), ratios=ratios, time_s=elapsed(t0) if meta else 0.0)


def model_usage() -> str:
    """Every registered corruption model with its parameters (`simgrasp corrupt --list-models`)."""
    from simgrasp.corrupt.models import MODELS

    return "\n".join(m.usage() for m in MODELS.values())
