<mujoco model="kitchen">
  <compiler angle="radian" autolimits="true"/>
  <!-- Same global options in every robot and scene file (MuJoCo merges includes; identical values keep the order irrelevant). -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>
  <size memory="64M"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
  </visual>
  <default>
    <default class="kitchen">
      <!-- Scene geoms: contype 1 / conaffinity 3 collide with each other and with the robot (contype 2, conaffinity 1). -->
      <geom contype="1" conaffinity="3" condim="3" friction="0.8 0.005 0.0001"/>
      <site group="3" size="0.01" rgba="0 1 0 1"/>
      <default class="kitchen_body"><geom rgba="0.92 0.9 0.85 1" density="600"/></default>
      <default class="kitchen_door"><geom rgba="0.75 0.6 0.42 1" density="600"/></default>
      <default class="kitchen_steel"><geom rgba="0.82 0.83 0.85 1" density="600"/></default>
      <default class="kitchen_handle"><geom rgba="0.55 0.55 0.58 1" density="2000" friction="1 0.01 0.001"/></default>
      <default class="kitchen_hinge"><joint type="hinge" damping="0.8" frictionloss="0.3" armature="0.01"/></default>
      <default class="kitchen_slide"><joint type="slide" damping="8" frictionloss="2" armature="0.05"/></default>
    </default>
  </default>
  <asset>
    <texture name="kitchen_floor_tex" type="2d" builtin="checker" width="512" height="512" rgb1="0.55 0.5 0.45" rgb2="0.45 0.4 0.36"/>
    <material name="kitchen_floor_mat" texture="kitchen_floor_tex" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light name="kitchen_sun" directional="true" pos="0 0 4" dir="0.3 0.2 -1" diffuse="0.7 0.7 0.7"/>
    <light name="kitchen_fill" pos="0 0 3" dir="0 0 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" class="kitchen" type="plane" size="6 6 0.05" material="kitchen_floor_mat"/>
    <geom name="back_wall" class="kitchen" type="box" pos="2.55 0.3 1.25" size="0.05 3.0 1.25" rgba="0.95 0.95 0.93 1"/>
    <!-- Base cabinet 0.8 w x 0.6 d x 0.86 h (y 0.6..1.4), two hinged doors below a drawer. -->
    <body name="cabinet" childclass="kitchen" pos="2.1 1.0 0">
        <geom name="cabinet_side_l" class="kitchen_body" type="box" pos="0 0.39 0.43" size="0.3 0.01 0.43"/>
        <geom name="cabinet_side_r" class="kitchen_body" type="box" pos="0 -0.39 0.43" size="0.3 0.01 0.43"/>
        <geom name="cabinet_back" class="kitchen_body" type="box" pos="0.29 0 0.43" size="0.01 0.38 0.43"/>
        <geom name="cabinet_plinth" class="kitchen_body" type="box" pos="-0.25 0 0.05" size="0.05 0.38 0.05"/>
        <geom name="cabinet_bottom" class="kitchen_body" type="box" pos="0 0 0.11" size="0.3 0.38 0.01"/>
        <geom name="cabinet_divider" class="kitchen_body" type="box" pos="0 0 0.71" size="0.3 0.38 0.01"/>
        <geom name="countertop" class="kitchen_body" type="box" pos="-0.02 -0.5 0.88" size="0.32 0.9 0.02" rgba="0.3 0.3 0.3 1"/>
      <!-- cabinet_door_left: 0.395 w x 0.58 h x 0.02, hinge on its left edge (+y, as seen from the front); opens toward the robot. -->
      <body name="cabinet_door_left" pos="-0.31 0.4 0.12">
        <joint name="cabinet_door_left_joint" class="kitchen_hinge" axis="0 0 -1" range="0 2.0"/>
        <geom name="cabinet_door_left_panel" class="kitchen_door" type="box" pos="0 -0.1975 0.29" size="0.01 0.1975 0.29"/>
        <geom name="cabinet_door_left_handle_bar" class="kitchen_handle" type="capsule" fromto="-0.06 -0.355 0.37 -0.06 -0.355 0.51" size="0.011"/>
        <geom name="cabinet_door_left_handle_post0" class="kitchen_handle" type="capsule" fromto="-0.06 -0.355 0.385 -0.01 -0.355 0.385" size="0.007"/>
        <geom name="cabinet_door_left_handle_post1" class="kitchen_handle" type="capsule" fromto="-0.06 -0.355 0.495 -0.01 -0.355 0.495" size="0.007"/>
        <site name="cabinet_door_left_handle" pos="-0.06 -0.355 0.44"/>
      </body>
      <!-- cabinet_door_right: hinge on its right edge (-y). -->
      <body name="cabinet_door_right" pos="-0.31 -0.4 0.12">
        <joint name="cabinet_door_right_joint" class="kitchen_hinge" axis="0 0 1" range="0 2.0"/>
        <geom name="cabinet_door_right_panel" class="kitchen_door" type="box" pos="0 0.1975 0.29" size="0.01 0.1975 0.29"/>
        <geom name="cabinet_door_right_handle_bar" class="kitchen_handle" type="capsule" fromto="-0.06 0.355 0.37 -0.06 0.355 0.51" size="0.011"/>
        <geom name="cabinet_door_right_handle_post0" class="kitchen_handle" type="capsule" fromto="-0.06 0.355 0.385 -0.01 0.355 0.385" size="0.007"/>
        <geom name="cabinet_door_right_handle_post1" class="kitchen_handle" type="capsule" fromto="-0.06 0.355 0.495 -0.01 0.355 0.495" size="0.007"/>
        <site name="cabinet_door_right_handle" pos="-0.06 0.355 0.44"/>
      </body>
      <!-- drawer: front 0.79 w x 0.14 h, bin 0.5 deep; pulls out 0.4 m. -->
      <body name="drawer" pos="-0.31 0 0.72">
        <joint name="drawer_joint" class="kitchen_slide" axis="-1 0 0" range="0 0.4"/>
        <geom name="drawer_front" class="kitchen_door" type="box" pos="0 0 0.07" size="0.01 0.395 0.07"/>
        <geom name="drawer_bin_bottom" class="kitchen_door" type="box" pos="0.26 0 0.012" size="0.25 0.36 0.006"/>
        <geom name="drawer_bin_back" class="kitchen_door" type="box" pos="0.5 0 0.05" size="0.006 0.36 0.045"/>
        <geom name="drawer_bin_l" class="kitchen_door" type="box" pos="0.26 0.355 0.05" size="0.25 0.006 0.045"/>
        <geom name="drawer_bin_r" class="kitchen_door" type="box" pos="0.26 -0.355 0.05" size="0.25 0.006 0.045"/>
        <geom name="drawer_handle_bar" class="kitchen_handle" type="capsule" fromto="-0.06 -0.15 0.075 -0.06 0.15 0.075" size="0.011"/>
        <geom name="drawer_handle_post0" class="kitchen_handle" type="capsule" fromto="-0.06 -0.135 0.075 -0.01 -0.135 0.075" size="0.007"/>
        <geom name="drawer_handle_post1" class="kitchen_handle" type="capsule" fromto="-0.06 0.135 0.075 -0.01 0.135 0.075" size="0.007"/>
        <site name="drawer_handle" pos="-0.06 0 0.075" quat="0.707106781 0.707106781 0 0"/>
      </body>
      <!-- Microwave 0.5 w x 0.4 d x 0.3 h standing on the countertop (0.9 m), set back 5 cm. -->
      <body name="microwave" pos="-0.1 0 0.9">
        <geom name="microwave_top" class="kitchen_steel" type="box" pos="0 0 0.29" size="0.2 0.25 0.01"/>
        <geom name="microwave_bottom" class="kitchen_steel" type="box" pos="0 0 0.01" size="0.2 0.25 0.01"/>
        <geom name="microwave_side_l" class="kitchen_steel" type="box" pos="0 0.24 0.15" size="0.2 0.01 0.13"/>
        <geom name="microwave_side_r" class="kitchen_steel" type="box" pos="0 -0.24 0.15" size="0.2 0.01 0.13"/>
        <geom name="microwave_back" class="kitchen_steel" type="box" pos="0.19 0 0.15" size="0.01 0.23 0.13"/>
        <!-- microwave_door: 0.48 w x 0.28 h, hinge on its left edge (+y). -->
        <body name="microwave_door" pos="-0.21 0.25 0.01">
          <joint name="microwave_door_joint" class="kitchen_hinge" axis="0 0 -1" range="0 1.9" damping="0.3" frictionloss="0.15"/>
          <geom name="microwave_door_panel" class="kitchen_steel" type="box" pos="0 -0.24 0.14" size="0.01 0.24 0.14" rgba="0.15 0.15 0.17 1"/>
          <geom name="microwave_door_handle_bar" class="kitchen_handle" type="capsule" fromto="-0.055 -0.44 0.05 -0.055 -0.44 0.23" size="0.009"/>
          <geom name="microwave_door_handle_post0" class="kitchen_handle" type="capsule" fromto="-0.055 -0.44 0.065 -0.01 -0.44 0.065" size="0.007"/>
          <geom name="microwave_door_handle_post1" class="kitchen_handle" type="capsule" fromto="-0.055 -0.44 0.215 -0.01 -0.44 0.215" size="0.007"/>
          <site name="microwave_door_handle" pos="-0.055 -0.44 0.14"/>
        </body>
      </body>
    </body>
    <!-- Dishwasher 0.6 w x 0.6 d x 0.86 h (y -0.05..0.55) under the countertop. Its door (hinge axis horizontal at the
         bottom, opens downward) covers 0.10..0.70 m; the top cutlery tray (dishwasher_tray) has its own front panel and
         handle above the door, so it can be pulled out with the door closed. -->
    <body name="dishwasher" childclass="kitchen" pos="2.1 0.25 0">
        <geom name="dishwasher_side_l" class="kitchen_steel" type="box" pos="0 0.29 0.43" size="0.3 0.01 0.43"/>
        <geom name="dishwasher_side_r" class="kitchen_steel" type="box" pos="0 -0.29 0.43" size="0.3 0.01 0.43"/>
        <geom name="dishwasher_back" class="kitchen_steel" type="box" pos="0.29 0 0.43" size="0.01 0.28 0.43"/>
        <geom name="dishwasher_floor" class="kitchen_steel" type="box" pos="0 0 0.05" size="0.3 0.28 0.05"/>
        <geom name="dishwasher_top" class="kitchen_steel" type="box" pos="0 0 0.85" size="0.3 0.28 0.01"/>
      <body name="dishwasher_door" pos="-0.31 0 0.10">
        <!-- Axis -y: positive angle tips the top toward the robot. Spring + friction balance the door like a real one; springref below 0 keeps it pressed shut (a latch). -->
        <joint name="dishwasher_door_joint" class="kitchen_hinge" axis="0 -1 0" range="0 1.5708" damping="2" frictionloss="2.5" stiffness="6" springref="-0.05"/>
        <geom name="dishwasher_door_panel" class="kitchen_steel" type="box" pos="0 0 0.3" size="0.01 0.295 0.3"/>
        <geom name="dishwasher_door_handle_bar" class="kitchen_handle" type="capsule" fromto="-0.06 -0.175 0.54 -0.06 0.175 0.54" size="0.011"/>
        <geom name="dishwasher_door_handle_post0" class="kitchen_handle" type="capsule" fromto="-0.06 -0.16 0.54 -0.01 -0.16 0.54" size="0.007"/>
        <geom name="dishwasher_door_handle_post1" class="kitchen_handle" type="capsule" fromto="-0.06 0.16 0.54 -0.01 0.16 0.54" size="0.007"/>
        <site name="dishwasher_door_handle" pos="-0.06 0 0.54" quat="0.707106781 0.707106781 0 0"/>
      </body>
      <body name="dishwasher_tray" pos="-0.31 0 0.72">
        <joint name="dishwasher_tray_joint" class="kitchen_slide" axis="-1 0 0" range="0 0.35" damping="5" frictionloss="1.5"/>
        <geom name="dishwasher_tray_front" class="kitchen_steel" type="box" pos="0 0 0.06" size="0.01 0.295 0.06"/>
        <geom name="dishwasher_tray_rack" class="kitchen_steel" type="box" pos="0.27 0 0.02" size="0.26 0.26 0.005" rgba="0.6 0.6 0.65 1"/>
        <geom name="dishwasher_tray_rack_back" class="kitchen_steel" type="box" pos="0.52 0 0.04" size="0.005 0.26 0.025" rgba="0.6 0.6 0.65 1"/>
        <geom name="dishwasher_tray_handle_bar" class="kitchen_handle" type="capsule" fromto="-0.06 -0.15 0.06 -0.06 0.15 0.06" size="0.011"/>
        <geom name="dishwasher_tray_handle_post0" class="kitchen_handle" type="capsule" fromto="-0.06 -0.135 0.06 -0.01 -0.135 0.06" size="0.007"/>
        <geom name="dishwasher_tray_handle_post1" class="kitchen_handle" type="capsule" fromto="-0.06 0.135 0.06 -0.01 0.135 0.06" size="0.007"/>
        <site name="dishwasher_tray_handle" pos="-0.06 0 0.06" quat="0.707106781 0.707106781 0 0"/>
      </body>
    </body>
    <!-- Fridge 0.7 w x 0.65 d x 1.8 h (y 1.5..2.2); door hinge on its right edge (-y), vertical handle near the left edge. -->
    <body name="fridge" childclass="kitchen" pos="2.125 1.85 0">
        <geom name="fridge_side_l" class="kitchen_steel" type="box" pos="0 0.34 0.9" size="0.325 0.01 0.9"/>
        <geom name="fridge_side_r" class="kitchen_steel" type="box" pos="0 -0.34 0.9" size="0.325 0.01 0.9"/>
        <geom name="fridge_back" class="kitchen_steel" type="box" pos="0.315 0 0.9" size="0.01 0.33 0.9"/>
        <geom name="fridge_bottom" class="kitchen_steel" type="box" pos="0 0 0.04" size="0.325 0.33 0.04"/>
        <geom name="fridge_top" class="kitchen_steel" type="box" pos="0 0 1.79" size="0.325 0.33 0.01"/>
        <geom name="fridge_shelf" class="kitchen_steel" type="box" pos="0.02 0 0.9" size="0.3 0.33 0.01"/>
      <body name="fridge_door" pos="-0.35 -0.35 0.02">
        <!-- Door seals and a heavy door: more damping and friction than the cabinets. -->
        <joint name="fridge_door_joint" class="kitchen_hinge" axis="0 0 1" range="0 2.0" damping="3" frictionloss="1.5"/>
        <geom name="fridge_door_panel" class="kitchen_steel" type="box" pos="0 0.35 0.88" size="0.025 0.349 0.88" density="300"/>
        <geom name="fridge_door_handle_bar" class="kitchen_handle" type="capsule" fromto="-0.075 0.65 0.78 -0.075 0.65 1.18" size="0.013"/>
        <geom name="fridge_door_handle_post0" class="kitchen_handle" type="capsule" fromto="-0.075 0.65 0.795 -0.025 0.65 0.795" size="0.007"/>
        <geom name="fridge_door_handle_post1" class="kitchen_handle" type="capsule" fromto="-0.075 0.65 1.165 -0.025 0.65 1.165" size="0.007"/>
        <site name="fridge_door_handle" pos="-0.075 0.65 0.98"/>
      </body>
    </body>
    <!-- Cupboard 1.1 w x 0.5 d x 1.4 h (y -1.55..-0.45) with a fixed right panel (rear track) and a sliding left panel
         (front track) that slides toward -y in front of it. -->
    <body name="cupboard" childclass="kitchen" pos="2.05 -1.0 0">
        <geom name="cupboard_side_l" class="kitchen_body" type="box" pos="0 0.54 0.7" size="0.25 0.01 0.7"/>
        <geom name="cupboard_side_r" class="kitchen_body" type="box" pos="0 -0.54 0.7" size="0.25 0.01 0.7"/>
        <geom name="cupboard_back" class="kitchen_body" type="box" pos="0.24 0 0.7" size="0.01 0.53 0.7"/>
        <geom name="cupboard_bottom" class="kitchen_body" type="box" pos="0 0 0.03" size="0.25 0.53 0.03"/>
        <geom name="cupboard_top" class="kitchen_body" type="box" pos="0 0 1.39" size="0.25 0.53 0.01"/>
        <geom name="cupboard_shelf" class="kitchen_body" type="box" pos="0.02 0 0.7" size="0.22 0.53 0.01"/>
        <geom name="cupboard_fixed_panel" class="kitchen_door" type="box" pos="-0.26 -0.275 0.7" size="0.01 0.275 0.66"/>
      <body name="sliding_door" pos="-0.285 0.275 0.7">
        <joint name="sliding_door_joint" class="kitchen_slide" axis="0 -1 0" range="0 0.5" damping="6" frictionloss="2"/>
        <geom name="sliding_door_panel" class="kitchen_door" type="box" size="0.01 0.275 0.66"/>
        <geom name="sliding_door_handle_bar" class="kitchen_handle" type="capsule" fromto="-0.06 0.22 0.175 -0.06 0.22 0.425" size="0.011"/>
        <geom name="sliding_door_handle_post0" class="kitchen_handle" type="capsule" fromto="-0.06 0.22 0.19 -0.01 0.22 0.19" size="0.007"/>
        <geom name="sliding_door_handle_post1" class="kitchen_handle" type="capsule" fromto="-0.06 0.22 0.41 -0.01 0.22 0.41" size="0.007"/>
        <site name="sliding_door_handle" pos="-0.06 0.22 0.3"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- Moving parts touch their (world-fixed) carcass only through joint limits. -->
    <exclude body1="cabinet" body2="cabinet_door_left"/>
    <exclude body1="cabinet" body2="cabinet_door_right"/>
    <exclude body1="cabinet" body2="drawer"/>
    <exclude body1="cabinet" body2="microwave_door"/>
    <exclude body1="microwave" body2="microwave_door"/>
    <exclude body1="cabinet_door_left" body2="drawer"/>
    <exclude body1="cabinet_door_right" body2="drawer"/>
    <exclude body1="cabinet_door_left" body2="cabinet_door_right"/>
    <exclude body1="dishwasher" body2="dishwasher_door"/>
    <exclude body1="dishwasher" body2="dishwasher_tray"/>
    <exclude body1="dishwasher_door" body2="dishwasher_tray"/>
    <exclude body1="cabinet" body2="dishwasher_tray"/>
    <exclude body1="cabinet" body2="dishwasher_door"/>
    <exclude body1="fridge" body2="fridge_door"/>
    <exclude body1="cupboard" body2="sliding_door"/>
  </contact>
</mujoco>
