<!-- Half cheetah, z-up, for shac (spec/shac-reference.md §2.4). The gym/DiffRL cheetah's
     geometry: eight capsules r 0.046 at density 1000 (21.2 kg; the gym file's settotalmass and
     foot <inertial> are what DiffRL ignores), a planar root (slide x, slide z, hinge y) and six
     hinges about y. Stiffness and damping are the file's, armature 0.1 on every dof (the task's,
     spec §2.0). The torso sits 1 m up at q = 0, as the task's root transform places it. Gear
     200 is the task's action strength. -->
<mujoco model="half_cheetah">
  <compiler angle="radian"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" axis="0 1 0" armature="0.1"/>
    <geom type="capsule" size="0.046" density="1000"/>
    <motor gear="200"/>
  </default>
  <worldbody>
    <body name="torso" pos="0 0 1">
      <joint name="ignorex" type="slide" axis="1 0 0"/>
      <joint name="ignorez" type="slide" axis="0 0 1"/>
      <joint name="ignorey" type="hinge" axis="0 1 0"/>
      <geom name="torso" fromto="-0.5 0 0 0.5 0 0"/>
      <geom name="head" pos="0.6 0 0.1" axisangle="0 1 0 0.87" size="0.046 0.15"/>
      <body name="bthigh" pos="-0.5 0 0">
        <joint name="bthigh" range="-0.52 1.05" stiffness="240" damping="6"/>
        <geom name="bthigh" pos="0.1 0 -0.13" axisangle="0 1 0 -3.8" size="0.046 0.145"/>
        <body name="bshin" pos="0.16 0 -0.25">
          <joint name="bshin" range="-0.785 0.785" stiffness="180" damping="4.5"/>
          <geom name="bshin" pos="-0.14 0 -0.07" axisangle="0 1 0 -2.03" size="0.046 0.15"/>
          <body name="bfoot" pos="-0.28 0 -0.14">
            <joint name="bfoot" range="-0.4 0.785" stiffness="120" damping="3"/>
            <geom name="bfoot" pos="0.03 0 -0.097" axisangle="0 1 0 -0.27" size="0.046 0.094"/>
          </body>
        </body>
      </body>
      <body name="fthigh" pos="0.5 0 0">
        <joint name="fthigh" range="-1.5 0.8" stiffness="180" damping="4.5"/>
        <geom name="fthigh" pos="-0.07 0 -0.12" axisangle="0 1 0 0.52" size="0.046 0.133"/>
        <body name="fshin" pos="-0.14 0 -0.24">
          <joint name="fshin" range="-1.2 1.1" stiffness="120" damping="3"/>
          <geom name="fshin" pos="0.065 0 -0.09" axisangle="0 1 0 -0.6" size="0.046 0.106"/>
          <body name="ffoot" pos="0.13 0 -0.18">
            <joint name="ffoot" range="-3.1 -0.3" stiffness="60" damping="1.5"/>
            <geom name="ffoot" pos="0.045 0 -0.07" axisangle="0 1 0 -0.6" size="0.046 0.07"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="bthigh" joint="bthigh"/>
    <motor name="bshin" joint="bshin"/>
    <motor name="bfoot" joint="bfoot"/>
    <motor name="fthigh" joint="fthigh"/>
    <motor name="fshin" joint="fshin"/>
    <motor name="ffoot" joint="ffoot"/>
  </actuator>
</mujoco>
