<?xml version="1.0"?>
<!--
  Holonomic mobile manipulator (7 DOF) of shrink-sampler.

  Every Denavit-Hartenberg frame of the paper's Table I is the frame of one link of this file
  (see docs/robot.md and shrink_sampler/robot_model.py, LINK_DH_FRAMES):

    DH base frame -> base_y_link      DH frame 1    -> base_link
    DH frame 2    -> dh_frame_2       DH frame 3    -> dh_frame_3
    DH frame 4-I  -> dh_frame_4i      DH frame 4-II -> dh_frame_4ii
    DH frame 5    -> hand_link

  A URDF joint's child frame lies on the joint axis, whereas DH frames 2, 3 and 4-I sit at the
  far end of the link that the joint moves (r = l2, l3, l4 off its axis). No joint child can
  therefore be those frames; they are massless leaf links fixed to the link that carries them.
  The geometry links lower_arm_link, forearm_link and wrist_link have their frame on their
  joint axis, with the x axis along the link.

  Lengths (metres): l0 = 0.25 (base centre height), l1 = 0.275, l2 = 0.5, l3 = 0.25,
  l4 = 0.125, l5 = 0.05. pi/2 is written as 1.5707963267948966.

  Leaf frame links are declared after the movable chain so that pybullet numbers the seven
  movable joints 0..6 in the order of robot_model.JOINT_NAMES.
-->
<robot name="mobile_manipulator">

  <material name="base_grey">
    <color rgba="0.30 0.33 0.40 1.0"/>
  </material>
  <material name="arm_orange">
    <color rgba="0.95 0.55 0.10 1.0"/>
  </material>
  <material name="hand_green">
    <color rgba="0.15 0.70 0.30 1.0"/>
  </material>

  <!-- Fixed root at the world origin, on the floor. -->
  <link name="world">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
  </link>

  <!-- Holonomic base: x, then y, then yaw. The dummy links carry no geometry. -->
  <joint name="base_x" type="prismatic">
    <parent link="world"/>
    <child link="base_x_link"/>
    <!-- Lift to the base centre height l0 here, so that base_y_link is the DH base frame. -->
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <!-- Wide on purpose: the planner enforces the world's bounds. -->
    <limit lower="-50" upper="50" effort="1000" velocity="1.0"/>
  </joint>

  <link name="base_x_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
  </link>

  <joint name="base_y" type="prismatic">
    <parent link="base_x_link"/>
    <child link="base_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-50" upper="50" effort="1000" velocity="1.0"/>
  </joint>

  <!-- DH base frame: translation (q1, q2, l0), world orientation. -->
  <link name="base_y_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
  </link>

  <!--
    DH link 1 (d = l1, theta = pi/2 + q3, r = 0, alpha = pi/2):
    Rz(pi/2 + q3) Tz(l1) Rx(pi/2) = Tz(l1) Rz(pi/2) Rx(pi/2) Rot(y, q3), because the yaw axis
    (base z) is the y axis of frame 1. Hence origin rpy = (pi/2, 0, pi/2) and axis y.
  -->
  <joint name="base_yaw" type="continuous">
    <parent link="base_y_link"/>
    <child link="base_link"/>
    <origin xyz="0 0 0.275" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="0 1 0"/>
    <limit effort="1000" velocity="1.0"/>
  </joint>

  <!--
    DH frame 1, at the shoulder (z = 0.525 above the floor). Its y axis points up, so the base
    cylinder (centre 0.275 below, i.e. at y = -0.275) is turned from z onto y.
  -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 -0.275 0" rpy="0 0 0"/>
      <mass value="20"/>
      <inertia ixx="0.616667" ixy="0" ixz="0" iyy="0.4" iyz="0" izz="0.616667"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.275 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.2" length="0.5"/>
      </geometry>
      <material name="base_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.275 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.2" length="0.5"/>
      </geometry>
    </collision>
  </link>

  <!-- DH link 2, rotation part: Rz(pi/2 + q4) about z1. -->
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="lower_arm_link"/>
    <origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="100" velocity="1.0"/>
  </joint>

  <!-- Frame at the shoulder, x along the lower arm (up when all joints are zero). -->
  <link name="lower_arm_link">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.000625" ixy="0" ixz="0" iyy="0.0419792" iyz="0" izz="0.0419792"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.5"/>
      </geometry>
      <material name="arm_orange"/>
    </visual>
    <collision>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.5"/>
      </geometry>
    </collision>
  </link>

  <!-- Rest of DH link 2 (Tx(l2) Rx(pi/2)), then DH link 3's rotation Rz(q5) about z2. -->
  <joint name="elbow" type="revolute">
    <parent link="lower_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0.5 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="100" velocity="1.0"/>
  </joint>

  <!-- Frame at the elbow, x along the forearm. -->
  <link name="forearm_link">
    <inertial>
      <origin xyz="0.125 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0003125" ixy="0" ixz="0" iyy="0.00536458" iyz="0" izz="0.00536458"/>
    </inertial>
    <visual>
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.25"/>
      </geometry>
      <material name="arm_orange"/>
    </visual>
    <collision>
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.25"/>
      </geometry>
    </collision>
  </link>

  <!-- Rest of DH link 3 (Tx(l3)), then DH link 4-I's rotation Rz(q6) about z3. -->
  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_link"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="100" velocity="1.0"/>
  </joint>

  <!-- Frame at the wrist pitch joint, x along the wrist link. -->
  <link name="wrist_link">
    <inertial>
      <origin xyz="0.0625 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.00015625" ixy="0" ixz="0" iyy="0.000729167" iyz="0" izz="0.000729167"/>
    </inertial>
    <visual>
      <origin xyz="0.0625 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.125"/>
      </geometry>
      <material name="arm_orange"/>
    </visual>
    <collision>
      <origin xyz="0.0625 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.125"/>
      </geometry>
    </collision>
  </link>

  <!--
    Rest of DH link 4-I (Tx(l4)), DH link 4-II (Rz(pi/2) Rx(pi/2)), DH link 5's Tz(l5), then
    its rotation Rz(q7). Tx(l4) Rz(pi/2) Rx(pi/2) Tz(l5) = translation (l4 + l5, 0, 0) with
    rpy (pi/2, 0, pi/2), because Rz(pi/2) Rx(pi/2) turns z into x.
  -->
  <joint name="wrist_roll" type="continuous">
    <parent link="wrist_link"/>
    <child link="hand_link"/>
    <origin xyz="0.175 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit effort="100" velocity="1.0"/>
  </joint>

  <!-- DH frame 5 = hand centre, z along the roll axis; the box's 0.10 side lies along z. -->
  <link name="hand_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0003125" ixy="0" ixz="0" iyy="0.0002525" iyz="0" izz="6.5e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.01 0.05 0.1"/>
      </geometry>
      <material name="hand_green"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.01 0.05 0.1"/>
      </geometry>
    </collision>
  </link>

  <!-- Leaf links that are the DH frames lying off a joint axis; massless-ish, no geometry. -->
  <joint name="dh_frame_2_joint" type="fixed">
    <parent link="lower_arm_link"/>
    <child link="dh_frame_2"/>
    <origin xyz="0.5 0 0" rpy="1.5707963267948966 0 0"/>
  </joint>

  <link name="dh_frame_2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
  </link>

  <joint name="dh_frame_3_joint" type="fixed">
    <parent link="forearm_link"/>
    <child link="dh_frame_3"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
  </joint>

  <link name="dh_frame_3">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
  </link>

  <joint name="dh_frame_4i_joint" type="fixed">
    <parent link="wrist_link"/>
    <child link="dh_frame_4i"/>
    <origin xyz="0.125 0 0" rpy="0 0 0"/>
  </joint>

  <link name="dh_frame_4i">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
  </link>

  <joint name="dh_frame_4ii_joint" type="fixed">
    <parent link="wrist_link"/>
    <child link="dh_frame_4ii"/>
    <origin xyz="0.125 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>

  <link name="dh_frame_4ii">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
  </link>

</robot>
