<!--
  Parallel two-finger gripper (electric, of the Schunk EGP / Robotiq Hand-E class): 0.70 kg in
  all, 90 mm stroke, up to 60 N per finger. Body frame = the robot's "attachment" site; the
  fingers point along the body z axis and close along its x axis.

  * Housing ("gripper"): 100 × 50 × 80 mm (x, y, z), 0.60 kg, from the flange (z = 0) to
    z = 0.08 m. Inertia: solid box about its centre of mass [kg·m²].
  * Fingers "finger_a" (+x side) and "finger_b" (−x side): 0.05 kg each (jaw and carriage),
    8 mm thick (x), 20 mm wide (y), 65 mm long (z = 0.08 to 0.145 m), rubber-faced
    (friction 1.0). Each slides along x on its own joint, whose coordinate is the distance of
    its inner face from the gripper's centre plane (x = 0) [m], 0.001 to 0.045 m: the opening
    (width) is the sum of the two. Joint reference (ref, MuJoCo's qpos0) 0.02 m: a 40 mm
    opening, where the bodies are drawn.
  * Drives: one position servo per finger, kp 5000 N/m, forcelimited to ±60 N (the gripper's
    grip force), the target within −0.02 to 0.045 m (a target below the 0.001 m stop closes
    the finger onto whatever it meets, pressing with the force limit: MujocoPlant.grip). Joint
    damping 200 N·s/m (the drive's back-EMF and the guide's friction: a free finger closes at
    force / 200 N·s/m, 0.1 m/s at 20 N, 0.3 m/s at 60 N, so it meets a part without a blow)
    and armature 0.05 kg (the motor's inertia reflected at the jaw). Stiff joint limits
    (solreflimit 2 ms): a grip on nothing stops at the 0.001 m stop, < 0.1 mm past it.
  * Site "tcp", the tool-centre point: on the centre plane between the fingers, 25 mm above
    the fingertips (z = 0.12 m): the top of the 25 mm the jaws grip. Axes: z along the fingers
    (out of the tool), x the closing direction, y normal to the fingers' plane.

  The controller's model (pinocchio, wbcf.Description) sees the fingers welded at the joints'
  reference opening; the plant simulates them on their joints (see wbcf/description.py) and
  drives them with MujocoPlant.set_gripper(width) and grip(force). A part held by friction
  stays put in the jaws with elliptic friction cones in the scene (apps/grasping.py: cone
  elliptic, impratio 10, slip 0.1-0.3 mm over 2 s); MuJoCo's default pyramidal cones let it
  creep (0.6 mm/s measured with a 0.3 kg cup).
-->
<mujoco model="gripper">
  <compiler angle="radian" inertiafromgeom="false"/>

  <worldbody>
    <body name="gripper">
      <inertial pos="0 0 0.04" mass="0.6" diaginertia="4.45e-04 8.20e-04 6.25e-04"/>
      <geom name="gripper_housing" type="box" pos="0 0 0.04" size="0.05 0.025 0.04"
            rgba="0.2 0.22 0.25 1" contype="1" conaffinity="1"/>
      <site name="tcp" pos="0 0 0.12" group="4"/>
      <body name="finger_a" pos="0.02 0 0.08">
        <joint name="finger_a" type="slide" axis="1 0 0" ref="0.02" range="0.001 0.045"
               limited="true" damping="200" armature="0.05"
               solreflimit="0.002 1" solimplimit="0.95 0.99 0.0005"/>
        <inertial pos="0.004 0 0.0325" mass="0.05" diaginertia="1.93e-05 1.79e-05 1.93e-06"/>
        <geom name="finger_a_pad" type="box" pos="0.004 0 0.0325" size="0.004 0.01 0.0325"
              rgba="0.75 0.75 0.78 1" friction="1.0 0.01 0.001" contype="1" conaffinity="1"
              solref="0.004 1"/>
      </body>
      <body name="finger_b" pos="-0.02 0 0.08">
        <joint name="finger_b" type="slide" axis="-1 0 0" ref="0.02" range="0.001 0.045"
               limited="true" damping="200" armature="0.05"
               solreflimit="0.002 1" solimplimit="0.95 0.99 0.0005"/>
        <inertial pos="-0.004 0 0.0325" mass="0.05" diaginertia="1.93e-05 1.79e-05 1.93e-06"/>
        <geom name="finger_b_pad" type="box" pos="-0.004 0 0.0325" size="0.004 0.01 0.0325"
              rgba="0.75 0.75 0.78 1" friction="1.0 0.01 0.001" contype="1" conaffinity="1"
              solref="0.004 1"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="finger_a" body2="finger_b"/>
  </contact>

  <actuator>
    <position name="finger_a" joint="finger_a" kp="5000" ctrlrange="-0.02 0.045"
              forcelimited="true" forcerange="-60 60"/>
    <position name="finger_b" joint="finger_b" kp="5000" ctrlrange="-0.02 0.045"
              forcelimited="true" forcerange="-60 60"/>
  </actuator>
</mujoco>
