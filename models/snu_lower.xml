<!-- A muscle-actuated lower body written for shac (not derived from the SNU/MASS files):
     seven boxes, pelvis (free), thighs (ball hips), shanks (revolute knees about +x, flexion
     positive), feet (ball ankles). MASS conventions: y-up, facing +z, the character's left along
     +x; frames are skeleton-space poses at rest. 37.4 kg in total; feet touch y = 0. -->
<Skeleton name="ShacLowerBody">
    <Node name="Pelvis" parent="None">
        <Body type="Box" mass="12.0" size="0.2600 0.1400 0.1600">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="0.0000 0.9800 0.0000"/>
        </Body>
        <Joint type="Free">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="0.0000 0.9800 0.0000"/>
        </Joint>
    </Node>
    <Node name="ThighR" parent="Pelvis">
        <Body type="Box" mass="8.0" size="0.1200 0.4100 0.1200">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="-0.0900 0.7250 0.0000"/>
        </Body>
        <Joint type="Ball">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="-0.0900 0.9300 0.0000"/>
        </Joint>
    </Node>
    <Node name="ShankR" parent="ThighR">
        <Body type="Box" mass="3.5" size="0.1000 0.4300 0.1000">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="-0.0900 0.3050 0.0000"/>
        </Body>
        <Joint type="Revolute" axis="1.0 0.0 0.0" lower="0.0" upper="2.3">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="-0.0900 0.5200 0.0000"/>
        </Joint>
    </Node>
    <Node name="FootR" parent="ShankR">
        <Body type="Box" mass="1.2" size="0.0900 0.0800 0.2400">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="-0.0900 0.0400 0.0500"/>
        </Body>
        <Joint type="Ball">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="-0.0900 0.0900 0.0000"/>
        </Joint>
    </Node>
    <Node name="ThighL" parent="Pelvis">
        <Body type="Box" mass="8.0" size="0.1200 0.4100 0.1200">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="0.0900 0.7250 0.0000"/>
        </Body>
        <Joint type="Ball">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="0.0900 0.9300 0.0000"/>
        </Joint>
    </Node>
    <Node name="ShankL" parent="ThighL">
        <Body type="Box" mass="3.5" size="0.1000 0.4300 0.1000">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="0.0900 0.3050 0.0000"/>
        </Body>
        <Joint type="Revolute" axis="1.0 0.0 0.0" lower="0.0" upper="2.3">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="0.0900 0.5200 0.0000"/>
        </Joint>
    </Node>
    <Node name="FootL" parent="ShankL">
        <Body type="Box" mass="1.2" size="0.0900 0.0800 0.2400">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="0.0900 0.0400 0.0500"/>
        </Body>
        <Joint type="Ball">
            <Transformation linear="1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0" translation="0.0900 0.0900 0.0000"/>
        </Joint>
    </Node>
</Skeleton>
