<!--
  The whole scene: ground, light and options. gyromj.model attaches launcher.xml to the world and
  gyro_platform.xml to the pedestal (or, as an option, the turret), then writes the parameter set.
-->
<mujoco model="gyromj_scene">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <!-- Integrator and timestep are scenario settings (RK4 at 1e-4 s by default: see README). -->
  <option timestep="1e-4" integrator="RK4">
    <!-- No collisions: the tyres are point followers and nothing else touches. -->
    <flag contact="disable" energy="enable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.45 0.42 0.36" rgb2="0.4 0.37 0.31" width="512" height="512"/>
    <material name="ground" texture="grid" texrepeat="1 1" texuniform="true"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 20" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="0 0 0.05" material="ground" contype="0" conaffinity="0"/>
    <camera name="chase" pos="-9 -7 5" xyaxes="0.6 -0.8 0 0.35 0.27 0.9" mode="trackcom"/>
  </worldbody>
</mujoco>
