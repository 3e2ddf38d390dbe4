<mujoco model="pr2">
  <compiler angle="radian" autolimits="true"/>
  <!-- Same global options in every robot and scene file (MuJoCo merges includes; identical values keep the order irrelevant). -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>
  <default>
    <default class="pr2">
      <!-- Robot geoms: contype 2 / conaffinity 1 collide with the scene (contype 1, conaffinity 3) but never with each other. -->
      <geom contype="2" conaffinity="1" condim="3" friction="1 0.005 0.0001" rgba="0.75 0.75 0.78 1"/>
      <joint damping="0.5" armature="0.02"/>
      <site group="3" rgba="1 0 0 1" size="0.005"/>
      <default class="pr2_visual">
        <geom contype="0" conaffinity="0" density="0" group="1"/>
      </default>
      <default class="pr2_pad">
        <geom condim="4" friction="1.5 0.02 0.001" solref="0.005 1" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="pr2_tactile">
        <geom type="mesh" contype="0" conaffinity="0" density="0" mass="0" group="4" rgba="0.1 0.8 0.1 0.5"/>
      </default>
    </default>
  </default>
  <asset>
    <!-- Tactile pad: 5 (along the finger, x) x 3 (across, z) taxels on each inner finger face. -->
    <mesh name="pr2_finger_plate" builtin="plate" params="5 3" scale="0.02 0.011 0.001"/>
  </asset>
  <worldbody>
    <!-- base_link 0.051 m above the floor (URDF base_footprint_joint); the base floats (no wheels), driven by base_x/base_y/base_yaw. -->
    <body name="base_link" pos="0 0 0.051" childclass="pr2">
      <joint name="base_x" type="slide" axis="1 0 0" damping="0" armature="0"/>
      <joint name="base_y" type="slide" axis="0 1 0" damping="0" armature="0"/>
      <joint name="base_yaw" type="hinge" axis="0 0 1" damping="0" armature="0"/>
      <geom name="base" type="box" pos="0 0 0.089" size="0.335 0.335 0.13" mass="100" rgba="0.3 0.3 0.32 1"/>
      <site name="base_link_site" pos="0 0 0"/>
      <body name="torso_lift_link" pos="-0.05 0 0.739675" gravcomp="1">
        <joint name="torso_lift_joint" type="slide" axis="0 0 1" range="0 0.33" damping="200" armature="1"/>
        <geom name="torso" type="box" pos="-0.05 0 -0.1" size="0.12 0.13 0.4" mass="15" rgba="0.85 0.85 0.85 1"/>
        <body name="head_pan_link" pos="-0.01707 0 0.38145" gravcomp="1">
          <joint name="head_pan_joint" type="hinge" axis="0 0 1" range="-3.007 3.007" damping="0.5"/>
          <geom name="head_pan" type="cylinder" fromto="0 0 -0.03 0 0 0.03" size="0.05" mass="1"/>
          <body name="head_tilt_link" pos="0.068 0 0" gravcomp="1">
            <joint name="head_tilt_joint" type="hinge" axis="0 1 0" range="-0.471238 1.39626" damping="0.5"/>
            <geom name="head_tilt" type="box" pos="0.02 0 0.06" size="0.06 0.14 0.05" mass="1.5" rgba="0.2 0.2 0.22 1"/>
            <!-- RGB-D camera looking along the link's +x (MuJoCo cameras look along their -z). -->
            <camera name="head_camera" pos="0.085 0 0.09" xyaxes="0 -1 0 0 0 1" fovy="50"/>
          </body>
        </body>
        <body name="r_shoulder_pan_link" pos="0 -0.188 0" gravcomp="1">
          <joint name="r_shoulder_pan_joint" type="hinge" axis="0 0 1" range="-2.28539816 0.714601837"/>
          <geom name="r_shoulder_pan" type="cylinder" fromto="0 0 -0.12 0 0 0.06" size="0.09" mass="5.0"/>
          <body name="r_shoulder_lift_link" pos="0.1 0 0" gravcomp="1">
            <joint name="r_shoulder_lift_joint" type="hinge" axis="0 1 0" range="-0.5236 1.3963"/>
            <geom name="r_shoulder_lift" type="sphere" size="0.075" mass="2.5"/>
            <body name="r_upper_arm_roll_link" gravcomp="1">
              <joint name="r_upper_arm_roll_joint" type="hinge" axis="1 0 0" range="-3.9 0.8"/>
              <geom name="r_upper_arm" type="capsule" fromto="0.09 0 0 0.33 0 0" size="0.06" mass="4.0"/>
              <body name="r_elbow_flex_link" pos="0.4 0 0" gravcomp="1">
                <joint name="r_elbow_flex_joint" type="hinge" axis="0 1 0" range="-2.3213 0"/>
                <geom name="r_elbow_flex" type="cylinder" fromto="0 -0.05 0 0 0.05 0" size="0.055" mass="1.5"/>
                <body name="r_forearm_roll_link" gravcomp="1">
                  <joint name="r_forearm_roll_joint" type="hinge" axis="1 0 0"/>
                  <geom name="r_forearm" type="capsule" fromto="0.07 0 0 0.26 0 0" size="0.05" mass="2.0"/>
                  <body name="r_wrist_flex_link" pos="0.321 0 0" gravcomp="1">
                    <joint name="r_wrist_flex_joint" type="hinge" axis="0 1 0" range="-2.18 0"/>
                    <geom name="r_wrist_flex" type="cylinder" fromto="0 -0.035 0 0 0.035 0" size="0.035" mass="0.6"/>
                    <body name="r_wrist_roll_link" gravcomp="1">
                      <joint name="r_wrist_roll_joint" type="hinge" axis="1 0 0"/>
                      <geom name="r_wrist_roll" type="cylinder" fromto="0.01 0 0 0.04 0 0" size="0.03" mass="0.2"/>
                      <body name="r_gripper_palm_link" gravcomp="1">
                        <geom name="r_gripper_palm" type="box" pos="0.085 0 0" size="0.045 0.035 0.025" mass="0.6"/>
                        <site name="r_gripper_tool_frame" pos="0.18 0 0" size="0.008"/>
                        <site name="r_gripper_accel_site" pos="0.05 0 0"/>
                        <body name="r_gripper_l_finger_link" pos="0.18 0 0" gravcomp="1">
                          <joint name="r_gripper_l_finger_joint" type="slide" axis="0 1 0" range="0 0.045" damping="2" armature="0.01"/>
                          <geom name="r_gripper_l_finger_base" type="box" pos="-0.035 0.008 0" size="0.015 0.004 0.009" mass="0.05"/>
                          <geom name="r_gripper_l_finger_pad" class="pr2_pad" type="box" pos="0 0.004 0" size="0.02 0.004 0.011" mass="0.05"/>
                          <geom name="r_gripper_l_finger_tactile" class="pr2_tactile" mesh="pr2_finger_plate" pos="0 -0.0025 0" quat="0.707106781 0.707106781 0 0"/>
                          <site name="r_gripper_l_finger_pad_site" type="box" pos="0 0.004 0" size="0.0205 0.0045 0.0115"/>
                        </body>
                        <body name="r_gripper_r_finger_link" pos="0.18 0 0" gravcomp="1">
                          <joint name="r_gripper_r_finger_joint" type="slide" axis="0 -1 0" range="0 0.045" damping="2" armature="0.01"/>
                          <geom name="r_gripper_r_finger_base" type="box" pos="-0.035 -0.008 0" size="0.015 0.004 0.009" mass="0.05"/>
                          <geom name="r_gripper_r_finger_pad" class="pr2_pad" type="box" pos="0 -0.004 0" size="0.02 0.004 0.011" mass="0.05"/>
                          <geom name="r_gripper_r_finger_tactile" class="pr2_tactile" mesh="pr2_finger_plate" pos="0 0.0025 0" quat="0.707106781 -0.707106781 0 0"/>
                          <site name="r_gripper_r_finger_pad_site" type="box" pos="0 -0.004 0" size="0.0205 0.0045 0.0115"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
        <body name="l_shoulder_pan_link" pos="0 0.188 0" gravcomp="1">
          <joint name="l_shoulder_pan_joint" type="hinge" axis="0 0 1" range="-0.714601837 2.28539816"/>
          <geom name="l_shoulder_pan" type="cylinder" fromto="0 0 -0.12 0 0 0.06" size="0.09" mass="5.0"/>
          <body name="l_shoulder_lift_link" pos="0.1 0 0" gravcomp="1">
            <joint name="l_shoulder_lift_joint" type="hinge" axis="0 1 0" range="-0.5236 1.3963"/>
            <geom name="l_shoulder_lift" type="sphere" size="0.075" mass="2.5"/>
            <body name="l_upper_arm_roll_link" gravcomp="1">
              <joint name="l_upper_arm_roll_joint" type="hinge" axis="1 0 0" range="-0.8 3.9"/>
              <geom name="l_upper_arm" type="capsule" fromto="0.09 0 0 0.33 0 0" size="0.06" mass="4.0"/>
              <body name="l_elbow_flex_link" pos="0.4 0 0" gravcomp="1">
                <joint name="l_elbow_flex_joint" type="hinge" axis="0 1 0" range="-2.3213 0"/>
                <geom name="l_elbow_flex" type="cylinder" fromto="0 -0.05 0 0 0.05 0" size="0.055" mass="1.5"/>
                <body name="l_forearm_roll_link" gravcomp="1">
                  <joint name="l_forearm_roll_joint" type="hinge" axis="1 0 0"/>
                  <geom name="l_forearm" type="capsule" fromto="0.07 0 0 0.26 0 0" size="0.05" mass="2.0"/>
                  <body name="l_wrist_flex_link" pos="0.321 0 0" gravcomp="1">
                    <joint name="l_wrist_flex_joint" type="hinge" axis="0 1 0" range="-2.18 0"/>
                    <geom name="l_wrist_flex" type="cylinder" fromto="0 -0.035 0 0 0.035 0" size="0.035" mass="0.6"/>
                    <body name="l_wrist_roll_link" gravcomp="1">
                      <joint name="l_wrist_roll_joint" type="hinge" axis="1 0 0"/>
                      <geom name="l_wrist_roll" type="cylinder" fromto="0.01 0 0 0.04 0 0" size="0.03" mass="0.2"/>
                      <body name="l_gripper_palm_link" gravcomp="1">
                        <geom name="l_gripper_palm" type="box" pos="0.085 0 0" size="0.045 0.035 0.025" mass="0.6"/>
                        <site name="l_gripper_tool_frame" pos="0.18 0 0" size="0.008"/>
                        <site name="l_gripper_accel_site" pos="0.05 0 0"/>
                        <body name="l_gripper_l_finger_link" pos="0.18 0 0" gravcomp="1">
                          <joint name="l_gripper_l_finger_joint" type="slide" axis="0 1 0" range="0 0.045" damping="2" armature="0.01"/>
                          <geom name="l_gripper_l_finger_base" type="box" pos="-0.035 0.008 0" size="0.015 0.004 0.009" mass="0.05"/>
                          <geom name="l_gripper_l_finger_pad" class="pr2_pad" type="box" pos="0 0.004 0" size="0.02 0.004 0.011" mass="0.05"/>
                          <geom name="l_gripper_l_finger_tactile" class="pr2_tactile" mesh="pr2_finger_plate" pos="0 -0.0025 0" quat="0.707106781 0.707106781 0 0"/>
                          <site name="l_gripper_l_finger_pad_site" type="box" pos="0 0.004 0" size="0.0205 0.0045 0.0115"/>
                        </body>
                        <body name="l_gripper_r_finger_link" pos="0.18 0 0" gravcomp="1">
                          <joint name="l_gripper_r_finger_joint" type="slide" axis="0 -1 0" range="0 0.045" damping="2" armature="0.01"/>
                          <geom name="l_gripper_r_finger_base" type="box" pos="-0.035 -0.008 0" size="0.015 0.004 0.009" mass="0.05"/>
                          <geom name="l_gripper_r_finger_pad" class="pr2_pad" type="box" pos="0 -0.004 0" size="0.02 0.004 0.011" mass="0.05"/>
                          <geom name="l_gripper_r_finger_tactile" class="pr2_tactile" mesh="pr2_finger_plate" pos="0 0.0025 0" quat="0.707106781 -0.707106781 0 0"/>
                          <site name="l_gripper_r_finger_pad_site" type="box" pos="0 -0.004 0" size="0.0205 0.0045 0.0115"/>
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
    <fixed name="r_gripper_opening"><joint joint="r_gripper_l_finger_joint" coef="1"/><joint joint="r_gripper_r_finger_joint" coef="1"/></fixed>
    <fixed name="l_gripper_opening"><joint joint="l_gripper_l_finger_joint" coef="1"/><joint joint="l_gripper_r_finger_joint" coef="1"/></fixed>
  </tendon>
  <equality>
    <joint name="r_gripper_symmetry" joint1="r_gripper_l_finger_joint" joint2="r_gripper_r_finger_joint" polycoef="0 1 0 0 0"/>
    <joint name="l_gripper_symmetry" joint1="l_gripper_l_finger_joint" joint2="l_gripper_r_finger_joint" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <velocity name="base_x_vel" joint="base_x" kv="3000" ctrlrange="-1.0 1.0" forcerange="-2000 2000"/>
    <velocity name="base_y_vel" joint="base_y" kv="3000" ctrlrange="-1.0 1.0" forcerange="-2000 2000"/>
    <velocity name="base_yaw_vel" joint="base_yaw" kv="300" ctrlrange="-2.0 2.0" forcerange="-400 400"/>
    <position name="torso_lift_joint_pos" joint="torso_lift_joint" kp="30000" kv="3000" forcerange="-10000 10000" ctrlrange="0 0.33"/>
    <position name="head_pan_joint_pos" joint="head_pan_joint" kp="50" kv="3" forcerange="-10 10" ctrlrange="-3.007 3.007"/>
    <position name="head_tilt_joint_pos" joint="head_tilt_joint" kp="80" kv="4" forcerange="-18 18" ctrlrange="-0.471238 1.39626"/>
    <position name="r_shoulder_pan_joint_pos" joint="r_shoulder_pan_joint" kp="1500" kv="60" forcerange="-30 30" ctrlrange="-2.28539816 0.714601837"/>
    <position name="r_shoulder_lift_joint_pos" joint="r_shoulder_lift_joint" kp="1500" kv="60" forcerange="-30 30" ctrlrange="-0.5236 1.3963"/>
    <position name="r_upper_arm_roll_joint_pos" joint="r_upper_arm_roll_joint" kp="800" kv="30" forcerange="-30 30" ctrlrange="-3.9 0.8"/>
    <position name="r_elbow_flex_joint_pos" joint="r_elbow_flex_joint" kp="800" kv="30" forcerange="-30 30" ctrlrange="-2.3213 0"/>
    <position name="r_forearm_roll_joint_pos" joint="r_forearm_roll_joint" kp="300" kv="10" forcerange="-30 30"/>
    <position name="r_wrist_flex_joint_pos" joint="r_wrist_flex_joint" kp="300" kv="10" forcerange="-10 10" ctrlrange="-2.18 0"/>
    <position name="r_wrist_roll_joint_pos" joint="r_wrist_roll_joint" kp="150" kv="5" forcerange="-10 10"/>
    <position name="r_gripper_pos" tendon="r_gripper_opening" kp="1200" kv="40" forcerange="-100 100" ctrlrange="0 0.09"/>
    <position name="l_shoulder_pan_joint_pos" joint="l_shoulder_pan_joint" kp="1500" kv="60" forcerange="-30 30" ctrlrange="-0.714601837 2.28539816"/>
    <position name="l_shoulder_lift_joint_pos" joint="l_shoulder_lift_joint" kp="1500" kv="60" forcerange="-30 30" ctrlrange="-0.5236 1.3963"/>
    <position name="l_upper_arm_roll_joint_pos" joint="l_upper_arm_roll_joint" kp="800" kv="30" forcerange="-30 30" ctrlrange="-0.8 3.9"/>
    <position name="l_elbow_flex_joint_pos" joint="l_elbow_flex_joint" kp="800" kv="30" forcerange="-30 30" ctrlrange="-2.3213 0"/>
    <position name="l_forearm_roll_joint_pos" joint="l_forearm_roll_joint" kp="300" kv="10" forcerange="-30 30"/>
    <position name="l_wrist_flex_joint_pos" joint="l_wrist_flex_joint" kp="300" kv="10" forcerange="-10 10" ctrlrange="-2.18 0"/>
    <position name="l_wrist_roll_joint_pos" joint="l_wrist_roll_joint" kp="150" kv="5" forcerange="-10 10"/>
    <position name="l_gripper_pos" tendon="l_gripper_opening" kp="1200" kv="40" forcerange="-100 100" ctrlrange="0 0.09"/>
  </actuator>
  <sensor>
    <accelerometer name="r_gripper_accel" site="r_gripper_accel_site"/>
    <accelerometer name="l_gripper_accel" site="l_gripper_accel_site"/>
    <tactile name="r_gripper_l_finger_tactile" geom="r_gripper_l_finger_tactile" mesh="pr2_finger_plate"/>
    <touch name="r_gripper_l_finger_touch" site="r_gripper_l_finger_pad_site"/>
    <tactile name="r_gripper_r_finger_tactile" geom="r_gripper_r_finger_tactile" mesh="pr2_finger_plate"/>
    <touch name="r_gripper_r_finger_touch" site="r_gripper_r_finger_pad_site"/>
    <tactile name="l_gripper_l_finger_tactile" geom="l_gripper_l_finger_tactile" mesh="pr2_finger_plate"/>
    <touch name="l_gripper_l_finger_touch" site="l_gripper_l_finger_pad_site"/>
    <tactile name="l_gripper_r_finger_tactile" geom="l_gripper_r_finger_tactile" mesh="pr2_finger_plate"/>
    <touch name="l_gripper_r_finger_touch" site="l_gripper_r_finger_pad_site"/>
  </sensor>
</mujoco>
