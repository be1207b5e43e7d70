<?xml version="1.0"?>
<!-- Test tree for vpf_sym's symbolic twin: unaligned revolute, continuous and prismatic axes,
     a -z axis, a branch (l1 has two children), a fixed joint, offset inertial frames. -->
<robot name="tree_unaligned">
  <link name="base"></link>
  <link name="l1"><inertial><origin xyz="0.0794 0.0551 -0.0550" rpy="0.642 0.594 -0.064"/><mass value="2.0627"/><inertia ixx="0.013688" ixy="0" ixz="0" iyy="0.002544" iyz="0" izz="0.015855"/></inertial></link>
  <link name="l2"><inertial><origin xyz="-0.0443 -0.0490 -0.0110" rpy="0.585 0.244 0.978"/><mass value="1.2576"/><inertia ixx="0.014145" ixy="0" ixz="0" iyy="0.013613" iyz="0" izz="0.006967"/></inertial></link>
  <link name="l3"><inertial><origin xyz="-0.0680 0.0225 -0.0912" rpy="0.834 0.258 0.028"/><mass value="1.0383"/><inertia ixx="0.005082" ixy="0" ixz="0" iyy="0.002487" iyz="0" izz="0.002897"/></inertial></link>
  <link name="l4"><inertial><origin xyz="-0.0505 -0.0976 -0.0615" rpy="-0.993 0.660 -0.691"/><mass value="1.7422"/><inertia ixx="0.003859" ixy="0" ixz="0" iyy="0.010302" iyz="0" izz="0.008728"/></inertial></link>
  <link name="l5"><inertial><origin xyz="0.0761 0.0020 0.0694" rpy="0.082 0.016 0.743"/><mass value="1.1690"/><inertia ixx="0.006064" ixy="0" ixz="0" iyy="0.004772" iyz="0" izz="0.010188"/></inertial></link>
  <link name="l6"><inertial><origin xyz="0.0196 -0.0881 -0.0225" rpy="-0.241 0.957 0.180"/><mass value="1.4032"/><inertia ixx="0.008794" ixy="0" ixz="0" iyy="0.009932" iyz="0" izz="0.002432"/></inertial></link>
  <link name="tip_link"><inertial><origin xyz="0.0276 0.0353 -0.0698" rpy="-0.807 0.936 -0.570"/><mass value="2.0126"/><inertia ixx="0.005254" ixy="0" ixz="0" iyy="0.007715" iyz="0" izz="0.005802"/></inertial></link>
  <joint name="j1_unaligned_revolute" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0.1 0 0.2" rpy="0.1 0.2 0.3"/><axis xyz="0.3 -0.5 0.81"/><limit lower="-2" upper="2" effort="50" velocity="3"/></joint>
  <joint name="j2_unaligned_continuous" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="0 0.15 0.3" rpy="0.4 -0.2 0.1"/><axis xyz="1 1 0"/><limit effort="40" velocity="2"/></joint>
  <joint name="j3_unaligned_prismatic" type="prismatic"><parent link="l2"/><child link="l3"/><origin xyz="0.2 0 0.1" rpy="0 0.3 0"/><axis xyz="0.2 0.9 -0.3"/><limit lower="-0.3" upper="0.4" effort="100" velocity="1"/></joint>
  <joint name="j4_minus_z_revolute" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="0 0 0.25" rpy="-0.3 0 0.2"/><axis xyz="0 0 -1"/><limit lower="-1.5" upper="2.5" effort="30" velocity="2"/></joint>
  <joint name="j5_branch_continuous_y" type="continuous"><parent link="l1"/><child link="l5"/><origin xyz="-0.1 0.2 0.05" rpy="0 0 0.7"/><axis xyz="0 1 0"/></joint>
  <joint name="j6_prismatic_z" type="prismatic"><parent link="l5"/><child link="l6"/><origin xyz="0.05 0 0.1" rpy="0.2 0.1 0"/><axis xyz="0 0 1"/><limit lower="0" upper="0.5" effort="100" velocity="1"/></joint>
  <joint name="tip_fixed" type="fixed"><parent link="l4"/><child link="tip_link"/><origin xyz="0.1 0.05 0.2" rpy="0.3 0.2 0.1"/></joint>
</robot>
