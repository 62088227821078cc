<mujoco model="nao_upper_body">
  <compiler angle="radian"/>

  <option integrator="implicitfast"/>

  <default>
    <joint armature="0.002" damping="0.05" frictionloss="0.001"/>
    <geom contype="0" conaffinity="0" rgba="0.85 0.85 0.88 1"/>
    <site size="0.012 0.005 0.005" rgba="1 0.2 0.2 1"/>
    <general input="pos" biastype="affine" gainprm="30" biasprm="0 -30 -0.8"/>
    <default class="body">
      <geom contype="1" conaffinity="6"/>
    </default>
    <default class="left_arm">
      <geom contype="2" conaffinity="5"/>
    </default>
    <default class="right_arm">
      <geom contype="4" conaffinity="3"/>
    </default>
  </default>

  <asset>
    <texture type="2d" colorspace="auto" name="grid" builtin="checker" rgb1="0.3 0.32 0.35" rgb2="0.25 0.27 0.3" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <geom name="floor" size="2 2 0.01" pos="0 0 -0.35" type="plane" material="grid"/>
    <light name="key" pos="0.5 0 1.5" dir="-0.287348 0 -0.957826"/>
    <body name="torso">
      <inertial pos="0 0 0.04" mass="1.05" diaginertia="0.008 0.007 0.004"/>
      <geom name="torso" class="body" size="0.045 0.07 0.08" pos="-0.01 0 0.03" type="box"/>
      <geom name="neck" class="body" size="0.015 0.01825" pos="0 0 0.10825" quat="0 1 0 0" type="capsule"/>
      <body name="HeadYawLink" pos="0 0 0.1265">
        <inertial pos="0 0 0.01" mass="0.06" diaginertia="0.0001 0.0001 0.0001"/>
        <joint name="HeadYaw" range="-2.0857 2.0857"/>
        <body name="Head">
          <inertial pos="0 0 0.055" mass="0.6" diaginertia="0.0026 0.0027 0.0016"/>
          <joint name="HeadPitch" range="-0.672 0.5149" axis="0 1 0"/>
          <geom name="head" class="body" size="0.055" pos="0 0 0.055"/>
          <camera name="bottom_camera" quat="0.640072 0.300513 -0.300513 -0.640072" pos="0.05071 0 0.01774" fovy="47.64"/>
        </body>
      </body>
      <body name="LShoulder" pos="0 0.098 0.1">
        <inertial pos="0 0 0" mass="0.07" diaginertia="3e-05 3e-05 3e-05"/>
        <joint name="LShoulderPitch" range="-2.0857 2.0857" axis="0 1 0"/>
        <body name="LBiceps">
          <inertial pos="0.05 0.005 0" mass="0.16" diaginertia="9e-05 0.0003 0.0003"/>
          <joint name="LShoulderRoll" range="-0.3142 1.3265"/>
          <geom name="LBiceps" class="left_arm" size="0.022 0.0525" pos="0.0525 0 0" quat="0.707107 0 -0.707107 0" type="capsule"/>
          <body name="LElbow" pos="0.105 0.015 0">
            <inertial pos="0 0 0" mass="0.06" diaginertia="2e-05 2e-05 2e-05"/>
            <joint name="LElbowYaw" range="-2.0857 2.0857" axis="1 0 0"/>
            <body name="LForeArm">
              <inertial pos="0.03 0 0" mass="0.08" diaginertia="3e-05 0.0001 0.0001"/>
              <joint name="LElbowRoll" range="-1.5446 -0.0349"/>
              <geom name="LForeArm" class="left_arm" size="0.02 0.027975" pos="0.027975 0 0" quat="0.707107 0 -0.707107 0" type="capsule"/>
              <body name="LHand" pos="0.05595 0 0">
                <inertial pos="0.035 0 -0.005" mass="0.185" diaginertia="7e-05 0.0001 0.0001"/>
                <geom name="LHand" class="left_arm" size="0.03 0.018 0.008" pos="0.03 0 -0.004" type="box"/>
                <site name="hand_left" size="0.012 0.012 0.001" pos="0.05775 0 -0.01231" type="box"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="RShoulder" pos="0 -0.098 0.1">
        <inertial pos="0 0 0" mass="0.07" diaginertia="3e-05 3e-05 3e-05"/>
        <joint name="RShoulderPitch" range="-2.0857 2.0857" axis="0 1 0"/>
        <body name="RBiceps">
          <inertial pos="0.05 -0.005 0" mass="0.16" diaginertia="9e-05 0.0003 0.0003"/>
          <joint name="RShoulderRoll" range="-1.3265 0.3142"/>
          <geom name="RBiceps" class="right_arm" size="0.022 0.0525" pos="0.0525 0 0" quat="0.707107 0 -0.707107 0" type="capsule"/>
          <body name="RElbow" pos="0.105 -0.015 0">
            <inertial pos="0 0 0" mass="0.06" diaginertia="2e-05 2e-05 2e-05"/>
            <joint name="RElbowYaw" range="-2.0857 2.0857" axis="1 0 0"/>
            <body name="RForeArm">
              <inertial pos="0.03 0 0" mass="0.08" diaginertia="3e-05 0.0001 0.0001"/>
              <joint name="RElbowRoll" range="0.0349 1.5446"/>
              <geom name="RForeArm" class="right_arm" size="0.02 0.027975" pos="0.027975 0 0" quat="0.707107 0 -0.707107 0" type="capsule"/>
              <body name="RHand" pos="0.05595 0 0">
                <inertial pos="0.035 0 -0.005" mass="0.185" diaginertia="7e-05 0.0001 0.0001"/>
                <geom name="RHand" class="right_arm" size="0.03 0.018 0.008" pos="0.03 0 -0.004" type="box"/>
                <site name="hand_right" size="0.012 0.012 0.001" pos="0.05775 0 -0.01231" type="box"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="PumaBase" pos="0.75 0.6 -0.1" quat="0.335759 0 0 -0.941948">
      <geom name="PumaPedestal" size="0.09 0.125" pos="0 0 -0.125" type="cylinder" rgba="0.35 0.36 0.4 1" mass="20"/>
      <body name="PumaLink1" gravcomp="1">
        <joint name="PumaWaist" range="-2.79253 2.79253" armature="0.01" damping="1"/>
        <geom name="PumaLink1" size="0.07" rgba="0.75 0.75 0.72 1" mass="4"/>
        <body name="PumaLink2" quat="0.707107 0.707107 0 0" gravcomp="1">
          <joint name="PumaShoulder" range="-0.785398 3.92699" armature="0.01" damping="1"/>
          <geom name="PumaLink2" size="0.07 0.2159" pos="0.2159 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.75 0.75 0.72 1" mass="17.4"/>
          <body name="PumaLink3" pos="0.4318 0 0" gravcomp="1">
            <joint name="PumaElbow" range="-3.92699 0.785398" armature="0.01" damping="1"/>
            <geom name="PumaLink3" size="0.05 0.0757085" pos="0.01015 0 0.075025" quat="0.0671853 0 -0.997741 0" type="capsule" rgba="0.75 0.75 0.72 1" mass="4.8"/>
            <body name="PumaLink4" pos="0.0203 0 0.15005" quat="0.707107 -0.707107 0 0" gravcomp="1">
              <joint name="PumaWristRoll" range="-1.91986 2.96706" armature="0.01" damping="1"/>
              <geom name="PumaLink4" size="0.05 0.2159" pos="0 0 0.2159" quat="0 1 0 0" type="capsule" rgba="0.75 0.75 0.72 1" mass="0.82"/>
              <body name="PumaLink5" pos="0 0 0.4318" quat="0.707107 0.707107 0 0" gravcomp="1">
                <joint name="PumaWristPitch" range="-1.74533 1.74533" armature="0.01" damping="1"/>
                <geom name="PumaLink5" size="0.035" rgba="0.75 0.75 0.72 1" mass="0.34"/>
                <body name="PumaLink6" quat="0.707107 -0.707107 0 0" gravcomp="1">
                  <joint name="PumaFlange" range="-4.64258 4.64258" armature="0.01" damping="1"/>
                  <geom name="PumaLink6" size="0.035" rgba="0.75 0.75 0.72 1" mass="0.09"/>
                  <body name="PumaFlange" gravcomp="1">
                    <geom name="PumaFlange" size="0.02 0.03" pos="0 0 0.03" type="cylinder" rgba="0.35 0.36 0.4 1" mass="0.05"/>
                    <site name="puma_effector" size="0.012 0.012 0.001" pos="0 0 0.06" type="box"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="HeadYaw" joint="HeadYaw" ctrlrange="-2.0857 2.0857" gainprm="8" biasprm="0 -8 -0.3"/>
    <general name="HeadPitch" joint="HeadPitch" ctrlrange="-0.672 0.5149" gainprm="8" biasprm="0 -8 -0.3"/>
    <general name="LShoulderPitch" joint="LShoulderPitch" ctrlrange="-2.0857 2.0857"/>
    <general name="LShoulderRoll" joint="LShoulderRoll" ctrlrange="-0.3142 1.3265"/>
    <general name="LElbowYaw" joint="LElbowYaw" ctrlrange="-2.0857 2.0857" gainprm="10" biasprm="0 -10 -0.2"/>
    <general name="LElbowRoll" joint="LElbowRoll" ctrlrange="-1.5446 -0.0349" gainprm="10" biasprm="0 -10 -0.2"/>
    <general name="RShoulderPitch" joint="RShoulderPitch" ctrlrange="-2.0857 2.0857"/>
    <general name="RShoulderRoll" joint="RShoulderRoll" ctrlrange="-1.3265 0.3142"/>
    <general name="RElbowYaw" joint="RElbowYaw" ctrlrange="-2.0857 2.0857" gainprm="10" biasprm="0 -10 -0.2"/>
    <general name="RElbowRoll" joint="RElbowRoll" ctrlrange="0.0349 1.5446" gainprm="10" biasprm="0 -10 -0.2"/>
    <general name="PumaWaist" joint="PumaWaist" ctrlrange="-2.79253 2.79253" ctrllimited="true" gainprm="400" biasprm="0 -400 -20"/>
    <general name="PumaShoulder" joint="PumaShoulder" ctrlrange="-0.785398 3.92699" ctrllimited="true" gainprm="400" biasprm="0 -400 -20"/>
    <general name="PumaElbow" joint="PumaElbow" ctrlrange="-3.92699 0.785398" ctrllimited="true" gainprm="400" biasprm="0 -400 -20"/>
    <general name="PumaWristRoll" joint="PumaWristRoll" ctrlrange="-1.91986 2.96706" ctrllimited="true" gainprm="400" biasprm="0 -400 -20"/>
    <general name="PumaWristPitch" joint="PumaWristPitch" ctrlrange="-1.74533 1.74533" ctrllimited="true" gainprm="400" biasprm="0 -400 -20"/>
    <general name="PumaFlange" joint="PumaFlange" ctrlrange="-4.64258 4.64258" ctrllimited="true" gainprm="400" biasprm="0 -400 -20"/>
  </actuator>
</mujoco>
