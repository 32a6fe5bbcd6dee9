<!--
  The elastic launcher of a self-propelled anti-aircraft missile system (Koruba, Dziopa & Krzysztofik 2010,
  sections 1-2): a vehicle on four suspension corners with point-follower tyres, a pedestal on four
  spring-damper elements k_w11..k_w14, and a turret (turret platform + four-rail guide system with four
  missiles) on four more, k_w21..k_w24.

  This file holds the mechanism's structure: bodies, joints, sites, tendons, actuators and sensors, all
  named. Every physical number in it (masses, inertias, attachment points, stiffnesses, lengths) is a
  placeholder: gyromj.model writes the values of the parameter set (gyromj/parameters.py) by name before
  compiling. Read the values with `gyromj params` or from the compiled MjModel, never from here.

  The world frame travels with the vehicle at V_p (a Galilean frame: for constant V_p the dynamics are the
  same), and the road slides under the four road followers; gyromj.road gives the height under each wheel.

  Axes: z up, x forward (driving direction), y to the left. The paper's pitch (about its lateral z axis) is
  a rotation about y here; its tilt (about its longitudinal x axis) is a rotation about x.
-->
<mujoco model="launcher">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <default>
    <default class="launcher">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
      <site group="4" size="0.02"/>
      <default class="vehicle_visual">
        <geom rgba="0.36 0.42 0.28 1"/>
      </default>
      <default class="wheel_visual">
        <geom type="cylinder" rgba="0.12 0.12 0.12 1"/>
      </default>
      <default class="launcher_visual">
        <geom rgba="0.45 0.5 0.36 1"/>
      </default>
      <!-- Translucent casings: the gyro platform inside the pedestal and the missiles in the rail guide show. -->
      <default class="casing_visual">
        <geom rgba="0.45 0.5 0.36 0.3"/>
      </default>
      <default class="missile_visual">
        <geom type="cylinder" rgba="0.85 0.85 0.8 1"/>
      </default>
      <default class="mount">
        <tendon width="0.012" rgba="0.9 0.6 0.1 1"/>
      </default>
      <default class="tyre">
        <tendon width="0.02" rgba="0.2 0.2 0.2 1"/>
      </default>
      <default class="imu">
        <site type="box" size="0.02 0.02 0.01" rgba="1 0 0 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Road followers: kinematic points at the road height under each wheel (moved by the run loop). -->
    <body name="road_fl" mocap="true" childclass="launcher"><site name="road_fl"/></body>
    <body name="road_fr" mocap="true" childclass="launcher"><site name="road_fr"/></body>
    <body name="road_rl" mocap="true" childclass="launcher"><site name="road_rl"/></body>
    <body name="road_rr" mocap="true" childclass="launcher"><site name="road_rr"/></body>

    <body name="vehicle" childclass="launcher">
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <joint name="vehicle_heave" type="slide" axis="0 0 1"/>
      <joint name="vehicle_pitch" type="hinge" axis="0 1 0"/>
      <joint name="vehicle_roll" type="hinge" axis="1 0 0"/>
      <geom name="vehicle_hull" type="box" size="1 1 1" class="vehicle_visual"/>
      <site name="vehicle_imu" class="imu"/>

      <body name="wheel_fl">
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <joint name="suspension_fl" type="slide" axis="0 0 1"/>
        <geom name="wheel_fl" size="1 1" euler="1.5707963267948966 0 0" class="wheel_visual"/>
        <site name="wheel_fl"/>
      </body>
      <body name="wheel_fr">
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <joint name="suspension_fr" type="slide" axis="0 0 1"/>
        <geom name="wheel_fr" size="1 1" euler="1.5707963267948966 0 0" class="wheel_visual"/>
        <site name="wheel_fr"/>
      </body>
      <body name="wheel_rl">
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <joint name="suspension_rl" type="slide" axis="0 0 1"/>
        <geom name="wheel_rl" size="1 1" euler="1.5707963267948966 0 0" class="wheel_visual"/>
        <site name="wheel_rl"/>
      </body>
      <body name="wheel_rr">
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <joint name="suspension_rr" type="slide" axis="0 0 1"/>
        <geom name="wheel_rr" size="1 1" euler="1.5707963267948966 0 0" class="wheel_visual"/>
        <site name="wheel_rr"/>
      </body>

      <!-- Lower ends of the pedestal's four spring-damper elements (k_w11..k_w14). -->
      <site name="vehicle_pedestal_mount_1"/>
      <site name="vehicle_pedestal_mount_2"/>
      <site name="vehicle_pedestal_mount_3"/>
      <site name="vehicle_pedestal_mount_4"/>

      <!-- Pedestal (m_w, I_wx, I_wz): vertical, pitch and tilt about its centre of mass S_w. -->
      <body name="pedestal">
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <joint name="pedestal_z" type="slide" axis="0 0 1"/>
        <joint name="pedestal_pitch" type="hinge" axis="0 1 0"/>
        <joint name="pedestal_tilt" type="hinge" axis="1 0 0"/>
        <geom name="pedestal_body" type="box" size="1 1 1" class="casing_visual"/>
        <site name="pedestal_imu" class="imu"/>
        <site name="pedestal_mount_1"/>
        <site name="pedestal_mount_2"/>
        <site name="pedestal_mount_3"/>
        <site name="pedestal_mount_4"/>
        <site name="pedestal_turret_mount_1"/>
        <site name="pedestal_turret_mount_2"/>
        <site name="pedestal_turret_mount_3"/>
        <site name="pedestal_turret_mount_4"/>
        <site name="tgp_mount_pedestal"/>

        <!-- Turret: vertical, pitch and tilt about its centre of mass S_v. The body itself is the frame
             of those three motions; its mass is that of its parts below. -->
        <body name="turret">
          <joint name="turret_z" type="slide" axis="0 0 1"/>
          <joint name="turret_pitch" type="hinge" axis="0 1 0"/>
          <joint name="turret_tilt" type="hinge" axis="1 0 0"/>
          <site name="turret_imu" class="imu"/>
          <site name="turret_mount_1"/>
          <site name="turret_mount_2"/>
          <site name="turret_mount_3"/>
          <site name="turret_mount_4"/>
          <site name="tgp_mount_turret"/>

          <!-- Turret platform (m_pl), turned by the azimuth psi_pv. -->
          <body name="turret_platform">
            <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
            <geom name="turret_platform_body" type="cylinder" size="1 1" class="launcher_visual"/>

            <!-- Four-rail guide system (m_pr), raised by the elevation theta_pv. Rails along its x. -->
            <body name="rail_guide">
              <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
              <geom name="rail_guide_body" type="box" size="1 1 1" class="casing_visual"/>
              <body name="missile_1">
                <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
                <joint name="missile_1_rail" type="slide" axis="1 0 0"/>
                <geom name="missile_1_body" size="1 1" euler="0 1.5707963267948966 0" class="missile_visual"/>
              </body>
              <body name="missile_2">
                <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
                <joint name="missile_2_rail" type="slide" axis="1 0 0"/>
                <geom name="missile_2_body" size="1 1" euler="0 1.5707963267948966 0" class="missile_visual"/>
              </body>
              <body name="missile_3">
                <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
                <joint name="missile_3_rail" type="slide" axis="1 0 0"/>
                <geom name="missile_3_body" size="1 1" euler="0 1.5707963267948966 0" class="missile_visual"/>
              </body>
              <body name="missile_4">
                <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
                <joint name="missile_4_rail" type="slide" axis="1 0 0"/>
                <geom name="missile_4_body" size="1 1" euler="0 1.5707963267948966 0" class="missile_visual"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Latches: each missile is held at the back of its rail until its launch releases the constraint. -->
  <equality>
    <joint name="missile_1_latch" joint1="missile_1_rail"/>
    <joint name="missile_2_latch" joint1="missile_2_rail"/>
    <joint name="missile_3_latch" joint1="missile_3_rail"/>
    <joint name="missile_4_latch" joint1="missile_4_rail"/>
  </equality>

  <tendon>
    <!-- Point-follower tyres: a vertical spring from the road point to the wheel centre. -->
    <spatial name="tyre_fl" class="tyre"><site site="road_fl"/><site site="wheel_fl"/></spatial>
    <spatial name="tyre_fr" class="tyre"><site site="road_fr"/><site site="wheel_fr"/></spatial>
    <spatial name="tyre_rl" class="tyre"><site site="road_rl"/><site site="wheel_rl"/></spatial>
    <spatial name="tyre_rr" class="tyre"><site site="road_rr"/><site site="wheel_rr"/></spatial>
    <!-- Pedestal elements k_w11..k_w14 and turret elements k_w21..k_w24, each between its two sites. -->
    <spatial name="pedestal_mount_1" class="mount"><site site="vehicle_pedestal_mount_1"/><site site="pedestal_mount_1"/></spatial>
    <spatial name="pedestal_mount_2" class="mount"><site site="vehicle_pedestal_mount_2"/><site site="pedestal_mount_2"/></spatial>
    <spatial name="pedestal_mount_3" class="mount"><site site="vehicle_pedestal_mount_3"/><site site="pedestal_mount_3"/></spatial>
    <spatial name="pedestal_mount_4" class="mount"><site site="vehicle_pedestal_mount_4"/><site site="pedestal_mount_4"/></spatial>
    <spatial name="turret_mount_1" class="mount"><site site="pedestal_turret_mount_1"/><site site="turret_mount_1"/></spatial>
    <spatial name="turret_mount_2" class="mount"><site site="pedestal_turret_mount_2"/><site site="turret_mount_2"/></spatial>
    <spatial name="turret_mount_3" class="mount"><site site="pedestal_turret_mount_3"/><site site="turret_mount_3"/></spatial>
    <spatial name="turret_mount_4" class="mount"><site site="pedestal_turret_mount_4"/><site site="turret_mount_4"/></spatial>
  </tendon>

  <sensor>
    <gyro name="vehicle_imu_gyro" site="vehicle_imu"/>
    <accelerometer name="vehicle_imu_accel" site="vehicle_imu"/>
    <gyro name="pedestal_imu_gyro" site="pedestal_imu"/>
    <accelerometer name="pedestal_imu_accel" site="pedestal_imu"/>
    <gyro name="turret_imu_gyro" site="turret_imu"/>
    <accelerometer name="turret_imu_accel" site="turret_imu"/>
    <framequat name="vehicle_attitude" objtype="site" objname="vehicle_imu"/>
    <framequat name="pedestal_attitude" objtype="site" objname="pedestal_imu"/>
    <framequat name="turret_attitude" objtype="site" objname="turret_imu"/>
    <frameangacc name="pedestal_angacc" objtype="site" objname="pedestal_imu"/>
    <frameangacc name="turret_angacc" objtype="site" objname="turret_imu"/>
    <tendonpos name="tyre_fl_length" tendon="tyre_fl"/>
    <tendonpos name="tyre_fr_length" tendon="tyre_fr"/>
    <tendonpos name="tyre_rl_length" tendon="tyre_rl"/>
    <tendonpos name="tyre_rr_length" tendon="tyre_rr"/>
    <jointpos name="missile_1_rail_pos" joint="missile_1_rail"/>
    <jointpos name="missile_2_rail_pos" joint="missile_2_rail"/>
    <jointpos name="missile_3_rail_pos" joint="missile_3_rail"/>
    <jointpos name="missile_4_rail_pos" joint="missile_4_rail"/>
  </sensor>
</mujoco>
