<!-- Ant, z-up, for shac (spec/shac-reference.md §2.2). The gym/DiffRL ant's geometry: a free
     torso (sphere r 0.25 and four auxiliary capsules r 0.08) and four legs of a hip hinge about
     z and an ankle hinge, all capsules r 0.08, at density 1000 (182.2 kg; the gym file's
     density 5 is what DiffRL ignores). Passive parameters are the task's (spec §2.0): damping 1
     and armature 0.05 on the leg joints, none on the free root. Gear 200 is the task's action
     strength; motors are in joint order, which is the action order. -->
<mujoco model="ant">
  <compiler angle="degree"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" damping="1" armature="0.05"/>
    <geom type="capsule" size="0.08" density="1000"/>
    <motor gear="200"/>
  </default>
  <worldbody>
    <body name="torso" pos="0 0 0.75">
      <freejoint name="root"/>
      <geom name="torso_geom" type="sphere" size="0.25"/>
      <geom name="aux_1_geom" fromto="0 0 0 0.2 0.2 0"/>
      <geom name="aux_2_geom" fromto="0 0 0 -0.2 0.2 0"/>
      <geom name="aux_3_geom" fromto="0 0 0 -0.2 -0.2 0"/>
      <geom name="aux_4_geom" fromto="0 0 0 0.2 -0.2 0"/>
      <body name="front_left_leg" pos="0.2 0.2 0">
        <joint name="hip_1" axis="0 0 1" range="-40 40"/>
        <geom name="left_leg_geom" fromto="0 0 0 0.2 0.2 0"/>
        <body name="front_left_foot" pos="0.2 0.2 0">
          <joint name="ankle_1" axis="-1 1 0" range="30 100"/>
          <geom name="left_ankle_geom" fromto="0 0 0 0.4 0.4 0"/>
        </body>
      </body>
      <body name="front_right_leg" pos="-0.2 0.2 0">
        <joint name="hip_2" axis="0 0 1" range="-40 40"/>
        <geom name="right_leg_geom" fromto="0 0 0 -0.2 0.2 0"/>
        <body name="front_right_foot" pos="-0.2 0.2 0">
          <joint name="ankle_2" axis="1 1 0" range="-100 -30"/>
          <geom name="right_ankle_geom" fromto="0 0 0 -0.4 0.4 0"/>
        </body>
      </body>
      <body name="left_back_leg" pos="-0.2 -0.2 0">
        <joint name="hip_3" axis="0 0 1" range="-40 40"/>
        <geom name="back_leg_geom" fromto="0 0 0 -0.2 -0.2 0"/>
        <body name="left_back_foot" pos="-0.2 -0.2 0">
          <joint name="ankle_3" axis="-1 1 0" range="-100 -30"/>
          <geom name="third_ankle_geom" fromto="0 0 0 -0.4 -0.4 0"/>
        </body>
      </body>
      <body name="right_back_leg" pos="0.2 -0.2 0">
        <joint name="hip_4" axis="0 0 1" range="-40 40"/>
        <geom name="rightback_leg_geom" fromto="0 0 0 0.2 -0.2 0"/>
        <body name="right_back_foot" pos="0.2 -0.2 0">
          <joint name="ankle_4" axis="1 1 0" range="30 100"/>
          <geom name="fourth_ankle_geom" fromto="0 0 0 0.4 -0.4 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="hip_1" joint="hip_1"/>
    <motor name="ankle_1" joint="ankle_1"/>
    <motor name="hip_2" joint="hip_2"/>
    <motor name="ankle_2" joint="ankle_2"/>
    <motor name="hip_3" joint="hip_3"/>
    <motor name="ankle_3" joint="ankle_3"/>
    <motor name="hip_4" joint="hip_4"/>
    <motor name="ankle_4" joint="ankle_4"/>
  </actuator>
</mujoco>
