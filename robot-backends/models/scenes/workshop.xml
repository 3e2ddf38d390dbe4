<mujoco model="workshop">
  <compiler angle="radian" autolimits="true"/>
  <!-- Same global options in every robot and scene file (MuJoCo merges includes; identical values keep the order irrelevant). -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>
  <size memory="64M"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
  </visual>
  <default>
    <default class="workshop">
      <!-- Scene geoms: contype 1 / conaffinity 3 collide with each other and with the robot (contype 2, conaffinity 1). -->
      <geom contype="1" conaffinity="3" condim="3" friction="0.8 0.005 0.0001"/>
      <site group="3" size="0.01" rgba="0 1 0 1"/>
      <default class="workshop_wood"><geom rgba="0.72 0.55 0.36 1" density="600"/></default>
      <default class="workshop_board"><geom rgba="0.97 0.97 0.97 1" density="600"/></default>
      <default class="workshop_obstacle"><geom rgba="0.85 0.2 0.15 0.85" density="600"/></default>
      <!-- Markers are seen, not touched. -->
      <default class="workshop_marker"><geom type="cylinder" size="0.015 0.002" contype="0" conaffinity="0" rgba="0.1 0.3 0.9 1"/></default>
    </default>
  </default>
  <asset>
    <texture name="workshop_floor_tex" type="2d" builtin="checker" width="512" height="512" rgb1="0.5 0.52 0.55" rgb2="0.42 0.44 0.47"/>
    <material name="workshop_floor_mat" texture="workshop_floor_tex" texrepeat="6 6"/>
  </asset>
  <worldbody>
    <light name="workshop_sun" directional="true" pos="0 0 4" dir="0.3 0.2 -1" diffuse="0.7 0.7 0.7"/>
    <light name="workshop_fill" pos="0 0 3" dir="0 0 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" class="workshop" type="plane" size="4 4 0.05" material="workshop_floor_mat"/>
    <!-- Two tables 0.40 x 0.40 m, top surface at 0.70 m. Mocap bodies: a session places them
         (pos = the top surface's centre on the floor plane: x, y, 0). -->
    <body name="table_a" mocap="true" pos="0.55 0.30 0" childclass="workshop">
      <geom name="table_a_top" class="workshop_wood" type="box" pos="0 0 0.685" size="0.2 0.2 0.015"/>
      <geom name="table_a_leg0" class="workshop_wood" type="box" pos="0.17 0.17 0.335" size="0.02 0.02 0.335"/>
      <geom name="table_a_leg1" class="workshop_wood" type="box" pos="-0.17 0.17 0.335" size="0.02 0.02 0.335"/>
      <geom name="table_a_leg2" class="workshop_wood" type="box" pos="0.17 -0.17 0.335" size="0.02 0.02 0.335"/>
      <geom name="table_a_leg3" class="workshop_wood" type="box" pos="-0.17 -0.17 0.335" size="0.02 0.02 0.335"/>
    </body>
    <body name="table_b" mocap="true" pos="0.55 -0.30 0" childclass="workshop">
      <geom name="table_b_top" class="workshop_wood" type="box" pos="0 0 0.685" size="0.2 0.2 0.015" rgba="0.6 0.45 0.3 1"/>
      <geom name="table_b_leg0" class="workshop_wood" type="box" pos="0.17 0.17 0.335" size="0.02 0.02 0.335"/>
      <geom name="table_b_leg1" class="workshop_wood" type="box" pos="-0.17 0.17 0.335" size="0.02 0.02 0.335"/>
      <geom name="table_b_leg2" class="workshop_wood" type="box" pos="0.17 -0.17 0.335" size="0.02 0.02 0.335"/>
      <geom name="table_b_leg3" class="workshop_wood" type="box" pos="-0.17 -0.17 0.335" size="0.02 0.02 0.335"/>
    </body>
    <!-- The mug: a free cylinder 6 cm across, 10 cm tall, 0.15 kg (pos = its centre). -->
    <body name="mug" pos="0.55 0.30 0.75" childclass="workshop">
      <freejoint name="mug_free"/>
      <geom name="mug_body" type="cylinder" size="0.03 0.05" mass="0.15" rgba="0.9 0.85 0.2 1" friction="1.2 0.02 0.001" condim="4"/>
    </body>
    <!-- A white board 0.8 x 0.6 m on a stand, its surface in the plane x = pos.x - 0.01 facing -x,
         centred at z = 0.975 (pos = the board body's origin on the floor). -->
    <body name="board" mocap="true" pos="0.66 0 0" childclass="workshop">
      <geom name="board_panel" class="workshop_board" type="box" pos="0 0 0.975" size="0.01 0.4 0.3"/>
      <geom name="board_post" class="workshop_wood" type="box" pos="0.05 0 0.34" size="0.02 0.02 0.34"/>
      <geom name="board_foot" class="workshop_wood" type="box" pos="0.05 0 0.01" size="0.25 0.25 0.01"/>
    </body>
    <!-- Four markers bounding the area to clean (mocap: a session puts them on the board). -->
    <body name="marker_1" mocap="true" pos="0.65 0.15 1.10" quat="0.7071068 0 0.7071068 0"><geom name="marker_1_disc" class="workshop_marker"/></body>
    <body name="marker_2" mocap="true" pos="0.65 -0.15 1.10" quat="0.7071068 0 0.7071068 0"><geom name="marker_2_disc" class="workshop_marker"/></body>
    <body name="marker_3" mocap="true" pos="0.65 -0.15 0.85" quat="0.7071068 0 0.7071068 0"><geom name="marker_3_disc" class="workshop_marker"/></body>
    <body name="marker_4" mocap="true" pos="0.65 0.15 0.85" quat="0.7071068 0 0.7071068 0"><geom name="marker_4_disc" class="workshop_marker"/></body>
    <!-- Obstacles, parked under the floor until a session places them (pos = their centre). -->
    <body name="obstacle_box" mocap="true" pos="0 0 -2" childclass="workshop">
      <geom name="obstacle_box_block" class="workshop_obstacle" type="box" size="0.04 0.04 0.08"/>
    </body>
    <!-- A U of three walls 2 cm thick: 0.30 m wide (x), 0.16 m deep (y), 0.36 m tall; its
         pocket opens towards +y (pos = the centre of the U's bounding box). -->
    <body name="obstacle_u" mocap="true" pos="0 0 -3" childclass="workshop">
      <geom name="obstacle_u_back" class="workshop_obstacle" type="box" pos="0 -0.07 0" size="0.15 0.01 0.18"/>
      <geom name="obstacle_u_near" class="workshop_obstacle" type="box" pos="-0.14 0.01 0" size="0.01 0.07 0.18"/>
      <geom name="obstacle_u_far" class="workshop_obstacle" type="box" pos="0.14 0.01 0" size="0.01 0.07 0.18"/>
    </body>
  </worldbody>
</mujoco>
