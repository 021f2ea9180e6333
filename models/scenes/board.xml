<!--
  A horizontal board to erase: top surface at z = 0.535 m (world frame), centred at
  (0.60, 0.05, ·), 0.5 × 0.6 m, with the low friction of felt on a whiteboard (μ = 0.3).
  Contact: solref time constant 20 ms, solimp 0.9-0.95 over 1 mm (at 10 N the eraser sinks
  ≈ 30 µm into the board).

  The eraser (tools/eraser.xml, geom "tool/eraser_geom") touches the board through the explicit
  <pair> below, so this scene is meant for that tool (it does not compile without it). The pair
  sets, on top of the board's contact parameters, elliptic friction cones (the <option>) and a
  soft frictional reference, solreffriction 1 s: with MuJoCo's defaults (pyramidal cones, or
  elliptic cones with the friction rows as stiff as the normal one) the flat eraser sliding at
  20-50 mm/s under 10 N hops, its normal force 0-40 N (std 10 N); with them the sliding
  friction is still μ N (measured 0.30), and with the orientation held stiffly (ContactForceTask
  kp_angular 10000) the normal force stays within 0.4 N of 10 N over a whole wipe at 30 mm/s
  (apps/erasing.yaml, tests/test_app_graphs.py). Dynamic contacts between the board and the eraser are excluded (the
  pair replaces them); everything else collides with the board as usual.
-->
<mujoco model="board">
  <option cone="elliptic"/>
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
    <camera name="closeup" pos="1.05 -0.45 0.95" xyaxes="0.743 0.669 0 -0.351 0.390 0.851"/>
  </worldbody>
  <contact>
    <pair geom1="board_top" geom2="tool/eraser_geom" condim="3"
          friction="0.3 0.3 0.005 0.0001 0.0001" solref="0.02 1" solimp="0.9 0.95 0.001"
          solreffriction="1 1"/>
    <exclude body1="board" body2="tool/eraser"/>
  </contact>
</mujoco>
