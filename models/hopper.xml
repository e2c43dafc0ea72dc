<!-- Hopper, z-up, for shac (spec/shac-reference.md §2.3). The gym/DiffRL hopper's geometry:
     four capsules at density 1000 (15.82 kg), a planar root of two slides and a hinge, and
     three hinges about -y. Passive parameters are the DiffRL task's (spec §2.0): damping 2 on
     the leg joints, armature 1 on every dof, the root included; no stiffness. Gear 200 is the
     task's action strength. q = 0 puts the torso 1.25 m up. -->
<mujoco model="hopper">
  <compiler angle="radian"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <joint armature="1" damping="2"/>
    <geom density="1000"/>
  </default>
  <worldbody>
    <body name="torso" pos="0 0 1.25">
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 -1.25" damping="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" damping="0"/>
      <joint name="rooty" type="hinge" axis="0 1 0" damping="0"/>
      <geom name="torso_geom" type="capsule" size="0.05 0.2"/>
      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" axis="0 -1 0" range="-2.61799 0"/>
        <geom name="thigh_geom" type="capsule" size="0.05 0.225" pos="0 0 -0.225"/>
        <body name="leg" pos="0 0 -0.7">
          <joint name="leg_joint" pos="0 0 0.25" axis="0 -1 0" range="-2.61799 0"/>
          <geom name="leg_geom" type="capsule" size="0.04 0.25"/>
          <body name="foot" pos="0 0 -0.25">
            <joint name="foot_joint" axis="0 -1 0" range="-0.785398 0.785398"/>
            <!-- Lying along x: the capsule's z axis turned -90 degrees about y. -->
            <geom name="foot_geom" type="capsule" size="0.06 0.195" pos="0.06 0 0" axisangle="0 1 0 -1.5707963267948966"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="thigh" joint="thigh_joint" gear="200"/>
    <motor name="leg" joint="leg_joint" gear="200"/>
    <motor name="foot" joint="foot_joint" gear="200"/>
  </actuator>
</mujoco>
