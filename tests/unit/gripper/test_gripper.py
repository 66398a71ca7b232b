"""One gripper geometry: the analytic boxes, the python-fcl shapes and the MuJoCo geoms agree."""

import dataclasses

import mujoco
import numpy as np
import pytest

from simgrasp.core.errors import InputError
from simgrasp.core.transforms import axis_angle_to_quat, make_T, quat_to_mat
from simgrasp.gripper.dynamics import GripperDynamics
from simgrasp.gripper.geometry import GripperGeometry, T_grasp_tip, fcl_gripper, fcl_shapes
from simgrasp.gripper.mjcf import GripperNames, add_gripper

GEO = GripperGeometry()


def _compiled(n_boxes: int = 0):
    spec = mujoco.MjSpec()
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.3, 0.025], pos=[0, 0, -0.025])
    for i in range(n_boxes):
        b = spec.worldbody.add_body(name=f"obj_{i}", pos=[0, 0, 0.025])
        b.add_freejoint(name=f"obj_{i}_free")
        b.add_geom(name=f"obj_{i}_g0", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.025, 0.025, 0.025], mass=0.2)
    names = add_gripper(spec, GEO, GripperDynamics())
    return spec.compile(), names


def _pose(model, data, names: GripperNames, T_world_grasp, width, depth):
    from simgrasp.core.transforms import mat_to_quat

    T_world_tip = T_world_grasp @ T_grasp_tip(depth)
    base = model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, names.base)]
    data.mocap_pos[base] = T_world_tip[:3, 3]  # the arm's base at the tip frame, its joints at zero
    data.mocap_quat[base] = mat_to_quat(T_world_tip[:3, :3])
    for fj in names.finger_joints:
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, fj)]] = width / 2
    mujoco.mj_kinematics(model, data)


def test_geometry_is_frozen_and_validated():
    with pytest.raises(dataclasses.FrozenInstanceError):
        GEO.max_width = 0.2  # type: ignore[misc]
    with pytest.raises(InputError):
        GripperGeometry(finger_length=0.0)
    with pytest.raises(InputError):
        GripperGeometry(palm_width=0.05)


def test_finger_boxes_follow_the_graspnet_frame():
    left, right, palm = GEO.finger_boxes(0.06, 0.02)
    # fingertips at x = depth, inner faces at y = -+ width/2, centred in z
    for c, h in (left, right):
        assert np.isclose(c[0] + h[0], 0.02) and np.isclose(c[0] - h[0], 0.02 - GEO.finger_length)
        assert np.isclose(h[2], GEO.finger_height / 2)
    assert np.isclose(right[0][1] - right[1][1], 0.03) and np.isclose(left[0][1] + left[1][1], -0.03)
    assert np.isclose(palm[0][0] + palm[1][0], 0.02 - GEO.finger_length)
    assert GEO.finger_boxes(0.5, 0.0)[1][0][1] - GEO.finger_boxes(0.5, 0.0)[1][1][1] == pytest.approx(0.05)


@pytest.mark.parametrize("width,depth", [(0.0, 0.01), (0.04, 0.02), (0.1, 0.04)])
def test_mujoco_geoms_and_fcl_boxes_match_the_analytic_boxes(width, depth):
    import fcl

    model, names = _compiled()
    data = mujoco.MjData(model)
    R = quat_to_mat(axis_angle_to_quat(np.array([0.3, -1.0, 0.5]), 2.1))
    T = make_T(R, np.array([0.05, -0.02, 0.3]))
    _pose(model, data, names, T, width, depth)
    boxes = GEO.finger_boxes_world(T, width, depth)
    objs = fcl_gripper(GEO, width, depth, T)
    for (c, Rb, h), gname, obj, (shape, _c) in zip(boxes, names.geoms, objs, fcl_shapes(GEO, width, depth)):
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, gname)
        np.testing.assert_allclose(data.geom_xpos[g], c, atol=1e-12)
        np.testing.assert_allclose(data.geom_xmat[g].reshape(3, 3), Rb, atol=1e-12)
        np.testing.assert_allclose(model.geom_size[g], h, atol=1e-15)
        np.testing.assert_allclose(obj.getTranslation(), c, atol=1e-12)
        np.testing.assert_allclose(obj.getRotation(), Rb, atol=1e-12)
        assert isinstance(shape, fcl.Box)
        np.testing.assert_allclose(shape.side, 2 * h, atol=1e-15)


def test_fcl_and_mujoco_agree_on_contact_with_a_box():
    import fcl

    model, names = _compiled(n_boxes=1)
    data = mujoco.MjData(model)
    box = fcl.CollisionObject(fcl.Box(0.05, 0.05, 0.05), fcl.Transform(np.eye(3), np.array([0, 0, 0.025])))
    grip = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in names.geoms]
    Rdown = np.stack([[0, 0, -1.0], [1.0, 0, 0], [0, -1.0, 0]], axis=1)  # x down, y along world x
    for width, z, expect in [(0.06, 0.025, False), (0.04, 0.025, True), (0.04, 0.1, False), (0.04, 0.06, True)]:
        T = make_T(Rdown, np.array([0, 0, z]))
        _pose(model, data, names, T, width, 0.02)
        mujoco.mj_collision(model, data)
        mj_hit = any(
            (data.contact.geom1[k] in grip) != (data.contact.geom2[k] in grip) and data.contact.dist[k] < -1e-6
            for k in range(data.ncon)
            if "obj_0_g0" in (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, data.contact.geom1[k]),
                              mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, data.contact.geom2[k]))
        )
        fcl_hit = any(fcl.collide(o, box, fcl.CollisionRequest()) for o in fcl_gripper(GEO, width, 0.02, T))
        assert mj_hit == fcl_hit == expect, (width, z)


def test_grip_force_saturates_whatever_the_width_and_fingers_never_self_collide():
    model, names = _compiled()
    data = mujoco.MjData(model)
    act = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in names.finger_actuators]
    data.ctrl[act] = GripperDynamics().close_target
    mujoco.mj_forward(model, data)
    for _ in range(300):
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(data.actuator_force[act], -GripperDynamics().grip_force)
    pads = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in names.geoms}
    assert not any(data.contact.geom1[k] in pads and data.contact.geom2[k] in pads for k in range(data.ncon))
    j = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f)] for f in names.finger_joints]
    assert abs(data.qpos[j[0]] - data.qpos[j[1]]) < 1e-4  # coupled
    assert data.qpos[j[0]] < 5e-4  # shut on the stop


def test_arm_joints_move_the_hand_in_the_grasp_frame():
    """Arm slide x moves the tip along the approach axis, the pitch hinge turns it about the closing axis."""
    model, names = _compiled()
    data = mujoco.MjData(model)
    R = quat_to_mat(axis_angle_to_quat(np.array([0.3, -1.0, 0.5]), 2.1))
    _pose(model, data, names, make_T(R, np.array([0.05, -0.02, 0.3])), 0.04, 0.0)
    hand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, names.hand)
    p0 = data.xpos[hand].copy()
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in names.arm_joints]
    data.qpos[adr] = [-0.05, 0.01, 0.0, 0.3]
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.xpos[hand], p0 + R @ np.array([-0.05, 0.01, 0.0]), atol=1e-12)
    Ry = quat_to_mat(axis_angle_to_quat(np.array([0.0, 1.0, 0.0]), 0.3))
    np.testing.assert_allclose(data.xmat[hand].reshape(3, 3), R @ Ry, atol=1e-12)


def test_dynamics_is_a_pure_config():
    """The dynamics config imports no MuJoCo (trial configs stay importable without it)."""
    import subprocess
    import sys

    code = ("import sys; import simgrasp.gripper.dynamics, simgrasp.physics.config; "
            "print('mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
