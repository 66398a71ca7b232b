"""`LabelConfig`: everything that determines a dataset's labels (frozen; the worker count does not).

It bundles the candidate grid and analytic settings (`CandidateConfig`), the trial protocol choice
(`TrialConfig` preset by name), the physics friction list and per-scene budget, the sampling rule of
the physics stage and the score source the label table exposes by default.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from simgrasp.candidates.config import GRASPNET_FRICTION, CandidateConfig
from simgrasp.core.errors import ConfigError
from simgrasp.io.hashing import sha256_json
from simgrasp.io.labels import LABEL_SEMANTICS
from simgrasp.io.meta import config_to_dict
from simgrasp.physics.config import TrialConfig

TRIAL_PRESETS = ("fast", "reference", "fastest")
SAMPLING_RULES = ("stratified", "all")
SCORE_SOURCES = ("physical", "analytic")
GRIDS = ("default", "graspnet")
# The physics mu list: the part of GraspNet's evaluation list at which 1.1 - mu (its label score) stays
# positive; being a subset of the analytic list, force closure and physical success compare at every mu.
PHYSICS_FRICTION = tuple(m for m in GRASPNET_FRICTION if m <= 1.0)


@dataclass(frozen=True)
class LabelConfig:
    """Label-stage settings. `physics_budget=None` verifies every valid candidate; 0 turns physics off."""

    candidates: CandidateConfig = field(default_factory=CandidateConfig)
    grid: str = "default"  # name of the candidate grid preset ("default" | "graspnet"), informational
    trials: str = "fast"  # TrialConfig preset: "fast" (outcome-preserving levers), "reference", "fastest"
    physics_friction: tuple[float, ...] = PHYSICS_FRICTION  # mu list of the physical score, ascending
    physics_budget: int | None = 300  # verified candidates per scene (None: all valid ones)
    sampling: str = "stratified"  # "stratified" (object x analytic score, see sampling.py) or "all"
    score_source: str = "physical"  # the score `label_table` and `export` use by default
    seed: int = 0  # base seed: scene i samples with derive_seed(seed, i)

    def __post_init__(self) -> None:
        if self.trials not in TRIAL_PRESETS:
            raise ConfigError(f"LabelConfig.trials = {self.trials!r}: use one of {TRIAL_PRESETS}")
        if self.sampling not in SAMPLING_RULES:
            raise ConfigError(f"LabelConfig.sampling = {self.sampling!r}: use one of {SAMPLING_RULES}")
        if self.score_source not in SCORE_SOURCES:
            raise ConfigError(f"LabelConfig.score_source = {self.score_source!r}: use one of {SCORE_SOURCES}")
        if self.grid not in GRIDS:
            raise ConfigError(f"LabelConfig.grid = {self.grid!r}: use one of {GRIDS}")
        if self.physics_budget is not None and self.physics_budget < 0:
            raise ConfigError(f"--physics-budget {self.physics_budget}: use a count >= 0 (0: no physics)")
        if self.sampling == "all" and self.physics_budget is not None:
            object.__setattr__(self, "physics_budget", None)
        mus = tuple(float(m) for m in self.physics_friction)
        if not mus or any(m <= 0 for m in mus) or list(mus) != sorted(set(mus)):
            raise ConfigError(f"LabelConfig.physics_friction = {self.physics_friction}: use distinct ascending mu > 0")
        object.__setattr__(self, "physics_friction", mus)
        if self.seed < 0:
            raise ConfigError(f"LabelConfig.seed = {self.seed}: use a seed >= 0")

    @staticmethod
    def for_grid(grid: str = "default", **overrides: Any) -> LabelConfig:
        """A config on the named candidate grid ("default": CandidateConfig(), "graspnet": the full grid)."""
        if grid not in GRIDS:
            raise ConfigError(f"--grid {grid!r}: use one of {GRIDS}")
        cand = CandidateConfig.graspnet() if grid == "graspnet" else CandidateConfig()
        return LabelConfig(candidates=cand, grid=grid, **overrides)

    def replace(self, **changes: Any) -> LabelConfig:
        return dataclasses.replace(self, **changes)

    def trial_config(self, threads: int = 1) -> TrialConfig:
        """The TrialConfig of the physics stage."""
        base = {"fast": TrialConfig.fast, "reference": TrialConfig.reference,
                "fastest": TrialConfig.fastest}[self.trials]()
        return dataclasses.replace(base, frictions=self.physics_friction, threads=max(1, int(threads)))

    def to_dict(self) -> dict[str, Any]:
        """The resolved config (with the trial protocol spelled out) as stored in labels_meta.json."""
        d: dict[str, Any] = config_to_dict(self)
        # Execution-only fields: they change where and how fast, never what is labeled.
        for k in ("cache", "cache_dir", "ray_engine"):
            d["candidates"].pop(k, None)
        trial = config_to_dict(self.trial_config())
        trial.pop("threads", None)
        trial.pop("batch_size", None)
        d["trial_config"] = trial
        # What the labels mean (physics engine, analytic rule versions): a new engine changes the config
        # hash, so `simgrasp label` redoes every scene.
        d["label_semantics"] = dict(LABEL_SEMANTICS)
        return d

    def config_hash(self) -> str:
        """Hash of what determines the labels (stored per scene; a resume only keeps matching scenes)."""
        return sha256_json(self.to_dict())
