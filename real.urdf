<?xml version='1.0' encoding='ASCII'?>
<robot name="ur5">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00443333156" ixy="0.0" ixz="0.0" iyy="0.00443333156" iyz="0.0" izz="0.0072"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/visual/base.dae"/>
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/collision/base.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="4.169821084092632"/>
      <inertia ixx="0.009473068757433475" ixy="0.0" ixz="0.0" iyy="0.009473068757433475" iyz="0.0" izz="0.006144695705943238"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/visual/shoulder.dae"/>
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/collision/shoulder.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0.0 0.0 0.328425903707552" rpy="0.0 -0.0 0.0"/>
      <mass value="6.787624243990809"/>
      <inertia ixx="0.2118163244794296" ixy="0.0" ixz="0.0" iyy="0.2118163244794296" iyz="0.0" izz="0.014103681994009593"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/visual/upperarm.dae"/>
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/collision/upperarm.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="forearm_link">
    <inertial>
      <origin xyz="0.0 0.0 0.2750684625042537" rpy="0.0 -0.0 0.0"/>
      <mass value="2.688106683562648"/>
      <inertia ixx="0.05238313374601904" ixy="0.0" ixz="0.0" iyy="0.05238313374601904" iyz="0.0" izz="0.004338482137670507"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/visual/forearm.dae"/>
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/collision/forearm.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="1.42984499891981"/>
      <inertia ixx="0.11030087815600266" ixy="0.0" ixz="0.0" iyy="0.11030087815600266" iyz="0.0" izz="0.21769918870312996"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/visual/wrist1.dae"/>
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/collision/wrist1.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="1.0455744277360055"/>
      <inertia ixx="0.07942588508208426" ixy="0.0" ixz="0.0" iyy="0.07942588508208426" iyz="0.0" izz="0.15676167799808932"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/visual/wrist2.dae"/>
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/collision/wrist2.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.15694930907751986"/>
      <inertia ixx="0.01717253188073075" ixy="0.0" ixz="0.0" iyy="0.01717253188073075" iyz="0.0" izz="0.03389316858504131"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/visual/wrist3.dae"/>
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="/work/main/.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur5/collision/wrist3.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="ee_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
    <collision>
      <geometry>
        <box size="0.01 0.01 0.01"/>
      </geometry>
      <origin xyz="-0.01 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="base">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <link name="tool0">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <link name="world"/>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0.0 0.0 0.089159" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="150.0" velocity="3.15" lower="-6.28318530718" upper="6.28318530718"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0.0 0.13585 0.0" rpy="0.0 1.57079632679 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="150.0" velocity="3.15" lower="-6.28318530718" upper="6.28318530718"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0.0 -0.1197 0.425" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="150.0" velocity="3.15" lower="-3.14159265359" upper="3.14159265359"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0.0 0.0 0.39225" rpy="0.0 1.57079632679 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="28.0" velocity="3.2" lower="-6.28318530718" upper="6.28318530718"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0.0 0.093 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="28.0" velocity="3.2" lower="-6.28318530718" upper="6.28318530718"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0.0 0.0 0.09465" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="28.0" velocity="3.2" lower="-6.28318530718" upper="6.28318530718"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="ee_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="ee_link"/>
    <origin xyz="0.0 0.0823 0.0" rpy="0.0 -0.0 1.57079632679"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="base_link-base_fixed_joint" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 3.1415926535895866"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0823 0.0" rpy="-1.57079632679 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
</robot>
