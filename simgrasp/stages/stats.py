"""The stats stage: `run_stats(config, inputs, out) -> StatsReport`, what a labelled dataset (and an overlay
of it) holds:

* per split and object: label counts, success rates, analytic-vs-physics agreement per mu
  (`simgrasp.labels.quality`);
* per score source (analytic, physical, hybrid): known and positive cells, where the positives come
  from (physics trial or analytic force closure) and the graspable targets (`simgrasp.corrupt.unit_stats`);
* with a corruption overlay: its invariants on the ground truth (`simgrasp.corrupt.corruption_stats`)
  and, for unit overlays, on the targets the network receives (`simgrasp.data.invariants`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from tyro.conf import Positional

from simgrasp.stages.base import StageReport


@dataclass(frozen=True)
class StatsInputs:
    """What the stats stage reads."""

    dataset: Positional[Path]
    """labelled dataset directory"""
    corruption: str | None = None
    """also report corruption overlay NAME"""


@dataclass(frozen=True)
class StatsConfig:
    """What the target-level check of an overlay reads."""

    score: Literal["hybrid", "physical", "analytic"] | None = None
    """score source of the target-level check (default: training's default, hybrid)"""
    views: tuple[int, ...] | None = None
    """camera views whose samples the target-level check reads (default: every view)"""
    no_targets: bool = False
    """skip the target-level check (it reads every sample)"""


Row = Mapping[str, float | int | str | None]


@dataclass(frozen=True)
class OverlayFigures:
    """An overlay's invariants (`simgrasp.corrupt.corruption_stats`): its config, the counts and ratios
    recomputed from the files against those meta.json recorded, the table of row overlays (`columns`,
    `rows`) and the target-level check of unit overlays (`targets`, `simgrasp.data.invariants`)."""

    name: str
    model: str
    params: Mapping[str, Any]
    score_source: str
    unit: str
    seed: int
    scenes: int
    counts: Mapping[str, Any]
    ratios: Mapping[str, Any]
    recorded: Mapping[str, Any] | None
    columns: tuple[str, ...] | None = None
    rows: tuple[Row, ...] | None = None
    targets: Mapping[str, Any] | None = None

    @classmethod
    def from_document(cls, doc: Mapping[str, Any]) -> OverlayFigures:
        """The figures of `corruption_stats`' document (with "targets" where the check ran)."""
        return cls(name=doc["name"], model=doc["model"], params=doc["params"], score_source=doc["score_source"],
                   unit=doc["unit"], seed=doc["seed"], scenes=doc["scenes"], counts=doc["counts"], ratios=doc["ratios"],
                   recorded=doc["recorded"], columns=None if "columns" not in doc else tuple(doc["columns"]),
                   rows=None if "rows" not in doc else tuple(doc["rows"]), targets=doc.get("targets"))

    def to_json(self) -> dict[str, Any]:
        """The document `--json` and `--out` hold: the keys of `corruption_stats`, absent ones left out."""
        from simgrasp.stages.base import json_ready

        out = json_ready(self)
        return {k: v for k, v in out.items() if v is not None or k == "recorded"}


@dataclass(frozen=True)
class StatsReport(StageReport):
    """The printed tables (`lines`) and every figure (`to_json()`: what `--json` writes): label counts per
    split and object and per split, analytic-vs-physical agreement per mu, cells per score source, and
    the overlay's invariants (`OverlayFigures`)."""

    lines: tuple[str, ...]
    scenes: int
    objects: tuple[Row, ...]
    splits: tuple[Row, ...]
    agreement: tuple[Row, ...]
    score_sources: Mapping[str, Mapping[str, int]]
    corruption: OverlayFigures | None = None

    def to_json(self) -> dict[str, Any]:
        out = super().to_json()
        del out["lines"]
        if self.corruption is None:
            del out["corruption"]
        else:
            out["corruption"] = self.corruption.to_json()
        return out


_COUNTS = ["candidates", "collision_free", "valid", "force_closed", "verified", "invalid", "success", "fail",
           "success_rate", "success_rate_weighted"]


_PER_OBJECT = "per split and object (success rate over verified trials; weighted: reweighted to all valid candidates)"
_AGREEMENT = "\nanalytic vs physical labels: force closure at mu (fc) against physical success at mu, verified trials"
_SOURCES = ("\nscore sources over every cell of the candidate grid (positive: 1.1 - mu > 0; physical knows verified "
            "cells and certain failures only; hybrid: physical where verified, analytic elsewhere)")


def _source_table(counts: dict[str, Any]) -> str:
    from simgrasp.labels.quality import format_table

    rows = [{"source": k, **v} for k, v in counts.items()]
    return format_table(rows, ["source", "cells", "known", "unknown", "positive", "positive_physics",
                               "positive_analytic", "graspable_targets", "determined_targets"])


def run_stats(config: StatsConfig, inputs: StatsInputs, out: Path | None = None) -> StatsReport:
    """The figures of `inputs.dataset` (and its overlay); `out`: also write them as JSON there."""
    from simgrasp.corrupt.unit_stats import add_unit_counts, score_source_counts
    from simgrasp.io.labels import labeled_scene_ids, load_scene_labels
    from simgrasp.labels.quality import dataset_quality, format_table

    if inputs.corruption is not None:  # a missing overlay is named before any figure is computed
        from simgrasp.io.overlays import read_overlay_meta

        read_overlay_meta(inputs.dataset, inputs.corruption)
    if config.views is not None:
        _check_views(inputs, config.views)
    lines: list[str] = []
    q = dataset_quality(inputs.dataset)
    agreement = ["split", "mu", "n", "fc_success", "fc_fail", "nofc_success", "nofc_fail", "agreement", "precision",
                 "recall", "success_given_no_fc"]
    lines += [f"{inputs.dataset}: {q['scenes']} labeled scenes\n", _PER_OBJECT,
              format_table(q["objects"], ["split", "object"] + _COUNTS),
              "\nper split", format_table(q["splits"], ["split"] + _COUNTS),
              _AGREEMENT, format_table(q["agreement"], agreement)]
    sources: dict[str, Any] = {}
    for sid in labeled_scene_ids(inputs.dataset):
        add_unit_counts(sources, score_source_counts(load_scene_labels(inputs.dataset, sid)))
    q["score_sources"] = sources
    lines += [_SOURCES, _source_table(sources)]
    if inputs.corruption is not None:
        q["corruption"] = _corruption(config, inputs, inputs.corruption, lines)
    if out is not None:
        from simgrasp.io.atomic import atomic_write_json

        atomic_write_json(out, q)
    return StatsReport(lines=tuple(lines), scenes=int(q["scenes"]), objects=tuple(q["objects"]),
                       splits=tuple(q["splits"]), agreement=tuple(q["agreement"]), score_sources=sources,
                       corruption=None if "corruption" not in q else OverlayFigures.from_document(q["corruption"]))


def _check_views(inputs: StatsInputs, views: tuple[int, ...]) -> None:
    """--views names views every scene has, and only where a target-level check reads them."""
    from simgrasp.core.errors import InputError
    from simgrasp.io.dataset import SceneDataset

    if inputs.corruption is None:
        raise InputError("--views: only the target-level check of an overlay reads views; add --corruption NAME "
                         "or drop --views")
    dset = SceneDataset(inputs.dataset)
    for sid in dset.scene_ids:
        n = len(dset.camera_poses(sid))
        if not views or any(not 0 <= v < n for v in views):
            raise InputError(f"--views {','.join(map(str, views))}: scene {sid} of {inputs.dataset} has {n} views "
                             f"(0..{n - 1}); pass view ids in that range")


def _corruption(config: StatsConfig, inputs: StatsInputs, name: str, lines: list[str]) -> dict[str, Any]:
    from simgrasp.corrupt import corruption_stats, format_corruption_stats

    cq: dict[str, Any] = corruption_stats(inputs.dataset, name)
    lines += [f"\ncorruption overlay {name!r}", format_corruption_stats(cq)]
    if cq["unit"] == "point-view" and not config.no_targets:
        from simgrasp.data.invariants import format_target_invariants, target_invariants
        from simgrasp.io.overlays import DEFAULT_SCORE_SOURCE

        inv = target_invariants(inputs.dataset, name, score=config.score or DEFAULT_SCORE_SOURCE,
                                views=None if config.views is None else list(config.views))
        cq["targets"] = inv
        lines += list(format_target_invariants(inv, cq["model"]))
    return cq
