<!--
  Generic probe: a 0.12 m stick (5 mm radius) ending in a 10 mm radius sphere, 0.06 kg.

  Body frame = the robot's "attachment" site; the stick is along the body z axis.
  Site "tip" is the far end of the sphere (0.12 m from the flange), z pointing out of the tool.
  Inertia about the centre of mass (stick 0.03 kg + sphere 0.03 kg) [kg·m²].
-->
<mujoco model="probe">
  <compiler angle="radian" inertiafromgeom="false"/>

  <worldbody>
    <body name="probe">
      <inertial pos="0 0 0.0825" mass="0.06" diaginertia="7.7e-05 7.7e-05 1.6e-06"/>
      <geom name="probe_stick" type="capsule" fromto="0 0 0.005 0 0 0.11" size="0.005"
            rgba="0.2 0.2 0.2 1" contype="1" conaffinity="1"/>
      <geom name="probe_ball" type="sphere" pos="0 0 0.11" size="0.01"
            rgba="0.8 0.1 0.1 1" contype="1" conaffinity="1"/>
      <site name="tip" pos="0 0 0.12" group="4"/>
    </body>
  </worldbody>
</mujoco>
