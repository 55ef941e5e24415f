<?xml version="1.0"?>
<!-- Spangle: skid-steer base (4 driven wheels), 3-joint arm, wrist roll, two-finger gripper,
     stereo camera head. Primitive shapes only. Limits match sas_pipe/constants.py. -->
<robot name="spangle">
  <material name="grey"><color rgba="0.55 0.55 0.55 1"/></material>
  <material name="dark"><color rgba="0.18 0.18 0.18 1"/></material>
  <material name="steel"><color rgba="0.70 0.70 0.68 1"/></material>
  <material name="brown"><color rgba="0.45 0.33 0.22 1"/></material>
  <material name="magenta"><color rgba="0.90 0.10 0.75 1"/></material>
  <link name="base_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="14.0"/><inertia ixx="0.1218" ixy="0" ixz="0" iyy="0.242667" iyz="0" izz="0.330867"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.44 0.30 0.12"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.44 0.30 0.12"/></geometry></collision>
  </link>
  <link name="wheel_fl_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.000815" ixy="0" ixz="0" iyy="0.00147" iyz="0" izz="0.000815"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry></collision>
  </link>
  <joint name="wheel_fl" type="continuous">
    <parent link="base_link"/><child link="wheel_fl_link"/>
    <origin xyz="0.13 0.175 -0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0" effort="6.0" velocity="20.0"/>
  </joint>
  <link name="wheel_fr_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.000815" ixy="0" ixz="0" iyy="0.00147" iyz="0" izz="0.000815"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry></collision>
  </link>
  <joint name="wheel_fr" type="continuous">
    <parent link="base_link"/><child link="wheel_fr_link"/>
    <origin xyz="0.13 -0.175 -0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0" effort="6.0" velocity="20.0"/>
  </joint>
  <link name="wheel_rl_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.000815" ixy="0" ixz="0" iyy="0.00147" iyz="0" izz="0.000815"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry></collision>
  </link>
  <joint name="wheel_rl" type="continuous">
    <parent link="base_link"/><child link="wheel_rl_link"/>
    <origin xyz="-0.13 0.175 -0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0" effort="6.0" velocity="20.0"/>
  </joint>
  <link name="wheel_rr_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.000815" ixy="0" ixz="0" iyy="0.00147" iyz="0" izz="0.000815"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry></collision>
  </link>
  <joint name="wheel_rr" type="continuous">
    <parent link="base_link"/><child link="wheel_rr_link"/>
    <origin xyz="-0.13 -0.175 -0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0" effort="6.0" velocity="20.0"/>
  </joint>
  <link name="mast">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.019345" ixy="0" ixz="0" iyy="0.019345" iyz="0" izz="0.00025"/></inertial>
    <visual><origin xyz="0 0 0.31" rpy="0 0 0"/><geometry><box size="0.05 0.05 0.62"/></geometry><material name="steel"/></visual>
    <collision><origin xyz="0 0 0.31" rpy="0 0 0"/><geometry><box size="0.05 0.05 0.62"/></geometry></collision>
  </link>
  <joint name="mast_joint" type="fixed">
    <parent link="base_link"/><child link="mast"/>
    <origin xyz="-0.10 0 0.06" rpy="0 0 0"/>
  </joint>
  <link name="camera_head">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.00068" ixy="0" ixz="0" iyy="8e-05" iyz="0" izz="0.00068"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.04 0.16 0.04"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.04 0.16 0.04"/></geometry></collision>
  </link>
  <joint name="camera_head_joint" type="fixed">
    <parent link="mast"/><child link="camera_head"/>
    <origin xyz="0 0 0.64" rpy="0 0 0"/>
  </joint>
  <link name="camera_left">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="3.33333e-07" ixy="0" ixz="0" iyy="3.33333e-07" iyz="0" izz="3.33333e-07"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.01 0.01 0.01"/></geometry><material name="dark"/></visual>
  </link>
  <joint name="camera_left_joint" type="fixed">
    <parent link="camera_head"/><child link="camera_left"/>
    <origin xyz="0.025 0.05 0" rpy="0 0.2618 0"/>
  </joint>
  <link name="camera_right">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="3.33333e-07" ixy="0" ixz="0" iyy="3.33333e-07" iyz="0" izz="3.33333e-07"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.01 0.01 0.01"/></geometry><material name="dark"/></visual>
  </link>
  <joint name="camera_right_joint" type="fixed">
    <parent link="camera_head"/><child link="camera_right"/>
    <origin xyz="0.025 -0.05 0" rpy="0 0.2618 0"/>
  </joint>
  <link name="turret">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.00453958" ixy="0" ixz="0" iyy="0.00453958" iyz="0" izz="0.0010125"/></inertial>
    <visual><origin xyz="0 0 0.11" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.22"/></geometry><material name="steel"/></visual>
    <collision><origin xyz="0 0 0.11" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.22"/></geometry></collision>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="base_link"/><child link="turret"/>
    <origin xyz="0.10 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="30.0" velocity="1.0"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0.16 0 0" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.000416667" ixy="0" ixz="0" iyy="0.00874167" iyz="0" izz="0.00874167"/></inertial>
    <visual><origin xyz="0.16 0 0" rpy="0 0 0"/><geometry><box size="0.32 0.05 0.05"/></geometry><material name="steel"/></visual>
    <collision><origin xyz="0.16 0 0" rpy="0 0 0"/><geometry><box size="0.32 0.05 0.05"/></geometry></collision>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="turret"/><child link="upper_arm"/>
    <origin xyz="0 0 0.22" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="40.0" velocity="1.0"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.11 0 0" rpy="0 0 0"/><mass value="0.7"/><inertia ixx="0.00023625" ixy="0" ixz="0" iyy="0.00294146" iyz="0" izz="0.00294146"/></inertial>
    <visual><origin xyz="0.11 0 0" rpy="0 0 0"/><geometry><box size="0.22 0.045 0.045"/></geometry><material name="steel"/></visual>
    <collision><origin xyz="0.11 0 0" rpy="0 0 0"/><geometry><box size="0.22 0.045 0.045"/></geometry></collision>
  </link>
  <joint name="elbow_pitch" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.32 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6" upper="2.6" effort="25.0" velocity="1.0"/>
    <dynamics damping="0.3" friction="0"/>
  </joint>
  <link name="wrist">
    <inertial><origin xyz="0.04 0 0" rpy="0 0 0"/><mass value="0.35"/><inertia ixx="0.000525" ixy="0" ixz="0" iyy="0.000562917" iyz="0" izz="0.000247917"/></inertial>
    <visual><origin xyz="0.025 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.028" length="0.05"/></geometry><material name="steel"/></visual>
    <visual><origin xyz="0.06 0 0" rpy="0 0 0"/><geometry><box size="0.02 0.05 0.12"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0.025 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.028" length="0.05"/></geometry></collision>
    <collision><origin xyz="0.06 0 0" rpy="0 0 0"/><geometry><box size="0.02 0.05 0.12"/></geometry></collision>
  </link>
  <joint name="wrist_roll" type="revolute">
    <parent link="forearm"/><child link="wrist"/>
    <origin xyz="0.22 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="6.0" velocity="1.5"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="wrist_marker_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.02"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="1e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.038" length="0.045"/></geometry><material name="magenta"/></visual>
  </link>
  <joint name="wrist_marker_joint" type="fixed">
    <parent link="wrist"/><child link="wrist_marker_link"/>
    <origin xyz="0.025 0 0" rpy="0 0 0"/>
  </joint>
  <link name="finger_left_link">
    <inertial><origin xyz="0.03 0 0.0075" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="4.6875e-06" ixy="0" ixz="0" iyy="1.59375e-05" iyz="0" izz="1.875e-05"/></inertial>
    <visual><origin xyz="0.03 0 0.0075" rpy="0 0 0"/><geometry><box size="0.06 0.03 0.015"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0.03 0 0.0075" rpy="0 0 0"/><geometry><box size="0.06 0.03 0.015"/></geometry></collision>
  </link>
  <joint name="finger_left" type="prismatic">
    <parent link="wrist"/><child link="finger_left_link"/>
    <origin xyz="0.07 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.04" effort="20.0" velocity="0.025"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="finger_right_link">
    <inertial><origin xyz="0.03 0 -0.0075" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="4.6875e-06" ixy="0" ixz="0" iyy="1.59375e-05" iyz="0" izz="1.875e-05"/></inertial>
    <visual><origin xyz="0.03 0 -0.0075" rpy="0 0 0"/><geometry><box size="0.06 0.03 0.015"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0.03 0 -0.0075" rpy="0 0 0"/><geometry><box size="0.06 0.03 0.015"/></geometry></collision>
  </link>
  <joint name="finger_right" type="prismatic">
    <parent link="wrist"/><child link="finger_right_link"/>
    <origin xyz="0.07 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0.0" upper="0.04" effort="20.0" velocity="0.025"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
</robot>
