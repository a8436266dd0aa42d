<!--
  danced simulator: an OP3-class humanoid of primitive shapes, authored by the danced project.

  Joint names, axes, signs and the zero pose (a T-pose, legs straight) follow the ROBOTIS OP3, so a
  robot file written for the OP3 drives this body unchanged. Sizes are the OP3's published link
  lengths (thigh 110 mm, shank 110 mm, shoulder width 120 mm, upper arm 90 mm, about 0.51 m tall);
  masses are the OP3's published per-link masses rounded (about 3.15 kg in all). Geometry is boxes
  and capsules. Everything collides with the floor; the arms also collide with the trunk, head and
  legs (class "arm"), so an arm swung into the body stops there as on the real robot.

  Actuators: one position servo per joint standing for a Dynamixel XM430-W350 at 12 V:
    forcerange 4.1 N m          = stall torque at 12 V (e-manual)
    kp 19 N m/rad               = default Position P Gain 800 -> KPP = 800/128 = 6.25 PWM units per tick;
                                  6.25 * 651.9 ticks/rad / 885 (PWM limit) * 4.1 N m ~ 18.9 N m/rad
    joint damping 0.85 N m s/rad = stall torque / no-load speed (4.1 N m / 46 rpm = 4.82 rad/s),
                                  the motor's back-EMF braking seen at the output
    armature 0.045 kg m^2       = rotor inertia reflected through the 353.5:1 gearbox
  Servo tick convention (the simulator's, not MuJoCo's): 4096 ticks per turn, 2048 at joint zero,
  rising ticks turn the joint in the positive direction of its axis.
-->
<mujoco model="danced_humanoid">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <statistic center="0 0 0.25" extent="0.6"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <global azimuth="150" elevation="-15" offwidth="1280" offheight="720"/>
    <!-- offscreen rendering runs on the CPU: no shadows, no reflections, 2x multisampling -->
    <quality offsamples="2"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.35 0.5 0.7" rgb2="0.05 0.05 0.1" width="256" height="1536"/>
    <texture type="2d" name="floor" builtin="checker" mark="edge" rgb1="0.25 0.3 0.35" rgb2="0.15 0.2 0.25"
      markrgb="0.7 0.7 0.7" width="256" height="256"/>
    <material name="floor" texture="floor" texuniform="true" texrepeat="8 8"/>
    <material name="shell" rgba="0.85 0.85 0.88 1"/>
    <material name="servo" rgba="0.15 0.15 0.17 1"/>
    <material name="accent" rgba="0.9 0.45 0.1 1"/>
  </asset>

  <default>
    <joint damping="0.85" armature="0.045" frictionloss="0.03"/>
    <!-- contact bits: floor 1/2, body 2/(1|4), arms (2|4)/1: body-floor, arm-floor and arm-body touch -->
    <geom contype="2" conaffinity="5" friction="1.0 0.02 0.002" material="shell"/>
    <position kp="19" ctrlrange="-3.14159 3.14159" forcerange="-4.1 4.1"/>
    <default class="servo">
      <geom type="box" material="servo"/>
    </default>
    <default class="arm">
      <geom contype="6" conaffinity="1"/>
    </default>
    <default class="foot">
      <geom type="box" material="accent" friction="1.2 0.02 0.002"/>
    </default>
  </default>

  <worldbody>
    <light pos="0.6 -0.6 1.5" dir="-0.4 0.4 -1" directional="true" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="1" conaffinity="2"/>

    <body name="body_link" pos="0 0 0.28">
      <freejoint name="root"/>
      <site name="torso" size="0.005"/>
      <camera name="track" mode="trackcom" pos="0.9 -0.6 0.15" xyaxes="0.55 0.83 0 -0.1 0.07 0.99"/>
      <!-- trunk: battery, controller and the hip/shoulder servo frames, 1.35 kg -->
      <geom name="trunk" type="box" pos="-0.015 0 0.065" size="0.045 0.062 0.065" mass="1.20"/>
      <geom name="hip_plate" class="servo" pos="-0.005 0 0.004" size="0.03 0.05 0.006" mass="0.15"/>

      <body name="head_pan_link" pos="-0.001 0 0.1365">
        <joint name="head_pan" axis="0 0 1"/>
        <geom class="servo" pos="0 0 0.01" size="0.012 0.014 0.01" mass="0.012"/>
        <body name="head_tilt_link" pos="0.01 0.019 0.0285">
          <joint name="head_tilt" axis="0 -1 0"/>
          <geom name="head" type="box" pos="0.002 -0.019 0.03" size="0.035 0.045 0.032" mass="0.12"/>
          <geom type="cylinder" pos="0.038 -0.019 0.035" euler="0 1.5708 0" size="0.008 0.004" material="accent" mass="0.016"/>
        </body>
      </body>

      <body name="l_sho_pitch_link" pos="-0.001 0.06 0.111">
        <joint name="l_sho_pitch" axis="0 1 0"/>
        <geom class="servo" pos="0 0.008 0" size="0.012 0.01 0.012" mass="0.012"/>
        <body name="l_sho_roll_link" pos="0.019 0.0285 -0.01">
          <joint name="l_sho_roll" axis="-1 0 0"/>
          <geom class="arm" type="capsule" fromto="-0.019 0.01 0 -0.019 0.08 0" size="0.019" mass="0.178"/>
          <body name="l_el_link" pos="0 0.0904 -0.0001">
            <joint name="l_el" axis="1 0 0"/>
            <geom class="arm" type="capsule" fromto="-0.019 0.01 0.004 -0.019 0.12 0.004" size="0.013" mass="0.041"/>
          </body>
        </body>
      </body>

      <body name="r_sho_pitch_link" pos="-0.001 -0.06 0.111">
        <joint name="r_sho_pitch" axis="0 -1 0"/>
        <geom class="servo" pos="0 -0.008 0" size="0.012 0.01 0.012" mass="0.012"/>
        <body name="r_sho_roll_link" pos="0.019 -0.0285 -0.01">
          <joint name="r_sho_roll" axis="-1 0 0"/>
          <geom class="arm" type="capsule" fromto="-0.019 -0.01 0 -0.019 -0.08 0" size="0.019" mass="0.178"/>
          <body name="r_el_link" pos="0 -0.0904 -0.0001">
            <joint name="r_el" axis="1 0 0"/>
            <geom class="arm" type="capsule" fromto="-0.019 -0.01 0.004 -0.019 -0.12 0.004" size="0.013" mass="0.041"/>
          </body>
        </body>
      </body>

      <body name="l_hip_yaw_link" pos="0 0.035 0">
        <joint name="l_hip_yaw" axis="0 0 -1"/>
        <geom class="servo" pos="-0.002 0 -0.008" size="0.012 0.012 0.006" mass="0.012"/>
        <body name="l_hip_roll_link" pos="-0.024 0 -0.0285">
          <joint name="l_hip_roll" axis="-1 0 0"/>
          <geom class="servo" pos="0.024 0.0 -0.005" size="0.026 0.017 0.018" mass="0.179"/>
          <body name="l_hip_pitch_link" pos="0.0241 0.019 0">
            <joint name="l_hip_pitch" axis="0 1 0"/>
            <geom type="capsule" fromto="0 -0.019 -0.02 0 -0.019 -0.09" size="0.018" mass="0.115"/>
            <body name="l_knee_link" pos="0 0 -0.11015">
              <joint name="l_knee" axis="0 1 0"/>
              <geom type="capsule" fromto="0 -0.0195 -0.015 0 -0.0195 -0.095" size="0.016" mass="0.040"/>
              <body name="l_ank_pitch_link" pos="0 0 -0.11">
                <joint name="l_ank_pitch" axis="0 -1 0"/>
                <geom class="servo" pos="0 -0.019 0.006" size="0.026 0.017 0.018" mass="0.179"/>
                <body name="l_ank_roll_link" pos="-0.0241 -0.019 0">
                  <joint name="l_ank_roll" axis="1 0 0"/>
                  <geom name="l_foot" class="foot" pos="0.024 0.0125 -0.026" size="0.062 0.038 0.005" mass="0.069"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="r_hip_yaw_link" pos="0 -0.035 0">
        <joint name="r_hip_yaw" axis="0 0 -1"/>
        <geom class="servo" pos="-0.002 0 -0.008" size="0.012 0.012 0.006" mass="0.012"/>
        <body name="r_hip_roll_link" pos="-0.024 0 -0.0285">
          <joint name="r_hip_roll" axis="-1 0 0"/>
          <geom class="servo" pos="0.024 0.0 -0.005" size="0.026 0.017 0.018" mass="0.179"/>
          <body name="r_hip_pitch_link" pos="0.0241 -0.019 0">
            <joint name="r_hip_pitch" axis="0 -1 0"/>
            <geom type="capsule" fromto="0 0.019 -0.02 0 0.019 -0.09" size="0.018" mass="0.115"/>
            <body name="r_knee_link" pos="0 0 -0.11015">
              <joint name="r_knee" axis="0 -1 0"/>
              <geom type="capsule" fromto="0 0.0195 -0.015 0 0.0195 -0.095" size="0.016" mass="0.040"/>
              <body name="r_ank_pitch_link" pos="0 0 -0.11">
                <joint name="r_ank_pitch" axis="0 1 0"/>
                <geom class="servo" pos="0 0.019 0.006" size="0.026 0.017 0.018" mass="0.179"/>
                <body name="r_ank_roll_link" pos="-0.0241 0.019 0">
                  <joint name="r_ank_roll" axis="1 0 0"/>
                  <geom name="r_foot" class="foot" pos="0.024 -0.0125 -0.026" size="0.062 0.038 0.005" mass="0.069"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="r_sho_pitch" joint="r_sho_pitch"/>
    <position name="l_sho_pitch" joint="l_sho_pitch"/>
    <position name="r_sho_roll" joint="r_sho_roll"/>
    <position name="l_sho_roll" joint="l_sho_roll"/>
    <position name="r_el" joint="r_el"/>
    <position name="l_el" joint="l_el"/>
    <position name="r_hip_yaw" joint="r_hip_yaw"/>
    <position name="l_hip_yaw" joint="l_hip_yaw"/>
    <position name="r_hip_roll" joint="r_hip_roll"/>
    <position name="l_hip_roll" joint="l_hip_roll"/>
    <position name="r_hip_pitch" joint="r_hip_pitch"/>
    <position name="l_hip_pitch" joint="l_hip_pitch"/>
    <position name="r_knee" joint="r_knee"/>
    <position name="l_knee" joint="l_knee"/>
    <position name="r_ank_pitch" joint="r_ank_pitch"/>
    <position name="l_ank_pitch" joint="l_ank_pitch"/>
    <position name="r_ank_roll" joint="r_ank_roll"/>
    <position name="l_ank_roll" joint="l_ank_roll"/>
    <position name="head_pan" joint="head_pan"/>
    <position name="head_tilt" joint="head_tilt"/>
  </actuator>

  <keyframe>
    <!-- standing, arms down (the OP3's l_sho_roll +1.3 / r_sho_roll -1.3), legs straight -->
    <key name="stand"
      qpos="0 0 0.2795 1 0 0 0
            0 0
            0 1.3 0
            0 -1.3 0
            0 0 0 0 0 0
            0 0 0 0 0 0"
      ctrl="0 0 -1.3 1.3 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
