<!-- Cart-pole, z-up, for shac (spec/shac-reference.md §2.1). A static slide bar 2.5 m up; a
     cart box 0.5 x 0.5 x 0.2 m (50 kg) on a slide along x limited to +-4 m; a pole box
     0.05 x 0.05 x 1.0 m (2.5 kg) centred 0.5 m along it, on an unlimited hinge about y, pointing
     up at q = 0. Density 1000; armature 0.01 on both dofs (the reference builder's default); no
     damping. Gear 1000 is the task's action strength. -->
<mujoco model="cartpole">
  <compiler angle="radian"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <joint armature="0.01"/>
    <geom type="box" density="1000"/>
  </default>
  <worldbody>
    <body name="slider" pos="0 0 2.5">
      <body name="cart">
        <joint name="cart" type="slide" axis="1 0 0" range="-4 4"/>
        <geom name="cart" size="0.25 0.25 0.1"/>
        <body name="pole">
          <joint name="pole" type="hinge" axis="0 1 0" limited="false"/>
          <geom name="pole" size="0.025 0.025 0.5" pos="0 0 0.5"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="cart" joint="cart" gear="1000"/>
  </actuator>
</mujoco>
