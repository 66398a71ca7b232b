"""TrialConfig: every number of the grasp-trial protocol and every speed lever, in one frozen dataclass.

The protocol (docs/design.md §6): a grasp whose gripper reaches into the table by the one collision rule
(`simgrasp.gripper.collision`: deeper than its 1 mm graze) is not run (`gripper_in_table`); the open
gripper starts at a pre-grasp pose `pregrasp_offset` back along the approach axis (collision-free by the
same rule, else `collision_at_pregrasp`), approaches, closes with a
saturated (constant) grip force, lifts `lift_height` straight up, shakes (vertical translation and
rotation about the closing axis at `shake_frequency`), and holds. Success: the hand reached the grasp
pose (within `approach_tolerance`), the target rose with the gripper and moved less than
`slip_distance` / `slip_angle` in the gripper frame between the end of closing and the end of the trial
(the rules: `simgrasp.physics.classify`).

Speed levers (each a switch, each checked against the full-fidelity reference by
`scripts/bench_trials.py`): `sleep` (MuJoCo island sleeping), `sleep_carry` (resting objects out of
the gripper's reach start asleep, and the sleep state survives segment restarts), `crop` (objects the
gripper cannot reach are taken out of the trial) and `crop_after_close` (for lift / shake / hold, only
what the closed gripper and the target touch stays in), `early_exit` (decided trials stop),
`sensors_at_segment_ends` (contact sensors read once per segment; bit-identical), and the
ones that change outcomes: `short_protocol` (shorter phases), `hull_budget` (fewer convex pieces per
mesh object) and `timestep`. `fast()` is crop after closing + early exit + sensors at segment ends
(docs/benchmarks.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from simgrasp.core.errors import ConfigError
from simgrasp.gripper.dynamics import GripperDynamics
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.io.labels import LABEL_SEMANTICS

# The trial engine's version (what an outcome means); bumped in simgrasp.io.labels.LABEL_SEMANTICS, where
# stored labels record it (the versions and what each changed: docs/dataset-format.md, "Versions").
ENGINE_VERSION: int = int(LABEL_SEMANTICS["physics_engine"])
DEFAULT_FRICTIONS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


@dataclass(frozen=True)
class PhaseTimes:
    """Durations (s) of the protocol phases."""

    approach: float = 0.4  # pre-grasp -> grasp (min-jerk profile): 0.05 m at 0.125 m/s on average
    dwell: float = 0.04  # hold at the grasp pose so the weld settles before the check
    close: float = 0.36  # fingers travel <= 5 cm at 0.2 m/s, then the force settles
    lift: float = 0.5  # lift_height straight up (min-jerk): 0.3 m/s on average for 15 cm
    shake_cycles: float = 2.0  # full periods of the shake at shake_frequency
    hold: float = 0.2  # still, lifted


# The short protocol (lever): roughly half the steps; measured against the full one by the benchmark.
SHORT_PHASES = PhaseTimes(approach=0.2, dwell=0.02, close=0.24, lift=0.3, shake_cycles=1.0, hold=0.1)


@dataclass(frozen=True)
class TrialConfig:
    """Protocol numbers (SI units, radians) and speed levers of a grasp trial."""

    geometry: GripperGeometry = field(default_factory=GripperGeometry)
    dynamics: GripperDynamics = field(default_factory=GripperDynamics)
    # --- protocol ---
    pregrasp_offset: float = 0.05  # m back along the approach axis
    open_margin: float = 0.01  # m; the fingers open to label width + margin (clipped to max_width)
    # The table and pre-grasp checks are the one collision rule (simgrasp.gripper.collision, its graze
    # tolerance part of the label semantics), not trial settings.
    # The approach rule (simgrasp.physics.classify; decided from data, docs/benchmarks.md "Blocked
    # approaches"): the hand farther than this from the grasp pose after the approach is blocked (never
    # a success: half a GraspNet depth step shallower is another grasp).
    approach_tolerance: float = 0.005  # m
    phases: PhaseTimes = field(default_factory=PhaseTimes)
    lift_height: float = 0.15  # m, straight up in the world frame
    shake_amplitude: float = 0.02  # m, peak vertical translation
    shake_angle: float = 0.3  # rad, peak rotation about the closing (y) axis through the fingertips
    shake_frequency: float = 2.0  # Hz
    slip_distance: float = 0.02  # m, max object motion in the gripper frame (end of close -> end)
    slip_angle: float = float(np.deg2rad(20.0))  # rad, max object rotation in the gripper frame
    lifted_fraction: float = 0.5  # the target counts as lifted if it rose >= this x lift_height
    timestep: float = 0.002  # s (docs/design.md §6); 0.004 is a speed lever
    frictions: tuple[float, ...] = DEFAULT_FRICTIONS  # mu list of the physical score
    # --- validity ---
    max_speed: float = 100.0  # m/s or rad/s: any dof faster is a blow-up (a dropped object spins at 20+ rad/s)
    max_hand_error: float = 0.1  # m; the hand torn this far from its command: blow-up -> invalid
    # --- execution ---
    threads: int = 2
    batch_size: int = 64  # trials per rollout call (memory: batch x steps x state size)
    # --- speed levers ---
    sleep: bool = False  # MuJoCo island sleeping (resting objects stop being integrated)
    # With `sleep`, the objects that never sleep: "reached" (what the gripper's or the carried target's
    # swept volume meets, simgrasp.physics.crop), "target", or "none".
    sleep_awake: str = "reached"
    # With `sleep`: the scene's resting objects start the first segment asleep and each later segment
    # starts with the sleep state the previous one ended in (a segment restart would otherwise wake the
    # whole pile, and every resting object costs full steps until it falls asleep again). A touched or
    # moved object wakes (MuJoCo), with its island.
    sleep_carry: bool = False
    # Resting = asleep after this many steps of the scene left alone (the gripper parked). Settled piles
    # hold a few creeping objects; forcing those asleep too (0: all objects count as resting) froze a
    # neighbour that blocks an approach in the reference (2 of 500 outcomes changed).
    sleep_settle_steps: int = 50
    sleep_tolerance: float | None = None  # velocity below which a tree may sleep (None: MuJoCo's 1e-3)
    # Objects the gripper cannot reach (and that no reached object touches) are taken out of the trial:
    # no collision, no gravity, held still (simgrasp.physics.crop).
    crop: bool = False
    crop_margin: float = 0.02  # m added around the gripper's swept volume when cropping
    neighbour_margin: float = 0.005  # m; objects this close to a reached one stay in the trial (the ring)
    static_damping: float = 1000.0  # dof damping that holds disabled objects still
    # After closing (lift, shake, hold: most of a held grasp's steps) keep only the target, what touches
    # (or is within `after_close_margin` of) the gripper or the target, and what touches those; the rest
    # is disabled like the crop's.
    crop_after_close: bool = False
    after_close_margin: float = 0.01  # m
    early_exit: bool = False  # stop simulating trials once decided (decisions are the same without it)
    # MuJoCo's contact sensors off inside the rollouts and evaluated once per segment, at its last step
    # (the only step the engine reads): bit-identical results, fewer sensor evaluations.
    sensors_at_segment_ends: bool = False
    short_protocol: bool = False  # use SHORT_PHASES instead of `phases`
    hull_budget: int | None = None  # max convex pieces per mesh object (None: the library's hulls)
    # --- robustness trials ---
    robust_trials: int = 0  # perturbed repeats per grasp (0: none)
    robust_position_sigma: float = 0.005  # m, grasp translation noise
    robust_rotation_sigma: float = 0.05  # rad, grasp rotation noise (axis-angle)
    robust_friction_sigma: float = 0.1  # relative mu noise
    seed: int = 0  # base seed of the robustness perturbations

    def __post_init__(self) -> None:
        if not isinstance(self.crop, bool):
            raise ConfigError(f"TrialConfig.crop = {self.crop!r}: use True or False")
        if not self.approach_tolerance > 0:
            raise ConfigError(f"TrialConfig.approach_tolerance = {self.approach_tolerance}: use > 0 (m)")
        if not (0 < self.timestep <= 0.01):
            raise ConfigError(f"TrialConfig.timestep = {self.timestep}: use a value in (0, 0.01] s")
        fr = np.asarray(self.frictions, dtype=np.float64)
        if fr.size == 0 or np.any(~np.isfinite(fr)) or np.any(fr <= 0) or np.any(np.diff(fr) <= 0):
            raise ConfigError(f"TrialConfig.frictions = {self.frictions}: use a strictly increasing list of mu > 0")
        if self.threads < 1 or self.batch_size < 1:
            raise ConfigError("TrialConfig.threads and batch_size must be >= 1")
        if self.sleep_awake not in ("reached", "target", "none"):
            raise ConfigError(f"TrialConfig.sleep_awake = {self.sleep_awake!r}: use 'reached', 'target' or 'none'")
        if self.sleep_carry and not self.sleep:
            raise ConfigError("TrialConfig.sleep_carry needs sleep=True")
        if self.sleep_settle_steps < 0:
            raise ConfigError(f"TrialConfig.sleep_settle_steps = {self.sleep_settle_steps}: use >= 0")
        if self.sleep_tolerance is not None and not self.sleep_tolerance > 0:
            raise ConfigError(f"TrialConfig.sleep_tolerance = {self.sleep_tolerance}: use None or > 0")
        if self.hull_budget is not None and self.hull_budget < 1:
            raise ConfigError(f"TrialConfig.hull_budget = {self.hull_budget}: use None or >= 1")
        for name in ("pregrasp_offset", "lift_height", "slip_distance", "slip_angle", "shake_frequency"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"TrialConfig.{name} must be positive")

    @property
    def active_phases(self) -> PhaseTimes:
        return SHORT_PHASES if self.short_protocol else self.phases

    @staticmethod
    def reference() -> TrialConfig:
        """Full fidelity: full scene, full protocol, no lever."""
        return TrialConfig()

    @staticmethod
    def fast() -> TrialConfig:
        """The levers that keep outcomes in every scene family (docs/benchmarks.md, "Grasp trials"): crop
        after closing and early exit. Not `sleep`: together with crop after closing it held a pile's 44 g
        box that the reference drops on every 1 um replica (a stable failure turned into a success), and
        it saves little once every object the gripper can reach is kept awake; not `crop` nor
        `sleep_carry` (no gain, or slower than sleep alone). Sensors at segment ends: bit-identical."""
        return TrialConfig(crop_after_close=True, early_exit=True, sensors_at_segment_ends=True)

    @staticmethod
    def fastest() -> TrialConfig:
        """Every lever, including the ones that change outcomes (short protocol, 4 ms timestep)."""
        return replace(TrialConfig.fast(), short_protocol=True, timestep=0.004)
