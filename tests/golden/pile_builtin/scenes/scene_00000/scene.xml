<mujoco model="simgrasp_pile_00000">
  <compiler angle="radian" meshdir="../../meshes"/>

  <option impratio="10" integrator="implicitfast" cone="elliptic"/>

  <visual>
    <global offwidth="1280" offheight="1024"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55"/>
  </visual>

  <asset>
    <mesh name="m_68e592e75d6b31f5" content_type="model/obj" file="68e592e75d6b31f5717f11bc07e88c121800daee03e1e2870a9281924def4c9e.obj" inertia="convex"/>
    <mesh name="m_c23a3bc6a3471fb2" content_type="model/obj" file="c23a3bc6a3471fb228476eaf15a27e54a5deea01ed3f47bd8f15622e77dd6e42.obj" inertia="convex"/>
    <mesh name="m_582b563999c5dea0" content_type="model/obj" file="582b563999c5dea0afb84f745aff9a1aa0dd83af431e291d5708ab333b7f2531.obj" inertia="convex"/>
  </asset>

  <worldbody>
    <geom name="table" size="0.3 0.3 0.025" pos="0 0 -0.025" type="box" condim="6" friction="0.8 0.005 0.001" solref="0.004" rgba="0.78 0.74 0.68 1"/>
    <light name="key_light" castshadow="false" pos="0.3 -0.3 1.2" dir="-0.235702 0.235702 -0.942809"/>
    <body name="obj_0" pos="0.0928718 0.103356 0.0162326" quat="0.778166 0.151945 -0.117287 -0.598008">
      <inertial pos="0 0 0" quat="0 0.707107 0 0.707107" mass="0.0269506" diaginertia="8.43561e-06 8.25769e-06 2.95623e-06"/>
      <joint name="obj_0_free" type="free"/>
      <geom name="obj_0_g0" size="0.0358 0.0171 0.0161" type="ellipsoid" condim="4" friction="0.802519" solref="0.004" solimp="0.95 0.99" rgba="0.9 0.62 0 1" mass="0"/>
    </body>
    <body name="obj_1" pos="-0.0205585 0.122279 0.0435935" quat="0.157478 0.45284 0.54308 -0.689348">
      <inertial pos="0 0 0" mass="0.755583" diaginertia="0.00161475 0.00161475 0.00071522"/>
      <joint name="obj_1_free" type="free"/>
      <geom name="obj_1_g0" size="0.0436 0.07065" type="cylinder" condim="4" friction="0.961079" solref="0.004" solimp="0.95 0.99" rgba="0.34 0.71 0.91 1" mass="0"/>
    </body>
    <body name="obj_2" pos="0.0572511 -0.0150848 0.0260126" quat="0.104996 -0.541379 -0.454886 -0.699259">
      <inertial pos="0 0 0" mass="0.227355" diaginertia="0.00023691 0.00023691 7.04615e-05"/>
      <joint name="obj_2_free" type="free"/>
      <geom name="obj_2_g0" quat="1 0 0 0" type="mesh" condim="4" group="3" friction="0.584541" solref="0.004" solimp="0.95 0.99" rgba="0 0.62 0.45 1" mass="0" mesh="m_68e592e75d6b31f5"/>
      <geom name="obj_2_g1" type="mesh" condim="4" group="3" friction="0.584541" solref="0.004" solimp="0.95 0.99" rgba="0 0.62 0.45 1" mass="0" mesh="m_c23a3bc6a3471fb2"/>
      <geom name="obj_2_visual" type="mesh" contype="0" conaffinity="0" group="2" rgba="0 0.62 0.45 1" mass="0" mesh="m_582b563999c5dea0"/>
    </body>
  </worldbody>
</mujoco>
