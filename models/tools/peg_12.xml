<!--
  Round peg for peg-in-hole: 12 mm diameter, 80 mm long, 0.12 kg (steel peg and its clamp),
  the NIST task-board's 12 mm peg (for the 12.2 mm hole). Sibling of peg.xml (16 mm).

  Body frame = the robot's "attachment" site; the peg's axis is the body z axis.
  Site "tip" is the centre of the peg's free end face, z pointing out of the tool.
  Inertia: solid cylinder about its centre of mass [kg·m²].
-->
<mujoco model="peg_12">
  <compiler angle="radian" inertiafromgeom="false"/>

  <worldbody>
    <body name="peg">
      <inertial pos="0 0 0.04" mass="0.12" diaginertia="6.508e-05 6.508e-05 2.16e-06"/>
      <geom name="peg_geom" type="cylinder" pos="0 0 0.04" size="0.006 0.04"
            rgba="0.7 0.7 0.75 1" contype="1" conaffinity="1"/>
      <site name="tip" pos="0 0 0.08" group="4"/>
    </body>
  </worldbody>
</mujoco>
