"""`GripperDynamics`: the actuation and contact settings of the simulated hand, as a pure config.

No MuJoCo here (numpy only), so that trial configs (`simgrasp.physics.config`) and anything that stores
them import nothing heavy; `simgrasp.gripper.mjcf` turns these numbers into MuJoCo elements.

The arm (the hand's motion in space) is four actuated joints on a base that sits at the grasp pose for
the whole trial: slides along the grasp frame's x, y, z and a hinge about its y axis (the closing axis,
the only rotation the protocol commands). Each joint has a position servo (`arm_kp`) and a velocity
servo (`arm_kv`) that both receive the protocol's command, so the hand follows a moving command without
the lag a damper toward zero velocity gives, and both are force-limited (`arm_force`, `arm_torque`): a
blocked approach pushes with at most that force, as a robot's collision limit does, instead of the
unbounded pull of a weld. Measured in docs/benchmarks.md ("Hand model"): the held object's peak
acceleration equals the commanded one, and the slip boundary follows the rigid model 2 mu F >= m |a - g|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simgrasp.core.errors import InputError


@dataclass(frozen=True)
class GripperDynamics:
    """Actuation and contact settings of the MuJoCo gripper (SI units)."""

    grip_force: float = 20.0  # N per finger at saturation (VGN uses 20 N per finger)
    finger_kp: float = 2000.0  # N/m position gain; saturates at grip_force for errors > 1 cm
    finger_damping: float = 100.0  # N s/m per finger: free closing speed 0.2 m/s at 20 N
    close_target: float = -0.05  # m, half-opening commanded to close: 5 cm past the closed limit
    # --- arm: position + velocity servos on the base's slides (x, y, z) and hinge (about y) ---
    arm_kp: float = 50000.0  # N/m; a 2 kg object at 13.4 m/s^2 deflects the hand 0.5 mm
    arm_kv: float = 400.0  # N s/m; about critical for the 0.83 kg hand (2 sqrt(kp m) = 407)
    arm_force: float = 100.0  # N per slide: the most a blocked hand pushes with (each servo)
    arm_rot_kp: float = 600.0  # N m/rad on the hinge (the hand's 0.0065 kg m^2 about its closing axis)
    arm_rot_kv: float = 4.0  # N m s/rad, about critical
    arm_torque: float = 20.0  # N m per hinge servo
    arm_armature: float = 0.01  # kg (kg m^2 for the hinge) reflected inertia of the arm joints
    # --- contacts ---
    pad_friction: float = 0.5  # sliding; the trial overwrites it with its mu
    pad_torsional: float = 0.005  # m, torsional friction of the pads (condim 4)
    # Stiff pads (timeconst 2 x timestep). Damping ratio 2: at ratio 1 the heavily damped fingers and
    # the pad contact fall into a limit cycle (the fingers breathe 0.8 mm open and lose the object for
    # one step every 16: 8-9 m/s^2 spikes on a held box, slip that is not monotone in mu).
    pad_solref: tuple[float, float] = (0.004, 2.0)
    pad_solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    pad_condim: int = 4
    palm_friction: float = 0.5

    def __post_init__(self) -> None:
        if not (self.grip_force > 0 and np.isfinite(self.grip_force)):
            raise InputError(f"GripperDynamics.grip_force = {self.grip_force}: must be positive (N)")
        if self.close_target >= 0:
            raise InputError("GripperDynamics.close_target must be negative (past the closed limit)")
        if self.finger_kp * (-self.close_target) < self.grip_force:
            raise InputError(
                "GripperDynamics: finger_kp * |close_target| must exceed grip_force so the grip saturates"
            )
        for name in ("arm_kp", "arm_kv", "arm_force", "arm_rot_kp", "arm_rot_kv", "arm_torque", "arm_armature"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InputError(f"GripperDynamics.{name} = {v}: must be a positive number")
