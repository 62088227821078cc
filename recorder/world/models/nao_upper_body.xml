<!-- Nao upper body, our own MJCF with primitive geoms only.
     Dimensions, axes and limits from Aldebaran's Nao documentation (DESIGN §3), in metres and radians.
     Torso frame: x forward, y left, z up; the torso body sits at the world origin, so world = torso frame. -->
<mujoco model="nao_upper_body">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <joint damping="0.05" armature="0.002" frictionloss="0.001"/>
    <geom contype="0" conaffinity="0" rgba="0.85 0.85 0.88 1"/>
    <position kp="30" kv="0.8" inheritrange="1"/>
    <site size="0.012" rgba="1 0.2 0.2 1"/>
    <!-- Self-collision: the arms collide with the torso and head and with each other, not with themselves
         (bits: 1 = torso/head, 2 = left arm, 4 = right arm). -->
    <default class="body"><geom contype="1" conaffinity="6"/></default>
    <default class="left_arm"><geom contype="2" conaffinity="5"/></default>
    <default class="right_arm"><geom contype="4" conaffinity="3"/></default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.3 0.32 0.35" rgb2="0.25 0.27 0.3" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light name="key" pos="0.5 0 1.5" dir="-0.3 0 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.35" size="2 2 0.01" material="grid"/>
    <body name="torso" pos="0 0 0">
      <inertial pos="0 0 0.04" mass="1.05" diaginertia="0.008 0.007 0.004"/>
      <geom name="torso" class="body" type="box" pos="-0.01 0 0.03" size="0.045 0.07 0.08"/>
      <geom name="neck" class="body" type="capsule" fromto="0 0 0.09 0 0 0.1265" size="0.015"/>
      <body name="HeadYawLink" pos="0 0 0.1265">
        <joint name="HeadYaw" axis="0 0 1" range="-2.0857 2.0857"/>
        <inertial pos="0 0 0.01" mass="0.06" diaginertia="0.0001 0.0001 0.0001"/>
        <body name="Head" pos="0 0 0">
          <joint name="HeadPitch" axis="0 1 0" range="-0.6720 0.5149"/>
          <inertial pos="0 0 0.055" mass="0.6" diaginertia="0.0026 0.0027 0.0016"/>
          <geom name="head" class="body" type="sphere" pos="0 0 0.055" size="0.055"/>
          <!-- bottom camera: (50.71, 0, 17.74) mm in the head frame, pitched down 39.7 deg; MuJoCo cameras
               look along -z with +y up, hence xyaxes = (right = -y) and (up = (sin a, 0, cos a)). -->
          <camera name="bottom_camera" pos="0.05071 0 0.01774" xyaxes="0 -1 0 0.638767 0 0.769400" fovy="47.64"/>
        </body>
      </body>
      <body name="LShoulder" pos="0 0.098 0.100">
        <joint name="LShoulderPitch" axis="0 1 0" range="-2.0857 2.0857"/>
        <inertial pos="0 0 0" mass="0.07" diaginertia="0.00003 0.00003 0.00003"/>
        <body name="LBiceps" pos="0 0 0">
          <joint name="LShoulderRoll" axis="0 0 1" range="-0.3142 1.3265"/>
          <inertial pos="0.05 0.005 0" mass="0.16" diaginertia="0.00009 0.0003 0.0003"/>
          <geom name="LBiceps" class="left_arm" type="capsule" fromto="0 0 0 0.105 0 0" size="0.022"/>
          <body name="LElbow" pos="0.105 0.015 0">
            <joint name="LElbowYaw" axis="1 0 0" range="-2.0857 2.0857"/>
            <inertial pos="0 0 0" mass="0.06" diaginertia="0.00002 0.00002 0.00002"/>
            <body name="LForeArm" pos="0 0 0">
              <joint name="LElbowRoll" axis="0 0 1" range="-1.5446 -0.0349"/>
              <inertial pos="0.03 0 0" mass="0.08" diaginertia="0.00003 0.0001 0.0001"/>
              <geom name="LForeArm" class="left_arm" type="capsule" fromto="0 0 0 0.05595 0 0" size="0.02"/>
              <body name="LHand" pos="0.05595 0 0">
                <inertial pos="0.035 0 -0.005" mass="0.185" diaginertia="0.00007 0.0001 0.0001"/>
                <geom name="LHand" class="left_arm" type="box" pos="0.03 0 -0.004" size="0.03 0.018 0.008"/>
                <!-- marker on the hand point; its +z axis is the marker's normal -->
                <site name="hand_left" pos="0.05775 0 -0.01231" type="box" size="0.012 0.012 0.001"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="RShoulder" pos="0 -0.098 0.100">
        <joint name="RShoulderPitch" axis="0 1 0" range="-2.0857 2.0857"/>
        <inertial pos="0 0 0" mass="0.07" diaginertia="0.00003 0.00003 0.00003"/>
        <body name="RBiceps" pos="0 0 0">
          <joint name="RShoulderRoll" axis="0 0 1" range="-1.3265 0.3142"/>
          <inertial pos="0.05 -0.005 0" mass="0.16" diaginertia="0.00009 0.0003 0.0003"/>
          <geom name="RBiceps" class="right_arm" type="capsule" fromto="0 0 0 0.105 0 0" size="0.022"/>
          <body name="RElbow" pos="0.105 -0.015 0">
            <joint name="RElbowYaw" axis="1 0 0" range="-2.0857 2.0857"/>
            <inertial pos="0 0 0" mass="0.06" diaginertia="0.00002 0.00002 0.00002"/>
            <body name="RForeArm" pos="0 0 0">
              <joint name="RElbowRoll" axis="0 0 1" range="0.0349 1.5446"/>
              <inertial pos="0.03 0 0" mass="0.08" diaginertia="0.00003 0.0001 0.0001"/>
              <geom name="RForeArm" class="right_arm" type="capsule" fromto="0 0 0 0.05595 0 0" size="0.02"/>
              <body name="RHand" pos="0.05595 0 0">
                <inertial pos="0.035 0 -0.005" mass="0.185" diaginertia="0.00007 0.0001 0.0001"/>
                <geom name="RHand" class="right_arm" type="box" pos="0.03 0 -0.004" size="0.03 0.018 0.008"/>
                <site name="hand_right" pos="0.05775 0 -0.01231" type="box" size="0.012 0.012 0.001"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="HeadYaw" joint="HeadYaw" kp="8" kv="0.3"/>
    <position name="HeadPitch" joint="HeadPitch" kp="8" kv="0.3"/>
    <position name="LShoulderPitch" joint="LShoulderPitch"/>
    <position name="LShoulderRoll" joint="LShoulderRoll"/>
    <position name="LElbowYaw" joint="LElbowYaw" kp="10" kv="0.2"/>
    <position name="LElbowRoll" joint="LElbowRoll" kp="10" kv="0.2"/>
    <position name="RShoulderPitch" joint="RShoulderPitch"/>
    <position name="RShoulderRoll" joint="RShoulderRoll"/>
    <position name="RElbowYaw" joint="RElbowYaw" kp="10" kv="0.2"/>
    <position name="RElbowRoll" joint="RElbowRoll" kp="10" kv="0.2"/>
  </actuator>
</mujoco>
