<!--
  Floor scene: a checkered ground plane at z = 0 (the robot base stands on it, at the world
  origin), a directional light and a head light, no skybox.

  Camera "overview" looks at the robot (point 0 0 0.6) from about 2.5 m, front right and
  above; the free camera starts on the same view. The offscreen buffer holds 640x480 frames
  for headless video.
-->
<mujoco model="floor">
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
    <camera name="overview" mode="fixed" pos="1.8 1.5 1.3"
            xyaxes="-0.640184 0.768221 0 -0.219904 -0.183254 0.958155"/>
  </worldbody>
</mujoco>
