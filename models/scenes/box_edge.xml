<!--
  Box-edge scene: the floor scene (checkered ground plane at z = 0, lights, camera "overview")
  with a 0.24 x 0.24 x 0.70 m box standing on the floor in front of the robot, its vertical
  edge nearest the base at (0.63, 0.28) [m]. The edge pokes about 5 cm into the straight path
  of a TX90 tool tip moving from the start pose of the closed-loop tests to a target behind
  the box, so a reach past it must go around the edge (tests/test_avoidance.py).

  The box geom is named "box"; wbcf.collision.CollisionModel.from_description makes every
  collision geom of a scene a static obstacle named after it (and the floor a box whose top
  face is the plane).
-->
<mujoco model="box_edge">
  <visual>
    <global offwidth="640" offheight="480" azimuth="-140" elevation="-17"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <rgba haze="0.15 0.25 0.35 1"/>
  </visual>

  <statistic center="0 0 0.6" extent="1.65"/>

  <asset>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.25 0.3 0.35"
             rgb2="0.15 0.18 0.22" width="512" height="512" mark="edge" markrgb="0.3 0.35 0.4"/>
    <material name="floor" texture="checker" texrepeat="4 4" texuniform="true"
              reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" type="directional" diffuse="0.6 0.6 0.6"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="1"
          conaffinity="1"/>
    <geom name="box" type="box" pos="0.75 0.40 0.35" size="0.12 0.12 0.35"
          rgba="0.75 0.35 0.25 1" contype="1" conaffinity="1"/>
    <camera name="overview" mode="fixed" pos="1.8 1.5 1.3"
            xyaxes="-0.640184 0.768221 0 -0.219904 -0.183254 0.958155"/>
  </worldbody>
</mujoco>
