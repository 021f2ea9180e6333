<!--
  A table in front of the robot for contact tasks: top surface at z = 0.45 m (world frame),
  centred at (0.65, 0, ·), 0.6 × 0.8 m. Contact parameters stiff enough that penetration stays
  well below a millimetre at 10-20 N (solref time constant 5 ms at a 1 ms physics step).
-->
<mujoco model="table">
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.25 0.28 0.32" rgb2="0.32 0.35 0.40"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <material name="wood" rgba="0.62 0.45 0.30 1"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0.5 -1 3" dir="-0.2 0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="grid"/>
    <body name="table" pos="0.65 0 0.225">
      <geom name="table_top" type="box" size="0.3 0.4 0.225" material="wood"
            solref="0.005 1" solimp="0.95 0.99 0.001"/>
      <site name="table_surface" pos="0 0 0.225"/>
    </body>
    <camera name="overview" pos="1.9 -1.6 1.3" xyaxes="0.64 0.77 0 -0.3 0.25 0.92"/>
  </worldbody>
</mujoco>
