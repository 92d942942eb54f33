<?xml version="1.0"?>
<!--
  camtrack test data: Kinova JACO2 6-DOF spherical-wrist arm, j2s6s200 (two-finger
  hand; the fingers are not on the chain and are left out).  Written for camtrack
  from Kinova's published figures, not copied from another file:
    - link lengths of the JACO2 6DOF-S DH table (Kinova, "DH parameters" of the
      JACO2 user guide / kinova-ros documentation): D1 = 0.2755, D2 = 0.41,
      D3 = 0.2073, D4 = 0.0743, D5 = 0.0743, D6 = 0.1687, e2 = 0.0098 m, and
      classic DH rows (alpha, a, d):
        1 (pi/2, 0, D1)   2 (pi, D2, 0)   3 (pi/2, 0, -e2)
        4 (pi/2, 0, -(D3+D4))   5 (pi/2, 0, 0)   6 (pi, 0, -(D5+D6));
    - joint types and ranges as in kinova_description's j2s6s200: joints 1, 4, 5,
      6 continuous, joint 2 revolute 47..313 deg, joint 3 revolute 19..341 deg;
    - velocity limits: JACO2 actuator speeds, 36 deg/s (joints 1-3) and 48 deg/s
      (joints 4-6).
  Frames: each joint frame is the DH frame before it, joint i turning DH theta_i
  with theta_1 = -q1, theta_2 = q2 - pi/2, theta_3 = q3 + pi/2, theta_4 = q4,
  theta_5 = q5, theta_6 = q6 + pi/2 (our offsets: every joint at pi is the upright
  "candle" pose, the middle of joint 2's and joint 3's ranges); the end effector is
  DH frame 6 (z out of the hand).  The continuous joints carry no lower/upper:
  camtrack gives them the drive protocol's position range.
  tests/test_urdf_kinova.cpp checks the FK against the DH product computed by hand.
-->
<robot name="j2s6s200">
  <link name="root"/>
  <link name="j2s6s200_link_base"/>
  <link name="j2s6s200_link_1"/>
  <link name="j2s6s200_link_2"/>
  <link name="j2s6s200_link_3"/>
  <link name="j2s6s200_link_4"/>
  <link name="j2s6s200_link_5"/>
  <link name="j2s6s200_link_6"/>
  <link name="j2s6s200_end_effector"/>
  <joint name="connect_root_and_world" type="fixed">
    <parent link="root"/>
    <child link="j2s6s200_link_base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="j2s6s200_joint_1" type="continuous">
    <parent link="j2s6s200_link_base"/>
    <child link="j2s6s200_link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit effort="40" velocity="0.6283185307179586"/>
  </joint>
  <joint name="j2s6s200_joint_2" type="revolute">
    <parent link="j2s6s200_link_1"/>
    <child link="j2s6s200_link_2"/>
    <origin xyz="0 0 0.2755" rpy="0 1.5707963267948966 -1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.8203047484373349" upper="5.462880558742252" effort="80" velocity="0.6283185307179586"/>
  </joint>
  <joint name="j2s6s200_joint_3" type="revolute">
    <parent link="j2s6s200_link_2"/>
    <child link="j2s6s200_link_3"/>
    <origin xyz="0.41 0 0" rpy="3.141592653589793 0 -1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.3316125578789226" upper="5.951572749300664" effort="40" velocity="0.6283185307179586"/>
  </joint>
  <joint name="j2s6s200_joint_4" type="continuous">
    <parent link="j2s6s200_link_3"/>
    <child link="j2s6s200_link_4"/>
    <origin xyz="0 0 -0.0098" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="0.8377580409572781"/>
  </joint>
  <joint name="j2s6s200_joint_5" type="continuous">
    <parent link="j2s6s200_link_4"/>
    <child link="j2s6s200_link_5"/>
    <origin xyz="0 0 -0.2816" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="0.8377580409572781"/>
  </joint>
  <joint name="j2s6s200_joint_6" type="continuous">
    <parent link="j2s6s200_link_5"/>
    <child link="j2s6s200_link_6"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="0.8377580409572781"/>
  </joint>
  <joint name="j2s6s200_joint_end_effector" type="fixed">
    <parent link="j2s6s200_link_6"/>
    <child link="j2s6s200_end_effector"/>
    <origin xyz="0 0 -0.243" rpy="3.141592653589793 0 0"/>
  </joint>
</robot>
