<!-- Humanoid, z-up, for shac (spec/shac-reference.md §2.5). The gym/DiffRL humanoid's geometry
     at density 1000 (40.8 kg): a free torso, 16 capsules and 3 spheres, 21 hinges in the task's
     action order. Stiffness, damping and armature are the file's (joints that give none, the
     knees, take the class defaults 5, 0.1 and 0.007, as in MuJoCo). Gears are the task's
     torques, 0.35 x strength (spec §2.5): 70 N m for the abdomen, hip x/z and elbows, 210 for
     hip y, 140 for the knees, 35 for ankles and shoulders. Motors are in joint order. -->
<mujoco model="humanoid">
  <compiler angle="degree"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" damping="0.1" stiffness="5" armature="0.007"/>
    <geom type="capsule" density="1000"/>
    <default class="stiff"><joint damping="5" stiffness="10" armature="0.01"/></default>
    <default class="soft"><joint damping="1" stiffness="2" armature="0.006"/></default>
  </default>
  <worldbody>
    <body name="torso" pos="0 0 1.5">
      <freejoint name="root"/>
      <geom name="torso" fromto="0 -0.07 0 0 0.07 0" size="0.07"/>
      <geom name="upper_waist" fromto="-0.01 -0.06 -0.12 -0.01 0.06 -0.12" size="0.06"/>
      <geom name="head" type="sphere" size="0.09" pos="0 0 0.19"/>
      <body name="lower_waist" pos="-0.01 0 -0.26" quat="1 0 -0.002 0">
        <geom name="lower_waist" fromto="0 -0.06 0 0 0.06 0" size="0.06"/>
        <joint name="abdomen_z" class="stiff" pos="0 0 0.065" axis="0 0 1" range="-45 45" stiffness="20" armature="0.02"/>
        <joint name="abdomen_y" class="stiff" pos="0 0 0.065" axis="0 1 0" range="-75 30" stiffness="20"/>
        <body name="pelvis" pos="0 0 -0.165" quat="1 0 -0.002 0">
          <joint name="abdomen_x" class="stiff" pos="0 0 0.1" axis="1 0 0" range="-35 35"/>
          <geom name="butt" fromto="-0.02 -0.07 0 -0.02 0.07 0" size="0.09"/>
          <body name="right_thigh" pos="0 -0.1 -0.04">
            <joint name="right_hip_x" class="stiff" axis="1 0 0" range="-25 5"/>
            <joint name="right_hip_z" class="stiff" axis="0 0 1" range="-60 35"/>
            <joint name="right_hip_y" class="stiff" axis="0 1 0" range="-80 20" stiffness="20"/>
            <geom name="right_thigh" fromto="0 0 0 0 0.01 -0.34" size="0.06"/>
            <body name="right_shin" pos="0 0.01 -0.403">
              <joint name="right_knee" pos="0 0 0.02" axis="0 -1 0" range="-160 2"/>
              <geom name="right_shin" fromto="0 0 0 0 0 -0.3" size="0.049"/>
              <body name="right_foot" pos="0 0 -0.39">
                <joint name="right_ankle_y" class="soft" pos="0 0 0.08" axis="0 1 0" range="-50 50"/>
                <joint name="right_ankle_x" class="soft" pos="0 0 0.08" axis="1 0 0.5" range="-50 50"/>
                <geom name="right_right_foot" fromto="-0.07 -0.02 0 0.14 -0.04 0" size="0.027"/>
                <geom name="left_right_foot" fromto="-0.07 0 0 0.14 0.02 0" size="0.027"/>
              </body>
            </body>
          </body>
          <body name="left_thigh" pos="0 0.1 -0.04">
            <joint name="left_hip_x" class="stiff" axis="-1 0 0" range="-25 5"/>
            <joint name="left_hip_z" class="stiff" axis="0 0 -1" range="-60 35"/>
            <joint name="left_hip_y" class="stiff" axis="0 1 0" range="-80 20" stiffness="20"/>
            <geom name="left_thigh" fromto="0 0 0 0 -0.01 -0.34" size="0.06"/>
            <body name="left_shin" pos="0 -0.01 -0.403">
              <joint name="left_knee" pos="0 0 0.02" axis="0 -1 0" range="-160 2"/>
              <geom name="left_shin" fromto="0 0 0 0 0 -0.3" size="0.049"/>
              <body name="left_foot" pos="0 0 -0.39">
                <joint name="left_ankle_y" class="soft" pos="0 0 0.08" axis="0 1 0" range="-50 50"/>
                <joint name="left_ankle_x" class="soft" pos="0 0 0.08" axis="1 0 0.5" range="-50 50"/>
                <geom name="left_left_foot" fromto="-0.07 0.02 0 0.14 0.04 0" size="0.027"/>
                <geom name="right_left_foot" fromto="-0.07 0 0 0.14 -0.02 0" size="0.027"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right_upper_arm" pos="0 -0.17 0.06">
        <joint name="right_shoulder1" class="stiff" axis="2 1 1" range="-60 60"/>
        <joint name="right_shoulder2" class="stiff" axis="0 -1 1" range="-60 60"/>
        <geom name="right_upper_arm" fromto="0 0 0 0.16 -0.16 -0.16" size="0.04"/>
        <body name="right_lower_arm" pos="0.18 -0.18 -0.18">
          <joint name="right_elbow" class="soft" axis="0 -1 1" range="-90 50"/>
          <geom name="right_lower_arm" fromto="0.01 0.01 0.01 0.17 0.17 0.17" size="0.031"/>
          <geom name="right_hand" type="sphere" size="0.04" pos="0.18 0.18 0.18"/>
        </body>
      </body>
      <body name="left_upper_arm" pos="0 0.17 0.06">
        <joint name="left_shoulder1" class="stiff" axis="-2 1 -1" range="-60 60"/>
        <joint name="left_shoulder2" class="stiff" axis="0 -1 -1" range="-60 60"/>
        <geom name="left_upper_arm" fromto="0 0 0 0.16 0.16 -0.16" size="0.04"/>
        <body name="left_lower_arm" pos="0.18 0.18 -0.18">
          <joint name="left_elbow" class="soft" axis="0 -1 -1" range="-90 50"/>
          <geom name="left_lower_arm" fromto="0.01 -0.01 0.01 0.17 -0.17 0.17" size="0.031"/>
          <geom name="left_hand" type="sphere" size="0.04" pos="0.18 -0.18 0.18"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="abdomen_z" joint="abdomen_z" gear="70"/>
    <motor name="abdomen_y" joint="abdomen_y" gear="70"/>
    <motor name="abdomen_x" joint="abdomen_x" gear="70"/>
    <motor name="right_hip_x" joint="right_hip_x" gear="70"/>
    <motor name="right_hip_z" joint="right_hip_z" gear="70"/>
    <motor name="right_hip_y" joint="right_hip_y" gear="210"/>
    <motor name="right_knee" joint="right_knee" gear="140"/>
    <motor name="right_ankle_y" joint="right_ankle_y" gear="35"/>
    <motor name="right_ankle_x" joint="right_ankle_x" gear="35"/>
    <motor name="left_hip_x" joint="left_hip_x" gear="70"/>
    <motor name="left_hip_z" joint="left_hip_z" gear="70"/>
    <motor name="left_hip_y" joint="left_hip_y" gear="210"/>
    <motor name="left_knee" joint="left_knee" gear="140"/>
    <motor name="left_ankle_y" joint="left_ankle_y" gear="35"/>
    <motor name="left_ankle_x" joint="left_ankle_x" gear="35"/>
    <motor name="right_shoulder1" joint="right_shoulder1" gear="35"/>
    <motor name="right_shoulder2" joint="right_shoulder2" gear="35"/>
    <motor name="right_elbow" joint="right_elbow" gear="70"/>
    <motor name="left_shoulder1" joint="left_shoulder1" gear="35"/>
    <motor name="left_shoulder2" joint="left_shoulder2" gear="35"/>
    <motor name="left_elbow" joint="left_elbow" gear="70"/>
  </actuator>
</mujoco>
