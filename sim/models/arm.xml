<!--
  danced simulator: an SO-101-class 6-joint desk arm of primitive shapes, authored by the danced project.

  Six Feetech STS3215 servos (7.4 V, 1:345): shoulder_pan (id 1), shoulder_lift (2), elbow_flex (3),
  wrist_flex (4), wrist_roll (5), gripper (6). Link lengths are the SO-101's (shoulder height 0.12 m,
  upper arm 0.116 m, forearm 0.135 m, wrist to jaw tip about 0.1 m); every link carries a 55 g servo.
  Zero pose: the arm points straight up (as robots/arm.toml); positive shoulder_lift, elbow_flex and
  wrist_flex tilt forward (+x), positive gripper opens the jaw. The base is bolted to the table.

  Actuators standing for an STS3215 at 7.4 V:
    forcerange 1.9 N m           = stall torque 19.5 kg cm
    kp 11 N m/rad                = stall torque reached at about 10 degrees of error (P coefficient 32)
    joint damping 0.4 N m s/rad  = stall torque / no-load speed (0.222 s per 60 degrees = 4.7 rad/s)
    armature 0.02 kg m^2         = rotor inertia reflected through the 345:1 gearbox
  Servo tick convention: 4096 ticks per turn, 2048 at joint zero, rising ticks = positive about the axis.
-->
<mujoco model="danced_arm">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <statistic center="0 0 0.2" extent="0.6"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <global azimuth="135" elevation="-20" offwidth="1280" offheight="720"/>
    <!-- offscreen rendering runs on the CPU: no shadows, no reflections, 2x multisampling -->
    <quality offsamples="2"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.35 0.5 0.7" rgb2="0.05 0.05 0.1" width="256" height="1536"/>
    <texture type="2d" name="floor" builtin="checker" mark="edge" rgb1="0.3 0.28 0.25" rgb2="0.22 0.2 0.18"
      markrgb="0.7 0.7 0.7" width="256" height="256"/>
    <material name="floor" texture="floor" texuniform="true" texrepeat="8 8"/>
    <material name="shell" rgba="0.95 0.85 0.2 1"/>
    <material name="servo" rgba="0.15 0.15 0.17 1"/>
  </asset>

  <default>
    <joint damping="0.4" armature="0.02" frictionloss="0.02"/>
    <geom contype="2" conaffinity="1" material="shell"/>
    <position kp="11" ctrlrange="-3.14159 3.14159" forcerange="-1.9 1.9"/>
    <default class="servo">
      <geom type="box" size="0.012 0.02 0.0225" material="servo" mass="0.055"/>
    </default>
  </default>

  <worldbody>
    <light pos="0.6 -0.6 1.5" dir="-0.4 0.4 -1" directional="true" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <geom name="table" type="plane" size="0 0 0.05" material="floor" contype="1" conaffinity="2"/>
    <camera name="track" pos="0.7 -0.5 0.35" xyaxes="0.58 0.81 0 -0.25 0.18 0.95"/>

    <body name="base" pos="0 0 0">
      <geom type="cylinder" pos="0 0 0.02" size="0.05 0.02" mass="0.3"/>
      <body name="shoulder" pos="0 0 0.04">
        <joint name="shoulder_pan" axis="0 0 1"/>
        <geom class="servo" pos="0 0 0.025"/>
        <geom type="box" pos="0 0 0.06" size="0.02 0.03 0.02" mass="0.04"/>
        <body name="upper_arm" pos="0 0 0.08">
          <joint name="shoulder_lift" axis="0 1 0"/>
          <geom class="servo" pos="0 0 0"/>
          <geom type="capsule" fromto="0 0 0.02 0 0 0.1" size="0.016" mass="0.05"/>
          <body name="forearm" pos="0 0 0.116">
            <joint name="elbow_flex" axis="0 1 0"/>
            <geom class="servo" pos="0 0 0"/>
            <geom type="capsule" fromto="0 0 0.02 0 0 0.12" size="0.014" mass="0.045"/>
            <body name="wrist" pos="0 0 0.135">
              <joint name="wrist_flex" axis="0 1 0"/>
              <geom class="servo" pos="0 0 0"/>
              <body name="hand" pos="0 0 0.04">
                <joint name="wrist_roll" axis="0 0 1"/>
                <geom class="servo" pos="0 0 0.01" euler="0 0 1.5708"/>
                <geom name="fixed_jaw" type="box" pos="0.012 0 0.06" size="0.004 0.012 0.035" mass="0.02"/>
                <body name="jaw" pos="-0.01 0 0.03">
                  <joint name="gripper" axis="0 -1 0" range="-0.2 1.8"/>
                  <geom name="moving_jaw" type="box" pos="0 0 0.03" size="0.004 0.012 0.03" mass="0.015"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="shoulder_pan" joint="shoulder_pan"/>
    <position name="shoulder_lift" joint="shoulder_lift"/>
    <position name="elbow_flex" joint="elbow_flex"/>
    <position name="wrist_flex" joint="wrist_flex"/>
    <position name="wrist_roll" joint="wrist_roll"/>
    <position name="gripper" joint="gripper"/>
  </actuator>

  <keyframe>
    <key name="stand" qpos="0 0 0 0 0 0" ctrl="0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
