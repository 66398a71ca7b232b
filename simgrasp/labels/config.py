"""`LabelConfig`: everything that determines a dataset's labels (frozen; the worker count does not).

It bundles the candidate grid and analytic settings (`CandidateConfig`), the trial protocol choice
(`TrialConfig` preset by name), the physics friction list and per-scene budget, the sampling rule of
the physics stage and the score source the label table exposes by default. Its fields are also the
`simgrasp label` flags (the labels stage nests it); the fields no flag sets are hidden from the command
line. `to_dict` is the record labels_meta.json stores and `config_hash` hashes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

from tyro.conf import Suppress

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
    """Label-stage settings. `physics_budget="all"` verifies every valid candidate; 0 turns physics off."""

    physics_budget: int | Literal["all"] = 300
    """physics-verified candidates per scene (stratified sample; 'all' or 0 for none)"""
    grid: Literal["default", "graspnet"] = "default"
    """candidate grid: the small default or GraspNet-1Billion's full 300 x 12 x 4 grid"""
    trials: Literal["fast", "reference", "fastest"] = "fast"
    """trial protocol preset (TrialConfig.fast() keeps reference outcomes)"""
    label_seed: int | None = None
    """base seed of the physics sample (default: the scenes' --seed, or 0)"""
    # The grid and analytic settings; None: the preset of `grid`.
    candidates: Suppress[CandidateConfig | None] = None
    physics_friction: Suppress[tuple[float, ...]] = PHYSICS_FRICTION  # mu list of the physical score, ascending
    sampling: Suppress[Literal["stratified", "all"]] = "stratified"  # object x analytic score (sampling.py), or all
    score_source: Suppress[Literal["physical", "analytic"]] = "physical"  # what `label_table` and `export` use

    def __post_init__(self) -> None:
        if self.trials not in TRIAL_PRESETS:
            raise ConfigError(f"LabelConfig.trials = {self.trials!r}: use one of {TRIAL_PRESETS}")
        if self.sampling not in SAMPLING_RULES:
            raise ConfigError(f"LabelConfig.sampling = {self.sampling!r}: use one of {SAMPLING_RULES}")
        if self.score_source not in SCORE_SOURCES:
            raise ConfigError(f"LabelConfig.score_source = {self.score_source!r}: use one of {SCORE_SOURCES}")
        if self.grid not in GRIDS:
            raise ConfigError(f"--grid {self.grid!r}: use one of {GRIDS}")
        b = self.physics_budget
        if b != "all" and (isinstance(b, bool) or not isinstance(b, int) or not 0 <= b <= 1_000_000):
            raise ConfigError(f"--physics-budget {b!r}: use a count 0..1000000 (0: no physics) or 'all'")
        if self.sampling == "all" or b == "all":
            object.__setattr__(self, "physics_budget", "all")
            object.__setattr__(self, "sampling", "all")
        if self.candidates is None:
            cand = CandidateConfig.graspnet() if self.grid == "graspnet" else CandidateConfig()
            object.__setattr__(self, "candidates", cand)
        mus = tuple(float(m) for m in self.physics_friction)
        if not mus or any(m <= 0 for m in mus) or list(mus) != sorted(set(mus)):
            raise ConfigError(f"LabelConfig.physics_friction = {self.physics_friction}: use distinct ascending mu > 0")
        object.__setattr__(self, "physics_friction", mus)
        if self.label_seed is not None and self.label_seed < 0:
            raise ConfigError(f"--label-seed {self.label_seed}: use a seed >= 0")

    @property
    def grid_candidates(self) -> CandidateConfig:
        """The candidate grid and analytic settings (resolved from `grid` when not given)."""
        assert self.candidates is not None  # set by __post_init__
        return self.candidates

    @property
    def base_seed(self) -> int:
        """The base seed: scene i samples with derive_seed(base_seed, i)."""
        return 0 if self.label_seed is None else self.label_seed

    def budget(self) -> int | None:
        """Verified candidates per scene; None: every valid one."""
        return None if self.physics_budget == "all" else int(self.physics_budget)

    @staticmethod
    def for_grid(grid: str = "default", **overrides: Any) -> LabelConfig:
        """A config on the named candidate grid ("default": CandidateConfig(), "graspnet": the full grid)."""
        if grid not in GRIDS:
            raise ConfigError(f"--grid {grid!r}: use one of {GRIDS}")
        return LabelConfig(grid=grid, **overrides)  # type: ignore[arg-type]  # checked against GRIDS above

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
        d["physics_budget"] = self.budget()
        del d["label_seed"]
        d["seed"] = self.base_seed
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
