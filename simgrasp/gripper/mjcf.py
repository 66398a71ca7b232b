"""The gripper as MuJoCo bodies, joints, actuators and contacts, added to a scene's MjSpec.

Structure (every name starts with `gripper_`); the numbers come from `simgrasp.gripper.dynamics`:

* `gripper_base`: a mocap body (no geoms). A trial places it at the grasp's tip frame and leaves it
  there (its pose is part of `mujoco.rollout`'s control vector, mjSTATE_MOCAP_POS|QUAT, constant over
  a trial), so the same compiled model serves every grasp;
* `gripper_hand`: child of the base on four joints, in this order: slides `gripper_arm_x`, `_y`, `_z`
  along the base's (= the grasp frame's) axes and a hinge `gripper_arm_pitch` about its y axis (the
  closing direction) through the fingertips' midpoint. Joint values are the hand's displacement from
  the grasp pose in the grasp frame: the pre-grasp is x = -pregrasp_offset, the lift a combination of
  the three slides. Its frame is the tip frame of `simgrasp.gripper.geometry` (fingertips at x = 0).
  Each arm joint has a force-limited position servo `gripper_arm_<j>_pos` and velocity servo
  `gripper_arm_<j>_vel`; gravity compensation on the hand and fingers (held objects do load the
  servos, as on a robot);
* `gripper_finger_left` / `gripper_finger_right`: children of the hand on slide joints
  `gripper_finger_left_joint` / `..._right_joint` whose value is half the opening (0 closed,
  max_width/2 open), coupled by the joint equality `gripper_finger_coupling`;
* actuators `gripper_finger_left_act` / `..._right_act`: position servos with a force limit. The trial
  opens with a position target and closes by commanding a target past the closed limit
  (`close_target`), so the servo saturates and each finger pushes with exactly `grip_force` whatever the
  object's width (docs/design.md §6, step 3). Joint damping sets the free closing speed
  (grip_force / finger_damping);
* geoms `gripper_finger_left_pad`, `gripper_finger_right_pad` (the whole finger is the pad: a box with
  condim 4, a stiff solref and priority 1, so pad-object contacts take the pad's friction and
  stiffness; a trial sets its friction coefficient by editing the pads' geom_friction), and
  `gripper_palm` (box). The fingers never collide with each other or with the hand. A box
  `gripper_closing_region` (geom group 5, no collision, no mass) spans the space between the pads at the
  largest opening: the trial sizes a copy of it to the actual opening to ask whether an object lies
  between the fingers (`simgrasp.physics.checks.target_between_fingers`).
* contact sensors (data "found", the number of contacts): `gripper_sens_left_obj{i}`,
  `gripper_sens_right_obj{i}` (each pad with object body `obj_{i}`), `gripper_sens_hand_obj{i}`
  (the whole gripper with `obj_{i}`) and `gripper_sens_table` (the gripper with geom `table`).

Actuator order (= the control vector's first entries): left finger, right finger, the four arm position
servos (x, y, z, pitch), the four arm velocity servos (x, y, z, pitch).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.gripper.dynamics import GripperDynamics
from simgrasp.gripper.geometry import GripperGeometry

PREFIX = "gripper_"
ARM_AXES = ("x", "y", "z", "pitch")


@dataclass(frozen=True)
class GripperNames:
    """Names of the gripper's MuJoCo elements (as added by `add_gripper`)."""

    base: str = PREFIX + "base"
    hand: str = PREFIX + "hand"
    arm_joints: tuple[str, ...] = tuple(f"{PREFIX}arm_{a}" for a in ARM_AXES)
    arm_pos_actuators: tuple[str, ...] = tuple(f"{PREFIX}arm_{a}_pos" for a in ARM_AXES)
    arm_vel_actuators: tuple[str, ...] = tuple(f"{PREFIX}arm_{a}_vel" for a in ARM_AXES)
    finger_bodies: tuple[str, str] = (PREFIX + "finger_left", PREFIX + "finger_right")
    finger_joints: tuple[str, str] = (PREFIX + "finger_left_joint", PREFIX + "finger_right_joint")
    finger_actuators: tuple[str, str] = (PREFIX + "finger_left_act", PREFIX + "finger_right_act")
    coupling: str = PREFIX + "finger_coupling"
    pads: tuple[str, str] = (PREFIX + "finger_left_pad", PREFIX + "finger_right_pad")
    palm: str = PREFIX + "palm"
    closing_region: str = PREFIX + "closing_region"

    @property
    def geoms(self) -> tuple[str, str, str]:
        """Geom names in `simgrasp.gripper.geometry.BOX_NAMES` order (left, right, palm)."""
        return (self.pads[0], self.pads[1], self.palm)

    @staticmethod
    def sensor_left(i: int) -> str:
        return f"{PREFIX}sens_left_obj{i}"

    @staticmethod
    def sensor_right(i: int) -> str:
        return f"{PREFIX}sens_right_obj{i}"

    @staticmethod
    def sensor_hand(i: int) -> str:
        return f"{PREFIX}sens_hand_obj{i}"

    sensor_table: str = PREFIX + "sens_table"


# Where the hand waits in the compiled model (out of the way, above the table).
PARK_POS = (0.0, 0.0, 0.6)


def _box_inertia(mass: float, full: np.ndarray) -> list[float]:
    return [mass / 12 * (full[1] ** 2 + full[2] ** 2), mass / 12 * (full[0] ** 2 + full[2] ** 2),
            mass / 12 * (full[0] ** 2 + full[1] ** 2)]


def _add_arm(spec: mujoco.MjSpec, hand: mujoco.MjsBody, names: GripperNames, dyn: GripperDynamics) -> None:
    """The hand's four joints (slides x, y, z and hinge about y, in the base frame) and their servos."""
    axes = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0])
    for k, (jname, axis) in enumerate(zip(names.arm_joints, axes)):
        hinge = k == 3
        hand.add_joint(
            name=jname, type=mujoco.mjtJoint.mjJNT_HINGE if hinge else mujoco.mjtJoint.mjJNT_SLIDE,
            axis=axis, armature=dyn.arm_armature, limited=mujoco.mjtLimited.mjLIMITED_FALSE,
        )
    # All position servos first, then all velocity servos (the control vector's order).
    for names_k, kind in ((names.arm_pos_actuators, "position"), (names.arm_vel_actuators, "velocity")):
        for k, (jname, aname) in enumerate(zip(names.arm_joints, names_k)):
            hinge = k == 3
            act = spec.add_actuator(name=aname, target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            if kind == "position":
                act.set_to_position(kp=dyn.arm_rot_kp if hinge else dyn.arm_kp)
            else:
                act.set_to_velocity(kv=dyn.arm_rot_kv if hinge else dyn.arm_kv)
            limit = dyn.arm_torque if hinge else dyn.arm_force
            act.forcerange = [-limit, limit]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


def add_gripper(
    spec: mujoco.MjSpec,
    geometry: GripperGeometry | None = None,
    dynamics: GripperDynamics | None = None,
    n_objects: int | None = None,
    has_table: bool = True,
) -> GripperNames:
    """Add the gripper (and its contact sensors for objects obj_0..obj_{n-1}) to `spec`; returns the names.

    `n_objects` defaults to the number of bodies named `obj_{i}` already in the spec.
    """
    geometry = GripperGeometry() if geometry is None else geometry
    dynamics = GripperDynamics() if dynamics is None else dynamics
    names = GripperNames()
    if any(b.name == names.hand for b in spec.bodies):
        raise InputError("add_gripper: the spec already has a gripper")
    base = spec.worldbody.add_body(name=names.base, mocap=True, pos=list(PARK_POS))
    hand = base.add_body(name=names.hand, gravcomp=1.0)
    _add_hand_and_fingers(spec, hand, names, geometry, dynamics)
    _add_arm(spec, hand, names, dynamics)
    spec.add_exclude(bodyname1=names.finger_bodies[0], bodyname2=names.finger_bodies[1])
    spec.add_equality(
        name=names.coupling,
        type=mujoco.mjtEq.mjEQ_JOINT,
        name1=names.finger_joints[0],
        name2=names.finger_joints[1],
        data=[0.0, 1.0, 0.0, 0.0, 0.0] + [0.0] * 7,
        solref=[0.005, 1.0],
    )
    if n_objects is None:
        body_names = {b.name for b in spec.bodies}
        n_objects = 0
        while f"obj_{n_objects}" in body_names:
            n_objects += 1
    _add_sensors(spec, names, n_objects, has_table)
    return names


def _add_hand_and_fingers(spec: mujoco.MjSpec, hand: mujoco.MjsBody, names: GripperNames,
                               geometry: GripperGeometry, dynamics: GripperDynamics) -> None:
    """Palm geom and inertia of the hand, the two fingers with their pads, joints and servos."""
    hand.explicitinertial = True
    hand.mass = geometry.hand_mass
    hand.ipos = [float(x) for x in geometry.palm_center_tip()]
    hand.inertia = _box_inertia(geometry.hand_mass, 2 * geometry.palm_half_extents())
    hand.add_geom(
        name=names.palm,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[float(x) for x in geometry.palm_half_extents()],
        pos=[float(x) for x in geometry.palm_center_tip()],
        friction=[dynamics.palm_friction, dynamics.pad_torsional, 0.0001],
        condim=3,
        mass=0.0,
        rgba=[0.25, 0.25, 0.3, 1.0],
    )
    cc, ch = geometry.closing_region(geometry.max_width, 0.0)  # tip frame = grasp frame at depth 0
    hand.add_geom(
        name=names.closing_region, type=mujoco.mjtGeom.mjGEOM_BOX, size=[float(x) for x in ch],
        pos=[float(x) for x in cc], contype=0, conaffinity=0, group=5, mass=0.0, rgba=[0.0, 0.0, 0.0, 0.0],
    )
    fh = geometry.finger_half_extents()
    for side, body_name, joint_name, act_name, pad_name in zip(
        (-1, 1), names.finger_bodies, names.finger_joints, names.finger_actuators, names.pads
    ):
        finger = hand.add_body(name=body_name, gravcomp=1.0)
        finger.explicitinertial = True
        finger.mass = geometry.finger_mass
        # Body origin on the finger's inner face at zero opening; the joint moves it outward by q.
        finger.ipos = [-float(fh[0]), side * float(fh[1]), 0.0]
        finger.inertia = _box_inertia(geometry.finger_mass, 2 * fh)
        finger.add_joint(
            name=joint_name,
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0.0, float(side), 0.0],
            range=[0.0, 0.5 * geometry.max_width],
            damping=dynamics.finger_damping,
            armature=0.001,
            solref_limit=[0.004, 1.0],  # stiff stop: the default lets 20 N push the fingers 9 mm past it
        )
        finger.add_geom(
            name=pad_name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[float(x) for x in fh],
            pos=[-float(fh[0]), side * float(fh[1]), 0.0],
            friction=[dynamics.pad_friction, dynamics.pad_torsional, 0.0001],
            condim=dynamics.pad_condim,
            solref=list(dynamics.pad_solref),
            solimp=list(dynamics.pad_solimp),
            priority=1,
            mass=0.0,
            rgba=[0.85, 0.3, 0.25, 1.0],
        )
        act = spec.add_actuator(name=act_name, target=joint_name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=dynamics.finger_kp)
        act.ctrlrange = [dynamics.close_target, 0.5 * geometry.max_width]
        act.forcerange = [-dynamics.grip_force, dynamics.grip_force]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE


def _add_sensors(spec: mujoco.MjSpec, names: GripperNames, n_objects: int, has_table: bool) -> None:
    for i in range(n_objects):
        for sname, geom in ((names.sensor_left(i), names.pads[0]), (names.sensor_right(i), names.pads[1])):
            s = spec.add_sensor(name=sname, type=mujoco.mjtSensor.mjSENS_CONTACT)
            s.objtype, s.objname = mujoco.mjtObj.mjOBJ_GEOM, geom
            s.reftype, s.refname = mujoco.mjtObj.mjOBJ_BODY, f"obj_{i}"
            s.intprm = [1, 0, 1]  # data "found", no reduction, one slot
        s = spec.add_sensor(name=names.sensor_hand(i), type=mujoco.mjtSensor.mjSENS_CONTACT)
        s.objtype, s.objname = mujoco.mjtObj.mjOBJ_XBODY, names.hand  # XBODY = the hand's subtree
        s.reftype, s.refname = mujoco.mjtObj.mjOBJ_BODY, f"obj_{i}"
        s.intprm = [1, 0, 1]
    if has_table:
        s = spec.add_sensor(name=names.sensor_table, type=mujoco.mjtSensor.mjSENS_CONTACT)
        s.objtype, s.objname = mujoco.mjtObj.mjOBJ_XBODY, names.hand
        s.reftype, s.refname = mujoco.mjtObj.mjOBJ_GEOM, "table"
        s.intprm = [1, 0, 1]
