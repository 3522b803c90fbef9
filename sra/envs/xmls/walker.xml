<!-- An ant-like quadruped for sra.envs.walker: a spherical torso on a free joint and four legs at the diagonals,
     each a hip (yaw about the vertical: swings the leg forward and back) and a knee (about the horizontal axis
     across the leg, positive bends the lower leg down), driven by position actuators.

     Geometry follows brax's ant (hips 0.28 out along the diagonals, upper legs 0.28, lower legs 0.57, hip range
     ±30°, knee range 30°..70°), with explicit masses (4.8 kg in all) instead of the ant's density 5 and armature
     1, so that the position servos' gains mean something physical. Every knee axis is z × (the leg's direction),
     so one knee range fits all four legs.

     Contacts: only the lower legs (capsules; their tips are the feet) and the torso (a sphere, so a flipped walker
     lies on its back instead of sinking through the floor) against the plane: contype 1 / conaffinity 0 on the
     bodies and 0 / 1 on the floor, so no body pair is ever tested against another. MJX then collides 4
     capsule-plane and 1 sphere-plane pair per step. -->
<mujoco model="walker">
  <compiler angle="degree" autolimits="true"/>
  <!-- MJX-friendly solver settings as in MuJoCo Playground's locomotion tasks. -->
  <option timestep="0.01" iterations="4" ls_iterations="8">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <geom contype="0" conaffinity="0" condim="3" friction="1 0.5 0.5" rgba="0.4 0.33 0.26 1"/>
    <!-- Armature 0.01 and damping 0.1 keep the stiff servos stable at dt 0.01 with explicit damping. -->
    <joint type="hinge" armature="0.01" damping="0.1"/>
    <default class="hip">
      <joint axis="0 0 1" range="-30 30"/>
    </default>
    <default class="knee">
      <joint range="30 70"/>
    </default>
    <default class="upper">
      <geom type="capsule" size="0.05" mass="0.25"/>
    </default>
    <default class="lower">
      <geom type="capsule" size="0.05" mass="0.35" contype="1"/>
    </default>
    <!-- kp 60 N·m/rad sags a knee ~4° under the standing load (~4 N·m); kv 2 N·m·s/rad damps it to ζ ≈ 0.6;
         the torque limit of 15 N·m is a hobby-servo-sized actuator. -->
    <position kp="60" kv="2" forcerange="-15 15"/>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="1" rgba="0.5 0.5 0.5 1"/>
    <body name="torso" pos="0 0 0.6">
      <freejoint name="root"/>
      <geom name="torso" type="sphere" size="0.25" mass="2.0" contype="1"/>
      <camera name="track" mode="trackcom" pos="0 -3 0.5" xyaxes="1 0 0 0 0.2 1"/>

      <geom name="hip_mount_fl" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.05" mass="0.1"/>
      <body name="thigh_fl" pos="0.2 0.2 0">
        <joint name="hip_fl" class="hip"/>
        <geom name="thigh_fl" class="upper" fromto="0 0 0 0.2 0.2 0"/>
        <body name="shin_fl" pos="0.2 0.2 0">
          <joint name="knee_fl" class="knee" axis="-1 1 0"/>
          <geom name="shin_fl" class="lower" fromto="0 0 0 0.4 0.4 0"/>
        </body>
      </body>

      <geom name="hip_mount_fr" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.05" mass="0.1"/>
      <body name="thigh_fr" pos="0.2 -0.2 0">
        <joint name="hip_fr" class="hip"/>
        <geom name="thigh_fr" class="upper" fromto="0 0 0 0.2 -0.2 0"/>
        <body name="shin_fr" pos="0.2 -0.2 0">
          <joint name="knee_fr" class="knee" axis="1 1 0"/>
          <geom name="shin_fr" class="lower" fromto="0 0 0 0.4 -0.4 0"/>
        </body>
      </body>

      <geom name="hip_mount_bl" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.05" mass="0.1"/>
      <body name="thigh_bl" pos="-0.2 0.2 0">
        <joint name="hip_bl" class="hip"/>
        <geom name="thigh_bl" class="upper" fromto="0 0 0 -0.2 0.2 0"/>
        <body name="shin_bl" pos="-0.2 0.2 0">
          <joint name="knee_bl" class="knee" axis="-1 -1 0"/>
          <geom name="shin_bl" class="lower" fromto="0 0 0 -0.4 0.4 0"/>
        </body>
      </body>

      <geom name="hip_mount_br" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.05" mass="0.1"/>
      <body name="thigh_br" pos="-0.2 -0.2 0">
        <joint name="hip_br" class="hip"/>
        <geom name="thigh_br" class="upper" fromto="0 0 0 -0.2 -0.2 0"/>
        <body name="shin_br" pos="-0.2 -0.2 0">
          <joint name="knee_br" class="knee" axis="1 -1 0"/>
          <geom name="shin_br" class="lower" fromto="0 0 0 -0.4 -0.4 0"/>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- One servo per hinge, in qpos order (leg by leg: hip, knee); inheritrange: ctrlrange = the joint range. -->
  <actuator>
    <position name="hip_fl" joint="hip_fl" inheritrange="1"/>
    <position name="knee_fl" joint="knee_fl" inheritrange="1"/>
    <position name="hip_fr" joint="hip_fr" inheritrange="1"/>
    <position name="knee_fr" joint="knee_fr" inheritrange="1"/>
    <position name="hip_bl" joint="hip_bl" inheritrange="1"/>
    <position name="knee_bl" joint="knee_bl" inheritrange="1"/>
    <position name="hip_br" joint="hip_br" inheritrange="1"/>
    <position name="knee_br" joint="knee_br" inheritrange="1"/>
  </actuator>
</mujoco>
