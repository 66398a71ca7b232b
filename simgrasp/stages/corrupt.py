"""The corrupt stage: `run_corrupt(config, inputs, out) -> CorruptReport` writes corruption overlay `out`
(DATASET/corruptions/NAME: observed labels under a corruption model) of a labelled dataset
(`simgrasp.corrupt.dataset.write_overlay`, one scene at a time); the clean labels are never modified.

`config` is `simgrasp.corrupt.CorruptConfig`, whose model is a typed choice: one frozen dataclass per
registered model (`simgrasp.corrupt.models.CorruptionModel`). On the command line each is a subcommand
with its own flags:
`simgrasp corrupt DATA --name N missing --kappa 0.5`, `noisy --kappa 0.3 --factor 0.5` (the paper's
protocols over (point, view) ground-truth units, docs/design.md §7), `missing-valid` (the old MNAR rows),
`noisy-cells`, ... The values are checked against the model's spec before any label is read.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from tyro.conf import Positional

from simgrasp.core.errors import InputError
from simgrasp.corrupt.dataset import CorruptConfig
from simgrasp.corrupt.models import MODEL_CHOICES, corruption_model
from simgrasp.stages.base import StageReport, elapsed

__all__ = ["MODEL_CHOICES", "CorruptConfig", "CorruptInputs", "CorruptReport", "corruption_model", "run_corrupt"]


@dataclass(frozen=True)
class CorruptInputs:
    """What the corrupt stage reads."""

    dataset: Positional[Path]
    """labelled dataset directory"""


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
    config.check()
    from simgrasp.corrupt.dataset import write_overlay

    root = Path(inputs.dataset)
    meta = write_overlay(root, name, config)
    r = meta["ratios"]
    if meta["unit"] == "point-view":
        ratios = {"units": r["units"], "cells": r["cells"], "hidden": r["hidden"], "scaled": r["scaled"]}
    else:
        ratios = {"score_source": config.score_source, "rows": r["rows"], "missing": r["missing"],
                  "changed": r["changed"], "selected": r.get("selected")}
    return CorruptReport(overlay=str(root / "corruptions" / name), model=config.kind,
                         params=dict(config.params), unit=meta["unit"], seed=config.seed,
                         scenes=len(meta["scenes"]), ratios=ratios, time_s=elapsed(t0))
