<!-- Muscles of models/snu_lower.xml, written for shac: 13 units per leg (hip flexor, extensor,
     abductor, adductor; two biarticular and two knee muscles; gastrocnemius, soleus and three
     ankle muscles). Waypoints in skeleton space at rest; lengths lm, lt relative, as in MASS. -->
<Muscle>
    <Unit name="R_Iliopsoas" f0="800.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="-0.0600 0.9900 0.0600"/>
        <Waypoint body="Pelvis" p="-0.0800 0.9300 0.0700"/>
        <Waypoint body="ThighR" p="-0.0800 0.8400 0.0300"/>
        <Waypoint body="ThighR" p="-0.0850 0.8000 0.0000"/>
    </Unit>
    <Unit name="R_Gluteus_Maximus" f0="1500.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="-0.0500 1.0000 -0.0800"/>
        <Waypoint body="ThighR" p="-0.1200 0.8800 -0.0600"/>
        <Waypoint body="ThighR" p="-0.1200 0.8000 -0.0300"/>
    </Unit>
    <Unit name="R_Gluteus_Medius" f0="1000.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="-0.1300 1.0200 0.0000"/>
        <Waypoint body="ThighR" p="-0.1500 0.9000 0.0000"/>
    </Unit>
    <Unit name="R_Adductor" f0="600.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="-0.0200 0.9200 0.0400"/>
        <Waypoint body="ThighR" p="-0.0500 0.7200 0.0000"/>
        <Waypoint body="ThighR" p="-0.0600 0.6500 -0.0100"/>
    </Unit>
    <Unit name="R_Rectus_Femoris" f0="900.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="-0.0800 0.9600 0.0800"/>
        <Waypoint body="ThighR" p="-0.0900 0.8000 0.0700"/>
        <Waypoint body="ThighR" p="-0.0900 0.5600 0.0700"/>
        <Waypoint body="ShankR" p="-0.0900 0.4600 0.0600"/>
    </Unit>
    <Unit name="R_Vastus" f0="2500.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ThighR" p="-0.1100 0.7500 0.0500"/>
        <Waypoint body="ThighR" p="-0.1000 0.5600 0.0700"/>
        <Waypoint body="ShankR" p="-0.0900 0.4600 0.0600"/>
    </Unit>
    <Unit name="R_Hamstrings" f0="1200.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="-0.0700 0.9200 -0.0800"/>
        <Waypoint body="ThighR" p="-0.1000 0.7000 -0.0700"/>
        <Waypoint body="ShankR" p="-0.1100 0.4500 -0.0500"/>
    </Unit>
    <Unit name="R_Biceps_Femoris_Short" f0="500.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ThighR" p="-0.1200 0.6500 -0.0500"/>
        <Waypoint body="ShankR" p="-0.1200 0.4500 -0.0500"/>
    </Unit>
    <Unit name="R_Gastrocnemius" f0="1600.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ThighR" p="-0.1000 0.5500 -0.0500"/>
        <Waypoint body="ShankR" p="-0.1000 0.4000 -0.0700"/>
        <Waypoint body="ShankR" p="-0.0900 0.1500 -0.0500"/>
        <Waypoint body="FootR" p="-0.0900 0.0500 -0.0600"/>
    </Unit>
    <Unit name="R_Soleus" f0="2800.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ShankR" p="-0.0900 0.3500 -0.0500"/>
        <Waypoint body="ShankR" p="-0.0900 0.1500 -0.0500"/>
        <Waypoint body="FootR" p="-0.0900 0.0500 -0.0600"/>
    </Unit>
    <Unit name="R_Tibialis_Anterior" f0="900.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ShankR" p="-0.1000 0.4000 0.0400"/>
        <Waypoint body="ShankR" p="-0.0900 0.1200 0.0500"/>
        <Waypoint body="FootR" p="-0.0800 0.0500 0.1000"/>
    </Unit>
    <Unit name="R_Peroneus" f0="700.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ShankR" p="-0.1300 0.4000 0.0000"/>
        <Waypoint body="ShankR" p="-0.1300 0.1200 -0.0200"/>
        <Waypoint body="FootR" p="-0.1300 0.0300 0.0500"/>
    </Unit>
    <Unit name="R_Tibialis_Posterior" f0="700.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ShankR" p="-0.0700 0.3500 -0.0200"/>
        <Waypoint body="ShankR" p="-0.0600 0.1200 -0.0300"/>
        <Waypoint body="FootR" p="-0.0500 0.0300 0.0600"/>
    </Unit>
    <Unit name="L_Iliopsoas" f0="800.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="0.0600 0.9900 0.0600"/>
        <Waypoint body="Pelvis" p="0.0800 0.9300 0.0700"/>
        <Waypoint body="ThighL" p="0.0800 0.8400 0.0300"/>
        <Waypoint body="ThighL" p="0.0850 0.8000 0.0000"/>
    </Unit>
    <Unit name="L_Gluteus_Maximus" f0="1500.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="0.0500 1.0000 -0.0800"/>
        <Waypoint body="ThighL" p="0.1200 0.8800 -0.0600"/>
        <Waypoint body="ThighL" p="0.1200 0.8000 -0.0300"/>
    </Unit>
    <Unit name="L_Gluteus_Medius" f0="1000.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="0.1300 1.0200 0.0000"/>
        <Waypoint body="ThighL" p="0.1500 0.9000 0.0000"/>
    </Unit>
    <Unit name="L_Adductor" f0="600.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="0.0200 0.9200 0.0400"/>
        <Waypoint body="ThighL" p="0.0500 0.7200 0.0000"/>
        <Waypoint body="ThighL" p="0.0600 0.6500 -0.0100"/>
    </Unit>
    <Unit name="L_Rectus_Femoris" f0="900.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="0.0800 0.9600 0.0800"/>
        <Waypoint body="ThighL" p="0.0900 0.8000 0.0700"/>
        <Waypoint body="ThighL" p="0.0900 0.5600 0.0700"/>
        <Waypoint body="ShankL" p="0.0900 0.4600 0.0600"/>
    </Unit>
    <Unit name="L_Vastus" f0="2500.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ThighL" p="0.1100 0.7500 0.0500"/>
        <Waypoint body="ThighL" p="0.1000 0.5600 0.0700"/>
        <Waypoint body="ShankL" p="0.0900 0.4600 0.0600"/>
    </Unit>
    <Unit name="L_Hamstrings" f0="1200.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="Pelvis" p="0.0700 0.9200 -0.0800"/>
        <Waypoint body="ThighL" p="0.1000 0.7000 -0.0700"/>
        <Waypoint body="ShankL" p="0.1100 0.4500 -0.0500"/>
    </Unit>
    <Unit name="L_Biceps_Femoris_Short" f0="500.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ThighL" p="0.1200 0.6500 -0.0500"/>
        <Waypoint body="ShankL" p="0.1200 0.4500 -0.0500"/>
    </Unit>
    <Unit name="L_Gastrocnemius" f0="1600.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ThighL" p="0.1000 0.5500 -0.0500"/>
        <Waypoint body="ShankL" p="0.1000 0.4000 -0.0700"/>
        <Waypoint body="ShankL" p="0.0900 0.1500 -0.0500"/>
        <Waypoint body="FootL" p="0.0900 0.0500 -0.0600"/>
    </Unit>
    <Unit name="L_Soleus" f0="2800.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ShankL" p="0.0900 0.3500 -0.0500"/>
        <Waypoint body="ShankL" p="0.0900 0.1500 -0.0500"/>
        <Waypoint body="FootL" p="0.0900 0.0500 -0.0600"/>
    </Unit>
    <Unit name="L_Tibialis_Anterior" f0="900.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ShankL" p="0.1000 0.4000 0.0400"/>
        <Waypoint body="ShankL" p="0.0900 0.1200 0.0500"/>
        <Waypoint body="FootL" p="0.0800 0.0500 0.1000"/>
    </Unit>
    <Unit name="L_Peroneus" f0="700.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ShankL" p="0.1300 0.4000 0.0000"/>
        <Waypoint body="ShankL" p="0.1300 0.1200 -0.0200"/>
        <Waypoint body="FootL" p="0.1300 0.0300 0.0500"/>
    </Unit>
    <Unit name="L_Tibialis_Posterior" f0="700.0" lm="1.0" lt="0.2" pen_angle="0.0" lmax="-0.1">
        <Waypoint body="ShankL" p="0.0700 0.3500 -0.0200"/>
        <Waypoint body="ShankL" p="0.0600 0.1200 -0.0300"/>
        <Waypoint body="FootL" p="0.0500 0.0300 0.0600"/>
    </Unit>
</Muscle>
