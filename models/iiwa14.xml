<!--
  KUKA LBR iiwa 14 R820, 7-DOF redundant lightweight arm (S-R-S: shoulder, elbow, wrist).

  Kinematics from the published dimensions: base to J2 0.360, J2 to J4 0.420, J4 to J6 0.400,
  J6 to flange 0.126 [m]. Zero configuration: arm upright, every body frame aligned with the
  base frame. Joint axes at q = 0: z, y, z, -y, z, y, z (A4 turns the opposite way to A2 and
  A6, as on the robot). J1, J2 and J3 axes intersect at J2 (shoulder), J5, J6 and J7 axes at J6
  (wrist centre); site "elbow" is on the J4 axis. Singularities: q2 = 0 (J1 and J3 aligned),
  q4 = 0 (arm stretched), q6 = 0 (J5 and J7 aligned).
  Joint ranges (±170, ±120, ±170, ±120, ±170, ±120, ±175 deg), speed limits (85, 85, 100, 75,
  130, 135, 135 deg/s) and torque limits (320, 320, 176, 176, 110, 40, 40 N·m) from the
  iiwa 14 R820 data sheet; masses and inertias are plausible values that add up to about the
  data sheet's 30 kg.

  One description feeds MuJoCo and pinocchio (pin.buildModelFromMJCF): explicit inertials,
  no armature, damping or friction, so that both compute the same rigid-body dynamics. Numbers
  carry at most 6 significant digits, the precision MjSpec.to_xml writes them with.
  Velocity limits [rad/s], one per joint in joint order, are the custom numeric
  "wbcf_velocity_limits". The wrist force/torque sensor measures the wrench that link7 applies
  to body "tool0" (and everything attached to it), expressed in site "ft_sensor".
  Tools attach at site "attachment" of body "tool0".
-->
<mujoco model="iiwa14">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="Euler"/>

  <custom>
    <numeric name="wbcf_velocity_limits"
             data="1.48353 1.48353 1.74533 1.30900 2.26893 2.35619 2.35619"/>
  </custom>

  <default>
    <default class="iiwa14">
      <joint damping="0" armature="0" frictionloss="0"/>
      <geom type="capsule" rgba="0.85 0.85 0.85 1" contype="1" conaffinity="1" group="0"/>
      <site group="4"/>
    </default>
  </default>

  <worldbody>
    <body name="base_link" childclass="iiwa14">
      <inertial pos="-0.01 0 0.07" mass="6" diaginertia="0.028 0.03 0.032"/>
      <geom name="base_geom" type="cylinder" pos="0 0 0.07" size="0.11 0.07"
            rgba="0.3 0.3 0.3 1"/>
      <site name="base" pos="0 0 0"/>

      <body name="link1" pos="0 0 0.1575">
        <joint name="joint1" axis="0 0 1" range="-2.96706 2.96706" actuatorfrcrange="-320 320"/>
        <inertial pos="0 -0.03 0.12" mass="5" diaginertia="0.033 0.032 0.012"/>
        <geom name="link1_geom" fromto="0 0 0.07 0 0 0.14" size="0.075"/>
        <geom name="shoulder_geom" fromto="0 -0.06 0.2025 0 0.06 0.2025" size="0.07"/>

        <body name="link2" pos="0 0 0.2025">
          <joint name="joint2" axis="0 1 0" range="-2.0944 2.0944" actuatorfrcrange="-320 320"/>
          <inertial pos="0 0.035 0.065" mass="5.2" diaginertia="0.034 0.033 0.013"/>
          <geom name="link2_geom" fromto="0 0 0.06 0 0 0.17" size="0.07"/>

          <body name="link3" pos="0 0 0.2045">
            <joint name="joint3" axis="0 0 1" range="-2.96706 2.96706" actuatorfrcrange="-176 176"/>
            <inertial pos="0 0.03 0.13" mass="4" diaginertia="0.025 0.024 0.009"/>
            <geom name="link3_geom" fromto="0 0 0.03 0 0 0.16" size="0.07"/>
            <geom name="elbow_geom" fromto="0 -0.06 0.2155 0 0.06 0.2155" size="0.07"
                  rgba="0.95 0.45 0.1 1"/>
            <site name="elbow" pos="0 0 0.2155"/>

            <body name="link4" pos="0 0 0.2155">
              <joint name="joint4" axis="0 -1 0" range="-2.0944 2.0944" actuatorfrcrange="-176 176"/>
              <inertial pos="0 -0.035 0.07" mass="4" diaginertia="0.023 0.022 0.008"/>
              <geom name="link4_geom" fromto="0 0 0.06 0 0 0.16" size="0.065"/>

              <body name="link5" pos="0 0 0.1845">
                <joint name="joint5" axis="0 0 1" range="-2.96706 2.96706" actuatorfrcrange="-110 110"/>
                <inertial pos="0 0.02 0.08" mass="2.2" diaginertia="0.012 0.011 0.004"/>
                <geom name="link5_geom" fromto="0 0 0.03 0 0 0.15" size="0.06"/>

                <body name="link6" pos="0 0 0.2155">
                  <joint name="joint6" axis="0 1 0" range="-2.0944 2.0944" actuatorfrcrange="-40 40"/>
                  <inertial pos="0 0.003 0.01" mass="2.5" diaginertia="0.0055 0.0052 0.0045"/>
                  <geom name="link6_geom" fromto="0 -0.05 0 0 0.05 0" size="0.065"
                        rgba="0.95 0.45 0.1 1"/>
                  <site name="wrist_center" pos="0 0 0"/>

                  <body name="link7" pos="0 0 0.081">
                    <joint name="joint7" axis="0 0 1" range="-3.05433 3.05433" actuatorfrcrange="-40 40"/>
                    <inertial pos="0 0 0.025" mass="0.6" diaginertia="0.0005 0.0005 0.0006"/>
                    <geom name="link7_geom" type="cylinder" pos="0 0 0.0225" size="0.045 0.0225"
                          rgba="0.3 0.3 0.3 1"/>
                    <site name="flange" pos="0 0 0.045"/>

                    <body name="tool0" pos="0 0 0.045">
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
    </body>
  </worldbody>

  <actuator>
    <motor name="motor1" joint="joint1" ctrlrange="-320 320"/>
    <motor name="motor2" joint="joint2" ctrlrange="-320 320"/>
    <motor name="motor3" joint="joint3" ctrlrange="-176 176"/>
    <motor name="motor4" joint="joint4" ctrlrange="-176 176"/>
    <motor name="motor5" joint="joint5" ctrlrange="-110 110"/>
    <motor name="motor6" joint="joint6" ctrlrange="-40 40"/>
    <motor name="motor7" joint="joint7" ctrlrange="-40 40"/>
  </actuator>

  <sensor>
    <force name="wrist_force" site="ft_sensor"/>
    <torque name="wrist_torque" site="ft_sensor"/>
  </sensor>
</mujoco>
