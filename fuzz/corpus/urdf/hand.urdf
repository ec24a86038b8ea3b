palm
<?xml version="1.0"?>
<!-- The true hand of eyecatch's simulated world: its geometry, masses and joints, the
     source of truth for the contact physics (host-sim/src/world/hand_geometry.rs).

     Frame of the palm link = the camera frame C: origin at the camera's optical centre in
     the middle of the palm, z the palm normal out of the hand toward the ball, x and y in
     the palm plane. The 5 mm plexiglass plate in front of the camera is the palm's front
     face (z = 0 ... 0.005); the camera/wrist housing and the forearm stand behind it.

     Four fingers, two on each of the palm's x edges, centred 2.5 cm either side of the
     edge's midpoint. Finger f = 0 (+x,+y), 1 (+x,-y), 2 (-x,-y), 3 (-x,+y); fingers 0-1 face
     2-3. Each finger is four Dynamixel AX-12 joints: a spread joint (axis x) on a knuckle
     servo, then proximal, middle and distal flexion joints (axis -y), with phalanges of
     5.0, 4.5 and 3.5 cm: AX-12 brackets 32 mm thick and 40 mm wide (the servo is
     32 x 50 x 40 mm), each with a 3 mm rubber pad on the side facing the palm's centre.
     Joint angle 0 = servo position 512; the open hand's fingers stand straight out of the
     palm. Limits: the servo's 300 degree range; effort: the AX-12's 1.5 N m stall torque
     at 12 V; velocity: its 59 rpm no-load speed. Masses: a servo with its bracket, 60 g
     (each joint's servo rides in the link before it); the distal link is a bracket and
     pad, 15 g. -->
<robot name="eyecatch_hand">
  <link name="palm">
    <inertial><mass value="0.3"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
    <visual><origin xyz="0 0 0.0025"/><geometry><box size="0.1 0.1 0.005"/></geometry></visual>
    <collision name="plexiglass"><origin xyz="0 0 0.0025"/><geometry><box size="0.1 0.1 0.005"/></geometry></collision>
    <visual><origin xyz="0 0 -0.05"/><geometry><box size="0.07 0.07 0.1"/></geometry></visual>
    <collision name="housing"><origin xyz="0 0 -0.05"/><geometry><box size="0.07 0.07 0.1"/></geometry></collision>
    <visual><origin xyz="0 0 -0.225"/><geometry><cylinder radius="0.06" length="0.25"/></geometry></visual>
    <collision name="forearm"><origin xyz="0 0 -0.225"/><geometry><cylinder radius="0.06" length="0.25"/></geometry></collision>
  </link>
  <link name="finger0_knuckle">
    <inertial>
      <origin xyz="0 0 0.0200"/>
      <mass value="0.06"/>
      <inertia ixx="1.600e-05" ixy="0" ixz="0" iyy="1.312e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0200"/><geometry><box size="0.032 0.04 0.04"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0200"/><geometry><box size="0.032 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="finger0_spread" type="revolute">
    <parent link="palm"/>
    <child link="finger0_knuckle"/>
    <origin xyz="0.0660 0.0250 0.0050" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger0_proximal">
    <inertial>
      <origin xyz="0 0 0.0250"/>
      <mass value="0.06"/>
      <inertia ixx="2.050e-05" ixy="0" ixz="0" iyy="1.762e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0250"/><geometry><box size="0.032 0.04 0.05"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0250"/><geometry><box size="0.032 0.04 0.05"/></geometry></collision>
    <visual><origin xyz="-0.0175 0 0.0250"/><geometry><box size="0.003 0.04 0.05"/></geometry></visual>
    <collision name="pad"><origin xyz="-0.0175 0 0.0250"/><geometry><box size="0.003 0.04 0.05"/></geometry></collision>
  </link>
  <joint name="finger0_proximal" type="revolute">
    <parent link="finger0_knuckle"/>
    <child link="finger0_proximal"/>
    <origin xyz="0.0000 0.0000 0.0400" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger0_middle">
    <inertial>
      <origin xyz="0 0 0.0225"/>
      <mass value="0.06"/>
      <inertia ixx="1.812e-05" ixy="0" ixz="0" iyy="1.524e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0225"/><geometry><box size="0.032 0.04 0.045"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0225"/><geometry><box size="0.032 0.04 0.045"/></geometry></collision>
    <visual><origin xyz="-0.0175 0 0.0225"/><geometry><box size="0.003 0.04 0.045"/></geometry></visual>
    <collision name="pad"><origin xyz="-0.0175 0 0.0225"/><geometry><box size="0.003 0.04 0.045"/></geometry></collision>
  </link>
  <joint name="finger0_middle" type="revolute">
    <parent link="finger0_proximal"/>
    <child link="finger0_middle"/>
    <origin xyz="0.0000 0.0000 0.0500" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger0_distal">
    <inertial>
      <origin xyz="0 0 0.0175"/>
      <mass value="0.015"/>
      <inertia ixx="3.531e-06" ixy="0" ixz="0" iyy="2.811e-06" iyz="0" izz="3.280e-06"/>
    </inertial>
    <visual><origin xyz="0 0 0.0175"/><geometry><box size="0.032 0.04 0.035"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0175"/><geometry><box size="0.032 0.04 0.035"/></geometry></collision>
    <visual><origin xyz="-0.0175 0 0.0175"/><geometry><box size="0.003 0.04 0.035"/></geometry></visual>
    <collision name="pad"><origin xyz="-0.0175 0 0.0175"/><geometry><box size="0.003 0.04 0.035"/></geometry></collision>
  </link>
  <joint name="finger0_distal" type="revolute">
    <parent link="finger0_middle"/>
    <child link="finger0_distal"/>
    <origin xyz="0.0000 0.0000 0.0450" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger1_knuckle">
    <inertial>
      <origin xyz="0 0 0.0200"/>
      <mass value="0.06"/>
      <inertia ixx="1.600e-05" ixy="0" ixz="0" iyy="1.312e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0200"/><geometry><box size="0.032 0.04 0.04"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0200"/><geometry><box size="0.032 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="finger1_spread" type="revolute">
    <parent link="palm"/>
    <child link="finger1_knuckle"/>
    <origin xyz="0.0660 -0.0250 0.0050" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger1_proximal">
    <inertial>
      <origin xyz="0 0 0.0250"/>
      <mass value="0.06"/>
      <inertia ixx="2.050e-05" ixy="0" ixz="0" iyy="1.762e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0250"/><geometry><box size="0.032 0.04 0.05"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0250"/><geometry><box size="0.032 0.04 0.05"/></geometry></collision>
    <visual><origin xyz="-0.0175 0 0.0250"/><geometry><box size="0.003 0.04 0.05"/></geometry></visual>
    <collision name="pad"><origin xyz="-0.0175 0 0.0250"/><geometry><box size="0.003 0.04 0.05"/></geometry></collision>
  </link>
  <joint name="finger1_proximal" type="revolute">
    <parent link="finger1_knuckle"/>
    <child link="finger1_proximal"/>
    <origin xyz="0.0000 0.0000 0.0400" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger1_middle">
    <inertial>
      <origin xyz="0 0 0.0225"/>
      <mass value="0.06"/>
      <inertia ixx="1.812e-05" ixy="0" ixz="0" iyy="1.524e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0225"/><geometry><box size="0.032 0.04 0.045"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0225"/><geometry><box size="0.032 0.04 0.045"/></geometry></collision>
    <visual><origin xyz="-0.0175 0 0.0225"/><geometry><box size="0.003 0.04 0.045"/></geometry></visual>
    <collision name="pad"><origin xyz="-0.0175 0 0.0225"/><geometry><box size="0.003 0.04 0.045"/></geometry></collision>
  </link>
  <joint name="finger1_middle" type="revolute">
    <parent link="finger1_proximal"/>
    <child link="finger1_middle"/>
    <origin xyz="0.0000 0.0000 0.0500" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger1_distal">
    <inertial>
      <origin xyz="0 0 0.0175"/>
      <mass value="0.015"/>
      <inertia ixx="3.531e-06" ixy="0" ixz="0" iyy="2.811e-06" iyz="0" izz="3.280e-06"/>
    </inertial>
    <visual><origin xyz="0 0 0.0175"/><geometry><box size="0.032 0.04 0.035"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0175"/><geometry><box size="0.032 0.04 0.035"/></geometry></collision>
    <visual><origin xyz="-0.0175 0 0.0175"/><geometry><box size="0.003 0.04 0.035"/></geometry></visual>
    <collision name="pad"><origin xyz="-0.0175 0 0.0175"/><geometry><box size="0.003 0.04 0.035"/></geometry></collision>
  </link>
  <joint name="finger1_distal" type="revolute">
    <parent link="finger1_middle"/>
    <child link="finger1_distal"/>
    <origin xyz="0.0000 0.0000 0.0450" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger2_knuckle">
    <inertial>
      <origin xyz="0 0 0.0200"/>
      <mass value="0.06"/>
      <inertia ixx="1.600e-05" ixy="0" ixz="0" iyy="1.312e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0200"/><geometry><box size="0.032 0.04 0.04"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0200"/><geometry><box size="0.032 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="finger2_spread" type="revolute">
    <parent link="palm"/>
    <child link="finger2_knuckle"/>
    <origin xyz="-0.0660 -0.0250 0.0050" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger2_proximal">
    <inertial>
      <origin xyz="0 0 0.0250"/>
      <mass value="0.06"/>
      <inertia ixx="2.050e-05" ixy="0" ixz="0" iyy="1.762e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0250"/><geometry><box size="0.032 0.04 0.05"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0250"/><geometry><box size="0.032 0.04 0.05"/></geometry></collision>
    <visual><origin xyz="0.0175 0 0.0250"/><geometry><box size="0.003 0.04 0.05"/></geometry></visual>
    <collision name="pad"><origin xyz="0.0175 0 0.0250"/><geometry><box size="0.003 0.04 0.05"/></geometry></collision>
  </link>
  <joint name="finger2_proximal" type="revolute">
    <parent link="finger2_knuckle"/>
    <child link="finger2_proximal"/>
    <origin xyz="0.0000 0.0000 0.0400" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger2_middle">
    <inertial>
      <origin xyz="0 0 0.0225"/>
      <mass value="0.06"/>
      <inertia ixx="1.812e-05" ixy="0" ixz="0" iyy="1.524e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0225"/><geometry><box size="0.032 0.04 0.045"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0225"/><geometry><box size="0.032 0.04 0.045"/></geometry></collision>
    <visual><origin xyz="0.0175 0 0.0225"/><geometry><box size="0.003 0.04 0.045"/></geometry></visual>
    <collision name="pad"><origin xyz="0.0175 0 0.0225"/><geometry><box size="0.003 0.04 0.045"/></geometry></collision>
  </link>
  <joint name="finger2_middle" type="revolute">
    <parent link="finger2_proximal"/>
    <child link="finger2_middle"/>
    <origin xyz="0.0000 0.0000 0.0500" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger2_distal">
    <inertial>
      <origin xyz="0 0 0.0175"/>
      <mass value="0.015"/>
      <inertia ixx="3.531e-06" ixy="0" ixz="0" iyy="2.811e-06" iyz="0" izz="3.280e-06"/>
    </inertial>
    <visual><origin xyz="0 0 0.0175"/><geometry><box size="0.032 0.04 0.035"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0175"/><geometry><box size="0.032 0.04 0.035"/></geometry></collision>
    <visual><origin xyz="0.0175 0 0.0175"/><geometry><box size="0.003 0.04 0.035"/></geometry></visual>
    <collision name="pad"><origin xyz="0.0175 0 0.0175"/><geometry><box size="0.003 0.04 0.035"/></geometry></collision>
  </link>
  <joint name="finger2_distal" type="revolute">
    <parent link="finger2_middle"/>
    <child link="finger2_distal"/>
    <origin xyz="0.0000 0.0000 0.0450" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger3_knuckle">
    <inertial>
      <origin xyz="0 0 0.0200"/>
      <mass value="0.06"/>
      <inertia ixx="1.600e-05" ixy="0" ixz="0" iyy="1.312e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0200"/><geometry><box size="0.032 0.04 0.04"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0200"/><geometry><box size="0.032 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="finger3_spread" type="revolute">
    <parent link="palm"/>
    <child link="finger3_knuckle"/>
    <origin xyz="-0.0660 0.0250 0.0050" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger3_proximal">
    <inertial>
      <origin xyz="0 0 0.0250"/>
      <mass value="0.06"/>
      <inertia ixx="2.050e-05" ixy="0" ixz="0" iyy="1.762e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0250"/><geometry><box size="0.032 0.04 0.05"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0250"/><geometry><box size="0.032 0.04 0.05"/></geometry></collision>
    <visual><origin xyz="0.0175 0 0.0250"/><geometry><box size="0.003 0.04 0.05"/></geometry></visual>
    <collision name="pad"><origin xyz="0.0175 0 0.0250"/><geometry><box size="0.003 0.04 0.05"/></geometry></collision>
  </link>
  <joint name="finger3_proximal" type="revolute">
    <parent link="finger3_knuckle"/>
    <child link="finger3_proximal"/>
    <origin xyz="0.0000 0.0000 0.0400" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger3_middle">
    <inertial>
      <origin xyz="0 0 0.0225"/>
      <mass value="0.06"/>
      <inertia ixx="1.812e-05" ixy="0" ixz="0" iyy="1.524e-05" iyz="0" izz="1.312e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0225"/><geometry><box size="0.032 0.04 0.045"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0225"/><geometry><box size="0.032 0.04 0.045"/></geometry></collision>
    <visual><origin xyz="0.0175 0 0.0225"/><geometry><box size="0.003 0.04 0.045"/></geometry></visual>
    <collision name="pad"><origin xyz="0.0175 0 0.0225"/><geometry><box size="0.003 0.04 0.045"/></geometry></collision>
  </link>
  <joint name="finger3_middle" type="revolute">
    <parent link="finger3_proximal"/>
    <child link="finger3_middle"/>
    <origin xyz="0.0000 0.0000 0.0500" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
  <link name="finger3_distal">
    <inertial>
      <origin xyz="0 0 0.0175"/>
      <mass value="0.015"/>
      <inertia ixx="3.531e-06" ixy="0" ixz="0" iyy="2.811e-06" iyz="0" izz="3.280e-06"/>
    </inertial>
    <visual><origin xyz="0 0 0.0175"/><geometry><box size="0.032 0.04 0.035"/></geometry></visual>
    <collision name="bracket"><origin xyz="0 0 0.0175"/><geometry><box size="0.032 0.04 0.035"/></geometry></collision>
    <visual><origin xyz="0.0175 0 0.0175"/><geometry><box size="0.003 0.04 0.035"/></geometry></visual>
    <collision name="pad"><origin xyz="0.0175 0 0.0175"/><geometry><box size="0.003 0.04 0.035"/></geometry></collision>
  </link>
  <joint name="finger3_distal" type="revolute">
    <parent link="finger3_middle"/>
    <child link="finger3_distal"/>
    <origin xyz="0.0000 0.0000 0.0450" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="1.5" velocity="6.18"/>
  </joint>
</robot>
