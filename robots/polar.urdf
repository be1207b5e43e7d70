<?xml version="1.0"?>
<!--
  Polar manipulator of the paper (Sec. VI, eq. 30; MATH.md section 2).
  q = (theta, r): a revolute joint about the vertical z axis, then a prismatic joint along the
  rotated x axis. The joint origins coincide and the point mass M sits at the prismatic joint's
  frame origin, so the mass is at distance q_r = r from the axis: x = r (cos theta, sin theta, 0).
  The plane z = 0 is horizontal (gravity along -z), so gravity exerts no joint force: g(q) = 0 and
    D = diag(M r^2, M),  c = [2 M r r' theta', -M r theta'^2].
  M = 1 kg here; vpf_sym.robots.load("polar", mass=M) changes it. r > 0 keeps D invertible.
-->
<robot name="polar">
  <link name="base"/>
  <!-- massless rotating arm -->
  <link name="arm"/>
  <link name="gripper">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="theta" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="10" effort="100"/>
  </joint>
  <joint name="r" type="prismatic">
    <parent link="arm"/>
    <child link="gripper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.1" upper="5.0" velocity="10" effort="100"/>
  </joint>
</robot>
