<!--
  Box eraser: 0.06 x 0.04 x 0.03 m (x, y, z), 0.07 kg.

  Body frame = the robot's "attachment" site; the eraser's back face is on the flange.
  Site "tip" is the centre of the contact face (0.03 m from the flange), z pointing out of
  the tool (into the surface being erased).
  Inertia: solid box about its centre of mass [kg·m²].
  scenes/board.xml names the geom ("tool/eraser_geom" once attached) in its contact <pair>.
-->
<mujoco model="eraser">
  <compiler angle="radian" inertiafromgeom="false"/>

  <worldbody>
    <body name="eraser">
      <inertial pos="0 0 0.015" mass="0.07" diaginertia="1.45833e-05 2.625e-05 3.03333e-05"/>
      <geom name="eraser_geom" type="box" pos="0 0 0.015" size="0.03 0.02 0.015" friction="0.3 0.005 0.0001"
            rgba="0.2 0.4 0.8 1" contype="1" conaffinity="1"/>
      <site name="tip" pos="0 0 0.03" group="4"/>
    </body>
  </worldbody>
</mujoco>
