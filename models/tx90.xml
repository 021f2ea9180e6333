<!--
  Staubli TX90, 6-DOF elbow manipulator with shoulder offset and spherical wrist (dissertation 3.1).

  Kinematics from the D-H parameters of Table 3.1 / Fig. 3.2: d1 = 0.478 (shoulder height),
  a1 = 0.050 (shoulder offset), d2 = 0.050 (lateral offset), a2 = 0.425 (upper arm),
  forearm 0.425 (elbow to wrist centre), flange 0.100 (wrist centre to flange) [m].
  Zero configuration: arm upright. Elbow singularity at q3 = 0, wrist singularity at q5 = 0
  (z3 parallel to z5).
  Joint ranges and speed limits from the TX90 data sheet; masses and inertias are plausible
  values that add up to the data sheet's 111 kg; torque limits are plausible for the drives.

  One description feeds MuJoCo and pinocchio (pin.buildModelFromMJCF): explicit inertials,
  no armature, damping or friction, so that both compute the same rigid-body dynamics.
  Velocity limits [rad/s], one per joint in joint order, are the custom numeric
  "wbcf_velocity_limits". The wrist force/torque sensor measures the wrench that link6 applies
  to body "tool0" (and everything attached to it), expressed in site "ft_sensor".
  Tools attach at site "attachment" of body "tool0".
-->
<mujoco model="tx90">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="Euler"/>

  <custom>
    <numeric name="wbcf_velocity_limits" data="6.9813 6.9813 7.5049 9.4248 8.2903 13.2645"/>
  </custom>

  <default>
    <default class="tx90">
      <joint damping="0" armature="0" frictionloss="0"/>
      <geom type="capsule" rgba="0.95 0.75 0.15 1" contype="1" conaffinity="1" group="0"/>
      <site group="4"/>
    </default>
  </default>

  <worldbody>
    <body name="base_link" childclass="tx90">
      <inertial pos="0 0 0.1" mass="31" diaginertia="0.45 0.45 0.30"/>
      <geom name="base_geom" type="cylinder" pos="0 0 0.1" size="0.14 0.1" rgba="0.3 0.3 0.3 1"/>
      <site name="base" pos="0 0 0"/>

      <body name="link1" pos="0 0 0">
        <joint name="joint1" axis="0 0 1" range="-3.141593 3.141593" actuatorfrcrange="-320 320"/>
        <inertial pos="0.02 0 0.32" mass="30" diaginertia="0.68 0.70 0.34"/>
        <geom name="link1_geom" fromto="0 0 0.24 0 0 0.40" size="0.12"/>
        <geom name="shoulder_geom" fromto="0.05 -0.06 0.478 0.05 0.16 0.478" size="0.10"/>

        <body name="link2" pos="0.05 0.05 0.478">
          <joint name="joint2" axis="0 1 0" range="-2.268928 2.574361" actuatorfrcrange="-400 400"/>
          <inertial pos="0 0.13 0.2125" mass="22" diaginertia="0.37 0.37 0.07"/>
          <geom name="link2_geom" fromto="0 0.13 0 0 0.13 0.425" size="0.065"/>

          <body name="link3" pos="0 0 0.425">
            <joint name="joint3" axis="0 1 0" range="-2.530727 2.530727" actuatorfrcrange="-200 200"/>
            <inertial pos="0 0.05 0.05" mass="12" diaginertia="0.08 0.08 0.04"/>
            <geom name="link3_geom" fromto="0 0 0 0 0.13 0" size="0.07"/>

            <body name="link4" pos="0 0 0.225">
              <joint name="joint4" axis="0 0 1" range="-4.712389 4.712389" actuatorfrcrange="-60 60"/>
              <inertial pos="0 0 0.02" mass="10" diaginertia="0.07 0.07 0.02"/>
              <geom name="link4_geom" fromto="0 0 -0.12 0 0 0.05" size="0.06"/>

              <body name="link5" pos="0 0 0.2">
                <joint name="joint5" axis="0 1 0" range="-2.007129 2.443461" actuatorfrcrange="-60 60"/>
                <inertial pos="0 0 0.03" mass="5" diaginertia="0.015 0.015 0.008"/>
                <geom name="link5_geom" fromto="0 -0.05 0 0 0.05 0" size="0.05"/>
                <site name="wrist_center" pos="0 0 0"/>

                <body name="link6" pos="0 0 0.1">
                  <joint name="joint6" axis="0 0 1" range="-4.712389 4.712389" actuatorfrcrange="-30 30"/>
                  <inertial pos="0 0 -0.02" mass="1" diaginertia="0.0015 0.0015 0.0012"/>
                  <geom name="link6_geom" type="cylinder" pos="0 0 -0.012" size="0.037 0.012"/>
                  <!-- visual only: the wrist housing up to the flange -->
                  <geom name="link6_visual" type="cylinder" pos="0 0 -0.06" size="0.03 0.036"
                        contype="0" conaffinity="0" group="1"/>
                  <site name="flange" pos="0 0 0"/>

                  <body name="tool0" pos="0 0 0">
                    <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>
                    <site name="ft_sensor" pos="0 0 0"/>
                    <site name="attachment" pos="0 0 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="base_link" body2="link1"/>
  </contact>

  <actuator>
    <motor name="motor1" joint="joint1" ctrlrange="-320 320"/>
    <motor name="motor2" joint="joint2" ctrlrange="-400 400"/>
    <motor name="motor3" joint="joint3" ctrlrange="-200 200"/>
    <motor name="motor4" joint="joint4" ctrlrange="-60 60"/>
    <motor name="motor5" joint="joint5" ctrlrange="-60 60"/>
    <motor name="motor6" joint="joint6" ctrlrange="-30 30"/>
  </actuator>

  <sensor>
    <force name="wrist_force" site="ft_sensor"/>
    <torque name="wrist_torque" site="ft_sensor"/>
  </sensor>
</mujoco>
