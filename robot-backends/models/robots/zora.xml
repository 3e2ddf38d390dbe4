<mujoco model="zora">
  <compiler angle="radian" autolimits="true"/>
  <!-- Same global options in every robot and scene file (MuJoCo merges includes; identical values keep the order irrelevant). -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>
  <default>
    <default class="zora">
      <!-- Robot geoms: contype 2 / conaffinity 1 collide with the scene (contype 1, conaffinity 3) but never with each other. -->
      <geom contype="2" conaffinity="1" condim="3" friction="1 0.005 0.0001" rgba="0.75 0.75 0.78 1"/>
      <joint damping="0.5" armature="0.02"/>
      <site group="3" rgba="1 0 0 1" size="0.005"/>
      <default class="zora_visual">
        <geom contype="0" conaffinity="0" density="0" group="1"/>
      </default>
      <default class="zora_pad">
        <geom condim="4" friction="1.5 0.02 0.001" solref="0.005 1" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="zora_tactile">
        <geom type="mesh" contype="0" conaffinity="0" density="0" mass="0" group="4" rgba="0.1 0.8 0.1 0.5"/>
      </default>
    </default>
  </default>
  <asset>
    <!-- Tactile pads: 6 (across the finger) x 14 (along the finger) = 84 taxels each, MuJoCo 4 native tactile sensor. -->
    <mesh name="zora_finger_plate" builtin="plate" params="6 14" scale="0.012 0.025 0.001"/>
  </asset>
  <worldbody>
    <!-- Fixed world camera that watches the arm at the start pose (self-calibration, markers). -->
    <camera name="external_camera" pos="1.9 -1.1 1.6" xyaxes="0.554700196 0.832050294 0 -0.203423728 0.135615818 0.969653101" fovy="55"/>
    <!-- base_link on the floor under the centre of the B21R; differential drive (the controller only commands along the heading). -->
    <body name="base_link" childclass="zora">
      <joint name="base_x" type="slide" axis="1 0 0" damping="0" armature="0"/>
      <joint name="base_y" type="slide" axis="0 1 0" damping="0" armature="0"/>
      <joint name="base_yaw" type="hinge" axis="0 0 1" damping="0" armature="0"/>
      <geom name="base" type="cylinder" pos="0 0 0.35" size="0.26 0.33" mass="120" rgba="0.6 0.15 0.1 1"/>
      <geom name="base_top" type="cylinder" pos="0 0 0.69" size="0.25 0.01" mass="2" rgba="0.2 0.2 0.2 1"/>
      <!-- The trunk's marker, on the side that faces the external camera: the body schema's root part. -->
      <site name="marker_base_link" type="box" pos="0.231 -0.134 0.55" size="0.012 0.012 0.002" group="2" rgba="0.1 0.1 0.1 1" zaxis="0.866 -0.5 0"/>
      <!-- LWA base (arm_0_link): mounted flipped (roll pi), see mantis_math::robots::ZORA_MOUNT_*. -->
      <body name="arm_0_link" pos="0.15 0 0.70" quat="0 1 0 0">
        <geom name="arm_0" type="cylinder" fromto="0 0 0 0 0 -0.19" size="0.06" mass="2" rgba="0.3 0.3 0.35 1"/>
        <body name="arm_1_link" pos="0 0 -0.25" quat="2.67948966e-08 0 0 1" gravcomp="1">
          <joint name="arm_1" type="hinge" axis="0 0 1" range="-3.1415 3.1415"/>
          <geom name="arm_1" type="cylinder" fromto="0 0 0.06 0 0 -0.06" size="0.065" mass="3"/>
          <site name="marker_arm_1_link" type="box" pos="0.066 0 0" size="0.012 0.012 0.002" group="2" rgba="0.1 0.1 0.1 1" zaxis="1 0 0"/>
          <body name="arm_2_link" quat="0.707105483 0.70710808 0 0" gravcomp="1">
            <joint name="arm_2" type="hinge" axis="0 0 1" range="-1.97 1.97"/>
            <geom name="arm_2" type="capsule" fromto="0 -0.07 0 0 -0.34 0" size="0.055" mass="3"/>
            <site name="marker_arm_2_link" type="box" pos="0.056 -0.2 0" size="0.012 0.012 0.002" group="2" rgba="0.1 0.1 0.1 1" zaxis="1 0 0"/>
            <body name="arm_3_link" pos="0 -0.408 0" quat="0.707105483 -0.70710808 0 0" gravcomp="1">
              <joint name="arm_3" type="hinge" axis="0 0 1" range="-3.1415 3.1415"/>
              <geom name="arm_3" type="box" size="0.055 0.055 0.055" mass="2"/>
              <site name="marker_arm_3_link" type="box" pos="0.056 0 0" size="0.012 0.012 0.002" group="2" rgba="0.1 0.1 0.1 1" zaxis="1 0 0"/>
              <body name="arm_4_link" quat="0.707105483 0.70710808 0 0" gravcomp="1">
                <joint name="arm_4" type="hinge" axis="0 0 1" range="-1.97 1.97"/>
                <geom name="arm_4" type="capsule" fromto="0 -0.06 0 0 -0.26 0" size="0.048" mass="2"/>
                <site name="marker_arm_4_link" type="box" pos="0.049 -0.16 0" size="0.012 0.012 0.002" group="2" rgba="0.1 0.1 0.1 1" zaxis="1 0 0"/>
                <body name="arm_5_link" pos="0 -0.3165 0" quat="0.707105483 -0.70710808 0 0" gravcomp="1">
                  <joint name="arm_5" type="hinge" axis="0 0 1" range="-3.1415 3.1415"/>
                  <geom name="arm_5" type="box" size="0.045 0.045 0.045" mass="1.2"/>
                  <site name="marker_arm_5_link" type="box" pos="0.046 0 0" size="0.012 0.012 0.002" group="2" rgba="0.1 0.1 0.1 1" zaxis="1 0 0"/>
                  <body name="arm_6_link" quat="0.707105483 0.70710808 0 0" gravcomp="1">
                    <joint name="arm_6" type="hinge" axis="0 0 1" range="-1.97 1.97"/>
                    <geom name="arm_6" type="capsule" fromto="0 -0.05 0 0 -0.15 0" size="0.04" mass="1"/>
                    <site name="marker_arm_6_link" type="box" pos="0.041 -0.1 0" size="0.012 0.012 0.002" group="2" rgba="0.1 0.1 0.1 1" zaxis="1 0 0"/>
                    <body name="arm_7_link" pos="0 -0.1927 0" quat="0.707105483 -0.70710808 0 0" gravcomp="1">
                      <joint name="arm_7" type="hinge" axis="0 0 1" range="-3.1415 3.1415"/>
                      <geom name="arm_7" type="cylinder" fromto="0 0 0.02 0 0 -0.04" size="0.04" mass="0.5"/>
                      <site name="marker_arm_7_link" type="box" pos="0.041 0 -0.01" size="0.012 0.012 0.002" group="2" rgba="0.1 0.1 0.1 1" zaxis="1 0 0"/>
                      <body name="gripper_palm_link" pos="0 0 -0.04" gravcomp="1">
                        <geom name="gripper_palm" type="box" pos="0 0 -0.03" size="0.045 0.03 0.03" mass="0.6" rgba="0.3 0.3 0.35 1"/>
                        <site name="gripper_tool_frame" pos="0 0 -0.12" quat="0.707106781 0 0.707106781 0" size="0.008"/>
                        <!-- The tool's marker: a tool change (SwapTool) moves it with the tool frame. -->
                        <site name="marker_tool" type="box" pos="0.046 0 -0.03" size="0.012 0.012 0.002" group="2" rgba="0.1 0.1 0.1 1" zaxis="1 0 0"/>
                        <body name="gripper_l_finger_link" pos="0 0 -0.095" gravcomp="1">
                          <joint name="gripper_l_finger_joint" type="slide" axis="1 0 0" range="0 0.034" damping="2" armature="0.01"/>
                          <geom name="gripper_l_finger_base" type="box" pos="0.008 0 0.03" size="0.006 0.012 0.012" mass="0.05"/>
                          <geom name="gripper_l_finger_pad" class="zora_pad" type="box" pos="0.004 0 0" size="0.004 0.012 0.025" mass="0.05"/>
                          <geom name="l_finger_tactile" class="zora_tactile" mesh="zora_finger_plate" pos="-0.0025 0 0" quat="0.5 -0.5 -0.5 0.5"/>
                          <site name="l_finger_pad_site" type="box" pos="0.004 0 0" size="0.0045 0.0125 0.0255"/>
                        </body>
                        <body name="gripper_r_finger_link" pos="0 0 -0.095" gravcomp="1">
                          <joint name="gripper_r_finger_joint" type="slide" axis="-1 0 0" range="0 0.034" damping="2" armature="0.01"/>
                          <geom name="gripper_r_finger_base" type="box" pos="-0.008 0 0.03" size="0.006 0.012 0.012" mass="0.05"/>
                          <geom name="gripper_r_finger_pad" class="zora_pad" type="box" pos="-0.004 0 0" size="0.004 0.012 0.025" mass="0.05"/>
                          <geom name="r_finger_tactile" class="zora_tactile" mesh="zora_finger_plate" pos="0.0025 0 0" quat="0.5 0.5 0.5 0.5"/>
                          <site name="r_finger_pad_site" type="box" pos="-0.004 0 0" size="0.0045 0.0125 0.0255"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="gripper_opening"><joint joint="gripper_l_finger_joint" coef="1"/><joint joint="gripper_r_finger_joint" coef="1"/></fixed>
  </tendon>
  <equality>
    <joint name="gripper_symmetry" joint1="gripper_l_finger_joint" joint2="gripper_r_finger_joint" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <velocity name="base_x_vel" joint="base_x" kv="3000" ctrlrange="-0.8 0.8" forcerange="-2000 2000"/>
    <velocity name="base_y_vel" joint="base_y" kv="3000" ctrlrange="-0.8 0.8" forcerange="-2000 2000"/>
    <velocity name="base_yaw_vel" joint="base_yaw" kv="300" ctrlrange="-1.5 1.5" forcerange="-400 400"/>
    <position name="arm_1_pos" joint="arm_1" kp="2000" kv="80" forcerange="-370 370" ctrlrange="-3.1415 3.1415"/>
    <position name="arm_2_pos" joint="arm_2" kp="2000" kv="80" forcerange="-370 370" ctrlrange="-1.97 1.97"/>
    <position name="arm_3_pos" joint="arm_3" kp="1000" kv="40" forcerange="-176 176" ctrlrange="-3.1415 3.1415"/>
    <position name="arm_4_pos" joint="arm_4" kp="1000" kv="40" forcerange="-176 176" ctrlrange="-1.97 1.97"/>
    <position name="arm_5_pos" joint="arm_5" kp="300" kv="10" forcerange="-41.6 41.6" ctrlrange="-3.1415 3.1415"/>
    <position name="arm_6_pos" joint="arm_6" kp="200" kv="6" forcerange="-20.1 20.1" ctrlrange="-1.97 1.97"/>
    <position name="arm_7_pos" joint="arm_7" kp="100" kv="3" forcerange="-9.6 9.6" ctrlrange="-3.1415 3.1415"/>
    <position name="gripper_pos" tendon="gripper_opening" kp="400" kv="20" forcerange="-200 200" ctrlrange="0 0.068"/>
  </actuator>
  <sensor>
    <tactile name="l_finger_tactile" geom="l_finger_tactile" mesh="zora_finger_plate"/>
    <tactile name="r_finger_tactile" geom="r_finger_tactile" mesh="zora_finger_plate"/>
    <touch name="l_finger_touch" site="l_finger_pad_site"/>
    <touch name="r_finger_touch" site="r_finger_pad_site"/>
  </sensor>
</mujoco>
