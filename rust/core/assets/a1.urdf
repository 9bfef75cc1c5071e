<?xml version='1.0' encoding='utf-8'?>
<robot name="a1">
  <!-- Unitree A1, fixed-joint links folded into their parents (tools/fold_urdf.py) -->
  <link name="trunk">
    <inertial>
      <origin xyz="0.0127282993212 0.00218553627493 0.000514890750955" rpy="0 0 0" />
      <mass value="4.714" />
      <inertia ixx="0.0169399350428" ixy="8.38741759377e-05" ixz="0.000597672444926" iyy="0.0566791903091" iyz="2.51328744488e-05" izz="0.0648137678216" />
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.267 0.194 0.114" />
      </geometry>
    </collision>
  </link>
  <link name="FR_hip">
    <inertial>
      <origin xyz="-0.00330624964132 -0.000750301291248 3.09555236729e-05" rpy="0 0 0" />
      <mass value="0.697" />
      <inertia ixx="0.000575695267996" ixy="9.67470675242e-06" ixz="-3.41897506261e-07" iyy="0.000907500947952" iyz="4.6351225934e-07" izz="0.000659389214029" />
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.57079632679 0 0" />
      <geometry>
        <cylinder length="0.04" radius="0.046" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.081 0" rpy="1.57079632679 0 0" />
      <geometry>
        <cylinder length="0.032" radius="0.041" />
      </geometry>
    </collision>
  </link>
  <link name="FR_upper">
    <inertial>
      <origin xyz="-0.003237 0.022327 -0.027326" rpy="0 0 0" />
      <mass value="1.013" />
      <inertia ixx="0.005529065" ixy="-4.825e-06" ixz="0.000343869" iyy="0.005139339" iyz="-2.2448e-05" izz="0.001367788" />
    </inertial>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 1.57079632679 0" />
      <geometry>
        <box size="0.2 0.0245 0.034" />
      </geometry>
    </collision>
  </link>
  <link name="FR_lower">
    <inertial>
      <origin xyz="0.00472659292035 0 -0.131975256637" rpy="0 0 0" />
      <mass value="0.226" />
      <inertia ixx="0.00338556645194" ixy="0" ixz="-0.000167427353412" iyy="0.00340344138947" iyz="0" izz="4.38509375265e-05" />
    </inertial>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 1.57079632679 0" />
      <geometry>
        <box size="0.2 0.016 0.016" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.2" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.02" />
      </geometry>
    </collision>
  </link>
  <link name="FL_hip">
    <inertial>
      <origin xyz="-0.00330624964132 0.000750301291248 3.09555236729e-05" rpy="0 0 0" />
      <mass value="0.697" />
      <inertia ixx="0.000575695267996" ixy="-9.67470675242e-06" ixz="-3.41897506261e-07" iyy="0.000907500947952" iyz="-4.6351225934e-07" izz="0.000659389214029" />
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.57079632679 0 0" />
      <geometry>
        <cylinder length="0.04" radius="0.046" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.081 0" rpy="1.57079632679 0 0" />
      <geometry>
        <cylinder length="0.032" radius="0.041" />
      </geometry>
    </collision>
  </link>
  <link name="FL_upper">
    <inertial>
      <origin xyz="-0.003237 -0.022327 -0.027326" rpy="0 0 0" />
      <mass value="1.013" />
      <inertia ixx="0.005529065" ixy="4.825e-06" ixz="0.000343869" iyy="0.005139339" iyz="2.2448e-05" izz="0.001367788" />
    </inertial>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 1.57079632679 0" />
      <geometry>
        <box size="0.2 0.0245 0.034" />
      </geometry>
    </collision>
  </link>
  <link name="FL_lower">
    <inertial>
      <origin xyz="0.00472659292035 0 -0.131975256637" rpy="0 0 0" />
      <mass value="0.226" />
      <inertia ixx="0.00338556645194" ixy="0" ixz="-0.000167427353412" iyy="0.00340344138947" iyz="0" izz="4.38509375265e-05" />
    </inertial>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 1.57079632679 0" />
      <geometry>
        <box size="0.2 0.016 0.016" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.2" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.02" />
      </geometry>
    </collision>
  </link>
  <link name="RR_hip">
    <inertial>
      <origin xyz="0.00330624964132 -0.000750301291248 3.09555236729e-05" rpy="0 0 0" />
      <mass value="0.697" />
      <inertia ixx="0.000575695267996" ixy="-9.67470675242e-06" ixz="3.41897506261e-07" iyy="0.000907500947952" iyz="4.6351225934e-07" izz="0.000659389214029" />
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.57079632679 0 0" />
      <geometry>
        <cylinder length="0.04" radius="0.046" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.081 0" rpy="1.57079632679 0 0" />
      <geometry>
        <cylinder length="0.032" radius="0.041" />
      </geometry>
    </collision>
  </link>
  <link name="RR_upper">
    <inertial>
      <origin xyz="-0.003237 0.022327 -0.027326" rpy="0 0 0" />
      <mass value="1.013" />
      <inertia ixx="0.005529065" ixy="-4.825e-06" ixz="0.000343869" iyy="0.005139339" iyz="-2.2448e-05" izz="0.001367788" />
    </inertial>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 1.57079632679 0" />
      <geometry>
        <box size="0.2 0.0245 0.034" />
      </geometry>
    </collision>
  </link>
  <link name="RR_lower">
    <inertial>
      <origin xyz="0.00472659292035 0 -0.131975256637" rpy="0 0 0" />
      <mass value="0.226" />
      <inertia ixx="0.00338556645194" ixy="0" ixz="-0.000167427353412" iyy="0.00340344138947" iyz="0" izz="4.38509375265e-05" />
    </inertial>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 1.57079632679 0" />
      <geometry>
        <box size="0.2 0.016 0.016" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.2" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.02" />
      </geometry>
    </collision>
  </link>
  <link name="RL_hip">
    <inertial>
      <origin xyz="0.00330624964132 0.000750301291248 3.09555236729e-05" rpy="0 0 0" />
      <mass value="0.697" />
      <inertia ixx="0.000575695267996" ixy="9.67470675242e-06" ixz="3.41897506261e-07" iyy="0.000907500947952" iyz="-4.6351225934e-07" izz="0.000659389214029" />
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.57079632679 0 0" />
      <geometry>
        <cylinder length="0.04" radius="0.046" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.081 0" rpy="1.57079632679 0 0" />
      <geometry>
        <cylinder length="0.032" radius="0.041" />
      </geometry>
    </collision>
  </link>
  <link name="RL_upper">
    <inertial>
      <origin xyz="-0.003237 -0.022327 -0.027326" rpy="0 0 0" />
      <mass value="1.013" />
      <inertia ixx="0.005529065" ixy="4.825e-06" ixz="0.000343869" iyy="0.005139339" iyz="2.2448e-05" izz="0.001367788" />
    </inertial>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 1.57079632679 0" />
      <geometry>
        <box size="0.2 0.0245 0.034" />
      </geometry>
    </collision>
  </link>
  <link name="RL_lower">
    <inertial>
      <origin xyz="0.00472659292035 0 -0.131975256637" rpy="0 0 0" />
      <mass value="0.226" />
      <inertia ixx="0.00338556645194" ixy="0" ixz="-0.000167427353412" iyy="0.00340344138947" iyz="0" izz="4.38509375265e-05" />
    </inertial>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 1.57079632679 0" />
      <geometry>
        <box size="0.2 0.016 0.016" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.2" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.02" />
      </geometry>
    </collision>
  </link>
  <joint name="FR_hip_joint" type="revolute">
    <origin xyz="0.183 -0.047 0" rpy="0 0 0" />
    <parent link="trunk" />
    <child link="FR_hip" />
    <axis xyz="1 0 0" />
    <limit effort="20" lower="-0.802851455917" upper="0.802851455917" velocity="52.4" />
  </joint>
  <joint name="FR_upper_joint" type="revolute">
    <origin xyz="0 -0.08505 0" rpy="0 0 0" />
    <parent link="FR_hip" />
    <child link="FR_upper" />
    <axis xyz="0 1 0" />
    <limit effort="55" lower="-1.0471975512" upper="4.18879020479" velocity="28.6" />
  </joint>
  <joint name="FR_lower_joint" type="revolute">
    <origin xyz="0 0 -0.2" rpy="0 0 0" />
    <parent link="FR_upper" />
    <child link="FR_lower" />
    <axis xyz="0 1 0" />
    <limit effort="55" lower="-2.69653369433" upper="-0.916297857297" velocity="28.6" />
  </joint>
  <joint name="FL_hip_joint" type="revolute">
    <origin xyz="0.183 0.047 0" rpy="0 0 0" />
    <parent link="trunk" />
    <child link="FL_hip" />
    <axis xyz="1 0 0" />
    <limit effort="20" lower="-0.802851455917" upper="0.802851455917" velocity="52.4" />
  </joint>
  <joint name="FL_upper_joint" type="revolute">
    <origin xyz="0 0.08505 0" rpy="0 0 0" />
    <parent link="FL_hip" />
    <child link="FL_upper" />
    <axis xyz="0 1 0" />
    <limit effort="55" lower="-1.0471975512" upper="4.18879020479" velocity="28.6" />
  </joint>
  <joint name="FL_lower_joint" type="revolute">
    <origin xyz="0 0 -0.2" rpy="0 0 0" />
    <parent link="FL_upper" />
    <child link="FL_lower" />
    <axis xyz="0 1 0" />
    <limit effort="55" lower="-2.69653369433" upper="-0.916297857297" velocity="28.6" />
  </joint>
  <joint name="RR_hip_joint" type="revolute">
    <origin xyz="-0.183 -0.047 0" rpy="0 0 0" />
    <parent link="trunk" />
    <child link="RR_hip" />
    <axis xyz="1 0 0" />
    <limit effort="20" lower="-0.802851455917" upper="0.802851455917" velocity="52.4" />
  </joint>
  <joint name="RR_upper_joint" type="revolute">
    <origin xyz="0 -0.08505 0" rpy="0 0 0" />
    <parent link="RR_hip" />
    <child link="RR_upper" />
    <axis xyz="0 1 0" />
    <limit effort="55" lower="-1.0471975512" upper="4.18879020479" velocity="28.6" />
  </joint>
  <joint name="RR_lower_joint" type="revolute">
    <origin xyz="0 0 -0.2" rpy="0 0 0" />
    <parent link="RR_upper" />
    <child link="RR_lower" />
    <axis xyz="0 1 0" />
    <limit effort="55" lower="-2.69653369433" upper="-0.916297857297" velocity="28.6" />
  </joint>
  <joint name="RL_hip_joint" type="revolute">
    <origin xyz="-0.183 0.047 0" rpy="0 0 0" />
    <parent link="trunk" />
    <child link="RL_hip" />
    <axis xyz="1 0 0" />
    <limit effort="20" lower="-0.802851455917" upper="0.802851455917" velocity="52.4" />
  </joint>
  <joint name="RL_upper_joint" type="revolute">
    <origin xyz="0 0.08505 0" rpy="0 0 0" />
    <parent link="RL_hip" />
    <child link="RL_upper" />
    <axis xyz="0 1 0" />
    <limit effort="55" lower="-1.0471975512" upper="4.18879020479" velocity="28.6" />
  </joint>
  <joint name="RL_lower_joint" type="revolute">
    <origin xyz="0 0 -0.2" rpy="0 0 0" />
    <parent link="RL_upper" />
    <child link="RL_lower" />
    <axis xyz="0 1 0" />
    <limit effort="55" lower="-2.69653369433" upper="-0.916297857297" velocity="28.6" />
  </joint>
</robot>