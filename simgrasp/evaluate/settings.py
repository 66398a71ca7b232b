"""`EvaluateConfig`: the settings of one evaluation run, the same object from Python, `simgrasp evaluate`'s
flags and an experiment's [evaluate] table. It makes the parts the mechanisms take (`simgrasp.evaluate.config`:
analytic AP, physics trials, clutter removal, the cloud collision filter) and the config block of the results
document (`record`). Light to import: the command line parses into it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from tyro.conf import Suppress

from simgrasp.core.errors import ConfigError, InputError
from simgrasp.runtime.ranges import LIMITS, check_range

if TYPE_CHECKING:
    from simgrasp.evaluate.cloud_filter import CollisionFilterConfig
    from simgrasp.evaluate.config import APConfig, ClutterConfig, PhysicsEvalConfig

MODES = ("analytic", "physics", "clutter")

SPLITS = ("seen", "similar", "novel")


@dataclass(frozen=True)
class PlannerOptions:
    """How the planners are made: the built-ins' seed and the network planners' decoding. The fields without
    a flag are the experiment's (its [evaluate.planner] table, each cell's seed, one thread per worker);
    None there is the network planner's own default."""

    seed: int = 0
    """seed of the random / analytic planners"""
    passes: int | None = None
    """network planners: forward passes on different point subsets of a view, grasps pooled (default 16)"""
    width_scale: float | None = None
    """network planners: decoded widths x this (default 1.2, graspnet-baseline's)"""
    no_tolerance: bool = False
    """network planners: rank by the score head alone (default: score x predicted tolerance)"""
    no_view_weight: bool = False
    """network planners: do not multiply the score by the chosen view's predicted view score"""
    no_cloud_check: bool = False
    """network planners: keep grasps whose gripper meets the observed cloud (default: dropped)"""
    topk: Suppress[int | None] = None  # network planners: the best N grasps per view (None: all)
    min_grasps: Suppress[int | None] = None  # network planners: decoding's fallback seed count
    bn_stats: Suppress[Literal["cloud", "running"] | None] = None  # network planners: BatchNorm statistics
    use_teacher: Suppress[bool] = False  # network planners: plan with the checkpoint's EMA teacher
    voxel: Suppress[float | None] = None  # network planners: the cloud check's voxel size (m)
    approach_back: Suppress[float | None] = None  # network planners: the cloud check's reach behind the grasp (m)
    network_seed: Suppress[int | None] = None  # network planners' point sampling (None: 0); --seed is the built-ins'
    threads: Suppress[int | None] = None  # network planners' torch threads (None: the package's policy)

    def __post_init__(self) -> None:
        if self.passes is not None and self.passes < 1:
            raise InputError(f"--passes {self.passes}: use 1 or more")
        if self.width_scale is not None and not self.width_scale > 0:
            raise InputError(f"--width-scale {self.width_scale}: use a number > 0")

    def network_options(self) -> dict[str, Any]:
        """`NetworkPlanner` keyword arguments of these settings (docs/results.md, "Decoding"): the flags'
        always, the others where set."""
        opts: dict[str, Any] = {"use_tolerance": not self.no_tolerance, "view_weight": not self.no_view_weight,
                                "cloud_check": not self.no_cloud_check}
        if self.use_teacher:
            opts["use_teacher"] = True
        for name in _NETWORK_OPTIONAL:
            if getattr(self, name) is not None:
                opts[name] = getattr(self, name)
        if self.network_seed is not None:
            opts["seed"] = self.network_seed
        return opts

    @classmethod
    def from_network_options(cls, options: Mapping[str, Any], where: str = "planner") -> PlannerOptions:
        """The settings of `NetworkPlanner` keyword arguments (an experiment's [evaluate.planner] table plus
        `seed` and `threads`): the inverse of `network_options`."""
        kw: dict[str, Any] = {}
        for name, value in options.items():
            if name in _NETWORK_NEGATED:
                kw[_NETWORK_NEGATED[name]] = not value
            elif name == "seed":
                kw["network_seed"] = value
            elif name in _NETWORK_OPTIONAL or name == "use_teacher":
                kw[name] = value
            else:
                known = sorted({*_NETWORK_NEGATED, *_NETWORK_OPTIONAL, "use_teacher", "seed"})
                raise ConfigError(f"{where}.{name}: not a network planner option; known: {', '.join(known)}")
        return cls(**kw)


# NetworkPlanner arguments PlannerOptions holds by another name (the flags say what turning them off does),
# and those it holds under their own name (None: not passed, the planner's default).
_NETWORK_NEGATED = {"use_tolerance": "no_tolerance", "view_weight": "no_view_weight", "cloud_check": "no_cloud_check"}
_NETWORK_OPTIONAL = ("passes", "width_scale", "topk", "min_grasps", "bn_stats", "voxel", "approach_back", "threads")


@dataclass(frozen=True)
class EvaluateConfig:
    """What is measured and how (the AP protocol's other numbers are graspnetAPI's: `APConfig`)."""

    split: str = "all"
    """seen | similar | novel | all (reported per split; a split the dataset lacks is named when it is read)"""
    mode: Literal["analytic", "physics", "clutter", "all"] = "analytic"
    """analytic AP; physics (AP + trials of the same grasps); clutter removal; all"""
    max_scenes: int | None = None
    """evaluate only the first N scenes of the split"""
    views: tuple[int, ...] | Literal["all"] = (0,)
    """view ids per scene (e.g. 0 1), or all"""
    top_k: int = 10
    """physics: grasps executed per view"""
    physics_ap: bool = True
    ("physics: bisect each executed grasp's physical score over the friction list (physics AP); "
     "--no-physics-ap: success only")
    trial: Literal["fast", "reference", "fastest"] = "fast"
    """trial protocol levers"""
    threads: int = 2
    """trial threads"""
    rounds: int = 2
    """clutter: rounds per seed"""
    clutter_seeds: tuple[int, ...] = (0, 1)
    """clutter: seeds (e.g. 0 1); several give a mean and spread"""
    clutter_family: Literal["pile", "packed"] = "pile"
    """clutter: scene family"""
    clutter_split: Literal["seen", "similar", "novel"] | None = None
    """clutter: object split of its rounds (default: --split when it names one, else seen)"""
    collision_filter: bool = True
    ("judge planners' grasps after graspnet-baseline's test-time collision check on the observed cloud (1 cm "
     "voxels, threshold 0.01) for every planner but the oracle; --no-collision-filter: as returned")
    contact_rule: Literal["crossing", "graspnetapi"] = "crossing"
    ("AP force closure: crossing (the labels' rule: a finger's contact may lie past the grasp centre, where "
     "coupled fingers push the object) or graspnetapi (graspnetAPI's rule: each finger only on its own half "
     "of the grasp line)")
    plots: bool = True
    """write PNG plots (--no-plots: none)"""
    planner: PlannerOptions = field(default_factory=PlannerOptions)
    """how the planners are made (not part of the results' config block: each planner records its own)"""
    no_progress: Suppress[bool] = False  # progress to the log (debug) instead of stderr: an experiment's cells

    def __post_init__(self) -> None:
        check_range("--max-scenes", self.max_scenes, 1, LIMITS["scenes"], integer=True)
        if self.views != "all" and (not self.views or min(self.views) < 0):
            raise ConfigError(f"--views {' '.join(map(str, self.views))}: give one or more view ids >= 0, or all")
        if not self.clutter_seeds or min(self.clutter_seeds) < 0:
            raise ConfigError(f"--clutter-seeds {' '.join(map(str, self.clutter_seeds))}: give one or more "
                              "seeds >= 0, e.g. 0 1")
        for flag, value in (("--top-k", self.top_k), ("--threads", self.threads), ("--rounds", self.rounds)):
            if value < 1:
                raise ConfigError(f"{flag} {value}: use 1 or more")

    @property
    def modes(self) -> tuple[str, ...]:
        """The modes run: physics includes the analytic AP of the same grasps; all is every mode."""
        return MODES if self.mode == "all" else ("analytic", "physics") if self.mode == "physics" else (self.mode,)

    @property
    def view_ids(self) -> tuple[int, ...] | None:
        """The views evaluated per scene (None: every view of each scene)."""
        return None if self.views == "all" else self.views

    @property
    def ap(self) -> APConfig:
        from simgrasp.evaluate.config import APConfig

        return APConfig(contact_rule=self.contact_rule)

    @property
    def physics(self) -> PhysicsEvalConfig:
        from simgrasp.evaluate.config import PhysicsEvalConfig

        return PhysicsEvalConfig(top_k=self.top_k, physics_ap=self.physics_ap, trial=self.trial,
                                 threads=self.threads)

    @property
    def clutter(self) -> ClutterConfig:
        from simgrasp.evaluate.config import ClutterConfig

        split = self.clutter_split or (self.split if self.split in SPLITS else "seen")
        return ClutterConfig(rounds=self.rounds, seeds=self.clutter_seeds, family=self.clutter_family, split=split)

    @property
    def collision_filter_config(self) -> CollisionFilterConfig:
        from simgrasp.evaluate.cloud_filter import CollisionFilterConfig

        return CollisionFilterConfig(enabled=self.collision_filter)

    def record(self, library: str | Path | None = None) -> dict[str, Any]:
        """The results document's config block: modes, split, max_scenes, views (null: all), then the parts
        (`library`: the object library the caller named, recorded as clutter removal's)."""
        from simgrasp.io.meta import config_to_dict

        clutter = dataclasses.replace(self.clutter, library=str(library) if library else None)
        return {"modes": list(self.modes), "split": self.split, "max_scenes": self.max_scenes,
                "views": None if self.view_ids is None else list(self.view_ids),
                **{k: config_to_dict(v) for k, v in (("ap", self.ap), ("physics", self.physics), ("clutter", clutter),
                                                     ("collision_filter", self.collision_filter_config))},
                "plots": self.plots}
