<!--
  A horizontal board to erase: top surface at z = 0.535 m (world frame), centred at
  (0.60, 0.05, ·), 0.5 × 0.6 m, with the low friction of felt on a whiteboard (μ = 0.3).
  Stiff contact (solref time constant 5 ms at a 1 ms physics step).
-->
<mujoco model="board">
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.25 0.28 0.32" rgb2="0.32 0.35 0.40"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <material name="whiteboard" rgba="0.92 0.92 0.95 1"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0.5 -1 3" dir="-0.2 0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="grid"/>
    <body name="board" pos="0.60 0.05 0.2675">
      <geom name="board_top" type="box" size="0.25 0.3 0.2675" material="whiteboard"
            friction="0.3 0.005 0.0001" solref="0.02 1" solimp="0.9 0.95 0.001"/>
      <site name="board_surface" pos="0 0 0.2675"/>
    </body>
    <camera name="overview" pos="1.9 -1.6 1.3" xyaxes="0.64 0.77 0 -0.3 0.25 0.92"/>
  </worldbody>
</mujoco>
