"""Frozen configs of the parts of an evaluation (`simgrasp.evaluate.settings.EvaluateConfig` holds a run's
settings and makes them): analytic AP, physics evaluation, clutter removal.

Defaults are graspnetAPI's protocol (docs/design.md §10): NMS at 3 cm / 30 degrees, 10 grasps per object,
50 per scene, friction list 0.2 ... 1.2, "empty" below 10 points in the closing region, force closure
by the labels' contact rule (`APConfig.contact_rule`; graspnetAPI's own rule by name, "graspnetapi");
before it, graspnet-baseline's test-time collision
filter on the observed cloud (1 cm voxels, threshold 0.01, 5 cm approach) for every cloud-based planner.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from simgrasp.candidates.config import CONTACT_RULES, GRASPNET_FRICTION
from simgrasp.core.errors import ConfigError
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.physics.config import TrialConfig


@dataclass(frozen=True)
class APConfig:
    """graspnetAPI's analytic AP protocol (metres, radians)."""

    nms_translation: float = 0.03  # m: grasps closer than this ...
    nms_rotation: float = float(np.deg2rad(30.0))  # ... and rotated less than this are duplicates
    top_per_object: int = 10  # best grasps kept per object after NMS
    top_k: int = 50  # precision@k for k = 1..top_k (grasps beyond the 50th best score are dropped)
    friction: tuple[float, ...] = GRASPNET_FRICTION  # mu list of the quality, ascending
    empty_min_points: int = 10  # fewer scene points than this in the closing region: a failure (-1)
    empty_spacing: float = 0.008  # m: object surfaces voxel-sampled like graspnetAPI's 8 mm models
    assign_spacing: float = 0.004  # m: surface samples used to assign a grasp to its nearest object
    collision: str = "fcl"  # "fcl": exact python-fcl boxes vs meshes and table; "none": skip (tests)
    width_margin: float = 0.0  # graspnetAPI closes from the predicted width itself
    contact_rule: str = "crossing"  # the labels' rule; "graspnetapi": each finger on its own half of the line
    exact_primitives: bool = True  # contacts on the MuJoCo primitive the physics simulates
    geometry: GripperGeometry = field(default_factory=GripperGeometry)
    seed: int = 0  # seeds the surface samples (assignment, empty test): same seed, same numbers

    def __post_init__(self) -> None:
        if not (self.nms_translation >= 0 and self.nms_rotation >= 0):
            raise ConfigError("APConfig.nms_translation / nms_rotation must be >= 0 (0 disables NMS)")
        if self.top_per_object < 1 or self.top_k < 1:
            raise ConfigError("APConfig.top_per_object and top_k must be >= 1 (graspnetAPI: 10 and 50)")
        fr = tuple(float(m) for m in self.friction)
        if not fr or list(fr) != sorted(set(fr)) or fr[0] <= 0:
            raise ConfigError(f"APConfig.friction = {self.friction}: use distinct ascending mu > 0, e.g. 0.2 ... 1.2")
        object.__setattr__(self, "friction", fr)
        if self.collision not in ("fcl", "none"):
            raise ConfigError(f'APConfig.collision = {self.collision!r}: use "fcl" or "none"')
        if self.contact_rule not in CONTACT_RULES:
            raise ConfigError(f"APConfig.contact_rule = {self.contact_rule!r}: use one of {CONTACT_RULES}")


@dataclass(frozen=True)
class PhysicsEvalConfig:
    """Physics evaluation of the top-k grasps of each scene view (MuJoCo trials)."""

    top_k: int = 10  # how many of the AP's ranked grasps are executed per view
    physics_ap: bool = True  # also bisect each grasp's physical score over `friction` (physics AP)
    friction: tuple[float, ...] = GRASPNET_FRICTION  # mu list of the physical score: the AP's list
    trial: str = "fast"  # "fast" (TrialConfig.fast()), "reference" or "fastest"
    threads: int = 2

    def __post_init__(self) -> None:
        if self.top_k < 1:
            raise ConfigError("PhysicsEvalConfig.top_k must be >= 1")
        if self.trial not in ("fast", "reference", "fastest"):
            raise ConfigError(f'PhysicsEvalConfig.trial = {self.trial!r}: use "fast", "reference" or "fastest"')

    def trial_config(self) -> TrialConfig:
        """The TrialConfig of these trials (friction list = the AP's, for physics AP)."""
        base = {"fast": TrialConfig.fast, "reference": TrialConfig.reference,
                "fastest": TrialConfig.fastest}[self.trial]()
        return dataclasses.replace(base, frictions=tuple(self.friction), threads=self.threads)


@dataclass(frozen=True)
class ClutterConfig:
    """Clutter removal (VGN/GIGA): rounds of `n_objects` objects, one camera, best grasp executed."""

    rounds: int = 2  # rounds per seed
    seeds: tuple[int, ...] = (0, 1)  # several seeds -> mean and spread
    n_objects: int = 5
    family: str = "pile"  # "pile" | "packed"
    split: str = "seen"
    max_attempts_factor: int = 2  # a round stops after n_objects * factor attempts at the latest
    max_consecutive_failures: int = 2
    camera_elevation_deg: float = 60.0
    camera_azimuth_deg: float = -90.0
    camera_distance: float = 0.6
    camera_width: int = 320  # low resolution keeps the CPU render cheap
    camera_height: int = 240
    library: str | None = None  # object library (None: built-in)

    def __post_init__(self) -> None:
        if self.rounds < 1 or self.n_objects < 1 or not self.seeds:
            raise ConfigError("ClutterConfig: rounds and n_objects must be >= 1 and seeds non-empty")
        if self.family not in ("pile", "packed"):
            raise ConfigError(f'ClutterConfig.family = {self.family!r}: use "pile" or "packed"')
