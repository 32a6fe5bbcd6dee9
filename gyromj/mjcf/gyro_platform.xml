<!--
  The three-axis gyro platform (TGP) of Koruba, Dziopa & Krzysztofik 2010, section 4: outer frame (yaw psi_p),
  inner frame (pitch theta_p) and platform (roll phi_p) on orthogonal axes, each with a correction motor, an
  angle sensor and bearing friction; an instrument payload on the platform; and two two-axis gimballed
  gyroscopes whose rotors spin along the platform's x (gyro 1) and y (gyro 2), each with a torquer on both
  gimbal axes and a speed-controlled spin motor.

  Structure only: every physical number here is a placeholder that gyromj.model overwrites from the
  parameter set (gyromj/parameters.py). The gyroscopic coupling comes from the spinning rotor bodies
  (MuJoCo's bias forces), not from any hand-written term.

  Axes at zero angles: x forward, y left, z up, as the body the platform is mounted on.
-->
<mujoco model="gyro_platform">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <default>
    <default class="tgp">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
      <site group="4" size="0.01"/>
      <default class="platform_gimbal">
        <joint type="hinge"/>
        <motor group="1"/>
      </default>
      <default class="gyro_gimbal">
        <joint type="hinge"/>
        <motor group="2"/>
      </default>
      <default class="gyro_rotor">
        <joint type="hinge"/>
        <velocity group="3"/>
      </default>
      <default class="frame_visual">
        <geom rgba="0.6 0.62 0.66 1"/>
      </default>
      <default class="platform_visual">
        <geom rgba="0.2 0.35 0.6 1"/>
      </default>
      <default class="payload_visual">
        <geom rgba="0.15 0.15 0.18 1"/>
      </default>
      <default class="rotor_visual">
        <geom rgba="0.75 0.55 0.2 1"/>
      </default>
      <default class="marker_visual">
        <geom rgba="0.9 0.1 0.1 1"/>
      </default>
      <default class="tgp_imu">
        <site type="box" size="0.01 0.01 0.005" rgba="1 0 0 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="outer_frame" childclass="tgp">
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <joint name="platform_yaw" axis="0 0 1" class="platform_gimbal"/>
      <geom name="outer_frame" type="box" size="1 1 1" class="frame_visual"/>
      <body name="inner_frame">
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <joint name="platform_pitch" axis="0 1 0" class="platform_gimbal"/>
        <geom name="inner_frame" type="box" size="1 1 1" class="frame_visual"/>
        <body name="platform">
          <!-- The platform's own centre of mass sits l_p from the centre of rotation (mass imbalance). -->
          <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
          <joint name="platform_roll" axis="1 0 0" class="platform_gimbal"/>
          <geom name="platform_deck" type="box" size="1 1 1" class="platform_visual"/>
          <site name="platform_imu" class="tgp_imu"/>

          <!-- Instrument payload: the paper's "independent observation base". -->
          <body name="payload">
            <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
            <geom name="payload_box" type="box" size="1 1 1" class="payload_visual"/>
          </body>

          <!-- Gyroscope 1: rotor axis along the platform's x; outer gimbal about z, inner about y. -->
          <body name="gyro1_outer_frame">
            <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
            <joint name="gyro1_outer" axis="0 0 1" class="gyro_gimbal"/>
            <geom name="gyro1_outer_frame" type="cylinder" size="1 1" class="frame_visual"/>
            <body name="gyro1_inner_frame">
              <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
              <joint name="gyro1_inner" axis="0 1 0" class="gyro_gimbal"/>
              <geom name="gyro1_inner_frame" type="box" size="1 1 1" class="frame_visual"/>
              <body name="gyro1_rotor">
                <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
                <joint name="gyro1_spin" axis="1 0 0" class="gyro_rotor"/>
                <geom name="gyro1_rotor" type="cylinder" size="1 1" euler="0 1.5707963267948966 0" class="rotor_visual"/>
                <geom name="gyro1_rotor_marker" type="box" size="1 1 1" class="marker_visual"/>
              </body>
            </body>
          </body>

          <!-- Gyroscope 2: rotor axis along the platform's y; outer gimbal about z, inner about x. -->
          <body name="gyro2_outer_frame">
            <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
            <joint name="gyro2_outer" axis="0 0 1" class="gyro_gimbal"/>
            <geom name="gyro2_outer_frame" type="cylinder" size="1 1" class="frame_visual"/>
            <body name="gyro2_inner_frame">
              <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
              <joint name="gyro2_inner" axis="1 0 0" class="gyro_gimbal"/>
              <geom name="gyro2_inner_frame" type="box" size="1 1 1" class="frame_visual"/>
              <body name="gyro2_rotor">
                <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
                <joint name="gyro2_spin" axis="0 1 0" class="gyro_rotor"/>
                <geom name="gyro2_rotor" type="cylinder" size="1 1" euler="1.5707963267948966 0 0" class="rotor_visual"/>
                <geom name="gyro2_rotor_marker" type="box" size="1 1 1" class="marker_visual"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Correction motors of the platform axes (M_kp1..3) and the gyro torquers (M_kg), N m. -->
    <motor name="platform_yaw" joint="platform_yaw" class="platform_gimbal"/>
    <motor name="platform_pitch" joint="platform_pitch" class="platform_gimbal"/>
    <motor name="platform_roll" joint="platform_roll" class="platform_gimbal"/>
    <motor name="gyro1_outer" joint="gyro1_outer" class="gyro_gimbal"/>
    <motor name="gyro1_inner" joint="gyro1_inner" class="gyro_gimbal"/>
    <motor name="gyro2_outer" joint="gyro2_outer" class="gyro_gimbal"/>
    <motor name="gyro2_inner" joint="gyro2_inner" class="gyro_gimbal"/>
    <!-- Spin motors: velocity servos holding n_g (ctrl is the commanded spin rate, rad/s). -->
    <velocity name="gyro1_spin" joint="gyro1_spin" class="gyro_rotor"/>
    <velocity name="gyro2_spin" joint="gyro2_spin" class="gyro_rotor"/>
  </actuator>

  <sensor>
    <jointpos name="platform_yaw_angle" joint="platform_yaw"/>
    <jointpos name="platform_pitch_angle" joint="platform_pitch"/>
    <jointpos name="platform_roll_angle" joint="platform_roll"/>
    <jointvel name="platform_yaw_rate" joint="platform_yaw"/>
    <jointvel name="platform_pitch_rate" joint="platform_pitch"/>
    <jointvel name="platform_roll_rate" joint="platform_roll"/>
    <jointpos name="gyro1_outer_angle" joint="gyro1_outer"/>
    <jointpos name="gyro1_inner_angle" joint="gyro1_inner"/>
    <jointpos name="gyro2_outer_angle" joint="gyro2_outer"/>
    <jointpos name="gyro2_inner_angle" joint="gyro2_inner"/>
    <jointvel name="gyro1_outer_rate" joint="gyro1_outer"/>
    <jointvel name="gyro1_inner_rate" joint="gyro1_inner"/>
    <jointvel name="gyro2_outer_rate" joint="gyro2_outer"/>
    <jointvel name="gyro2_inner_rate" joint="gyro2_inner"/>
    <jointvel name="gyro1_spin_rate" joint="gyro1_spin"/>
    <jointvel name="gyro2_spin_rate" joint="gyro2_spin"/>
    <gyro name="platform_imu_gyro" site="platform_imu"/>
    <accelerometer name="platform_imu_accel" site="platform_imu"/>
    <framequat name="platform_attitude" objtype="site" objname="platform_imu"/>
  </sensor>
</mujoco>
