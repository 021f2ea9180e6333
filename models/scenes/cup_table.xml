<!--
  The rim-grasping cell (dissertation §8.6.1) with the nominal cup: the middle of every range of
  apps/grasping.py CUP_RANGES (rim radius 42.5 mm, height 0.1 m, 0.25 kg, base centre at
  (0.68, -0.04) m on the table top at z = 0.30 m, yaw 0). Written by
  apps.grasping.cup_scene_xml(nominal_layout()), which tests/test_app_rim_grasping.py checks it
  still is; the application draws a cup per seed (apps.grasping.cup_scene).
-->
<mujoco model="cup_table">
  <option cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.25 0.28 0.32" rgb2="0.32 0.35 0.40"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <material name="wood" rgba="0.62 0.45 0.30 1"/>
    <material name="cup" rgba="0.85 0.35 0.25 1"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0.5 -1 3" dir="-0.2 0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="grid"/>
    <geom name="table" type="box" pos="0.66 -0.02 0.15"
          size="0.3 0.35 0.15" material="wood" solref="0.004 1"/>
    <site name="table_surface" pos="0.66 -0.02 0.3" group="4"/>
    <body name="cup" pos="0.68 -0.04 0.3" quat="1 0 0 0">
      <freejoint name="cup"/>
      <inertial pos="0 0 0.041587628866" mass="0.25" diaginertia="0.000461074057529 0.000461074057529 0.000411992590206"/>
      <geom name="cup_base" type="box" pos="0 0 0.002" size="0.0314662517628 0.0314662517628 0.002" rgba="0 0 0 0" solref="0.004 1"/>
      <geom name="cup_bottom" type="cylinder" pos="0 0 0.002" size="0.0445 0.002" material="cup" contype="0" conaffinity="0"/>
      <geom name="cup_wall_0" type="box" pos="0.0425 0 0.052" quat="1 0 0 0" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_1" type="box" pos="0.0419767544753 0.00664846476421 0.052" quat="0.996917333733 0 0 0.0784590957278" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_2" type="box" pos="0.0404199019425 0.0131332222609 0.052" quat="0.987688340595 0 0 0.15643446504" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_3" type="box" pos="0.037867777278 0.0192945962389 0.052" quat="0.972369920398 0 0 0.233445363856" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_4" type="box" pos="0.0343832222609 0.0249808732224 0.052" quat="0.951056516295 0 0 0.309016994375" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_5" type="box" pos="0.0300520382004 0.0300520382004 0.052" quat="0.923879532511 0 0 0.382683432365" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_6" type="box" pos="0.0249808732224 0.0343832222609 0.052" quat="0.891006524188 0 0 0.45399049974" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_7" type="box" pos="0.0192945962389 0.037867777278 0.052" quat="0.852640164354 0 0 0.522498564716" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_8" type="box" pos="0.0131332222609 0.0404199019425 0.052" quat="0.809016994375 0 0 0.587785252292" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_9" type="box" pos="0.00664846476421 0.0419767544753 0.052" quat="0.7604059656 0 0 0.64944804833" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_10" type="box" pos="2.60237444819e-18 0.0425 0.052" quat="0.707106781187 0 0 0.707106781187" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_11" type="box" pos="-0.00664846476421 0.0419767544753 0.052" quat="0.64944804833 0 0 0.7604059656" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_12" type="box" pos="-0.0131332222609 0.0404199019425 0.052" quat="0.587785252292 0 0 0.809016994375" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_13" type="box" pos="-0.0192945962389 0.037867777278 0.052" quat="0.522498564716 0 0 0.852640164354" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_14" type="box" pos="-0.0249808732224 0.0343832222609 0.052" quat="0.45399049974 0 0 0.891006524188" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_15" type="box" pos="-0.0300520382004 0.0300520382004 0.052" quat="0.382683432365 0 0 0.923879532511" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_16" type="box" pos="-0.0343832222609 0.0249808732224 0.052" quat="0.309016994375 0 0 0.951056516295" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_17" type="box" pos="-0.037867777278 0.0192945962389 0.052" quat="0.233445363856 0 0 0.972369920398" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_18" type="box" pos="-0.0404199019425 0.0131332222609 0.052" quat="0.15643446504 0 0 0.987688340595" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_19" type="box" pos="-0.0419767544753 0.00664846476421 0.052" quat="0.0784590957278 0 0 0.996917333733" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_20" type="box" pos="-0.0425 5.20474889638e-18 0.052" quat="6.12323399574e-17 0 0 1" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_21" type="box" pos="-0.0419767544753 -0.00664846476421 0.052" quat="-0.0784590957278 0 0 0.996917333733" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_22" type="box" pos="-0.0404199019425 -0.0131332222609 0.052" quat="-0.15643446504 0 0 0.987688340595" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_23" type="box" pos="-0.037867777278 -0.0192945962389 0.052" quat="-0.233445363856 0 0 0.972369920398" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_24" type="box" pos="-0.0343832222609 -0.0249808732224 0.052" quat="-0.309016994375 0 0 0.951056516295" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_25" type="box" pos="-0.0300520382004 -0.0300520382004 0.052" quat="-0.382683432365 0 0 0.923879532511" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_26" type="box" pos="-0.0249808732224 -0.0343832222609 0.052" quat="-0.45399049974 0 0 0.891006524188" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_27" type="box" pos="-0.0192945962389 -0.037867777278 0.052" quat="-0.522498564716 0 0 0.852640164354" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_28" type="box" pos="-0.0131332222609 -0.0404199019425 0.052" quat="-0.587785252292 0 0 0.809016994375" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_29" type="box" pos="-0.00664846476421 -0.0419767544753 0.052" quat="-0.64944804833 0 0 0.7604059656" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_30" type="box" pos="-7.80712334456e-18 -0.0425 0.052" quat="-0.707106781187 0 0 0.707106781187" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_31" type="box" pos="0.00664846476421 -0.0419767544753 0.052" quat="-0.7604059656 0 0 0.64944804833" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_32" type="box" pos="0.0131332222609 -0.0404199019425 0.052" quat="-0.809016994375 0 0 0.587785252292" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_33" type="box" pos="0.0192945962389 -0.037867777278 0.052" quat="-0.852640164354 0 0 0.522498564716" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_34" type="box" pos="0.0249808732224 -0.0343832222609 0.052" quat="-0.891006524188 0 0 0.45399049974" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_35" type="box" pos="0.0300520382004 -0.0300520382004 0.052" quat="-0.923879532511 0 0 0.382683432365" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_36" type="box" pos="0.0343832222609 -0.0249808732224 0.052" quat="-0.951056516295 0 0 0.309016994375" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_37" type="box" pos="0.037867777278 -0.0192945962389 0.052" quat="-0.972369920398 0 0 0.233445363856" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_38" type="box" pos="0.0404199019425 -0.0131332222609 0.052" quat="-0.987688340595 0 0 0.15643446504" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <geom name="cup_wall_39" type="box" pos="0.0419767544753 -0.00664846476421 0.052" quat="-0.996917333733 0 0 0.0784590957278" size="0.002 0.0035022259537 0.048" material="cup" solref="0.004 1"/>
      <site name="cup_top" type="cylinder" pos="0 0 0.1" size="0.0425 0.0002" group="4"/>
    </body>
    <camera name="overview" pos="1.58 -0.94 1"
            xyaxes="0.707 0.707 0 -0.38 0.38 0.85"/>
    <camera name="closeup" pos="1.03 -0.39 0.6"
            xyaxes="0.707 0.707 0 -0.34 0.34 0.88"/>
  </worldbody>
</mujoco>
