<!--
  A planar 2-DOF PAM arm: a shoulder and an elbow, each a pulley (R 50 mm) pulled by an
  antagonistic pair of FESTO MAS-20 muscles through its own MPYE valve, as on the
  1-DOF testbed (models/testbed/testbed.xml).  The shoulder pair hangs from the
  base; the elbow pair rides on the upper arm.  Each muscle is 0.405 m long at its
  joint's zero angle (the upper arm horizontal, the forearm in line with it):
  0.32646 m straight and a quarter turn round its pulley, so its length is
  0.405 -/+ 0.05 angle (side a shortens as the angle grows).  The robot alone;
  scene.xml adds the floor, the lights and the fixed cameras.

  Masses: aluminium (2700 kg/m^3) pulleys R 50 x 60 mm (1.2723 kg) and bars
  400 and 300 x 24 x 16 mm (0.4147, 0.3110 kg); each body's inertial is its
  pulley and its bar about their common centre of mass (tests/test_arm2.py checks it).
-->
<mujoco model="arm2">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler" gravity="0 0 -9.81"/>

  <asset>
    <material name="frame" rgba="0.25 0.27 0.30 1"/>
    <material name="aluminium" rgba="0.78 0.80 0.83 1" specular="0.6" shininess="0.6"/>
    <material name="pulley" rgba="0.35 0.38 0.42 1" specular="0.5"/>
    <material name="payload" rgba="0.80 0.45 0.15 1"/>
  </asset>

  <default>
    <default class="arm2">
      <geom contype="0" conaffinity="0"/>
      <site size="0.004" rgba="0.9 0.2 0.2 0.6" group="4"/>
      <default class="joint">
        <joint type="hinge" axis="0 -1 0" solreflimit="0.002 1" range="-0.84 0.84" damping="0.05" frictionloss="0.02"/>
      </default>
      <default class="pam">
        <general dyntype="user" gaintype="fixed" gainprm="0" biastype="user" ctrlrange="0 10"/>
      </default>
      <default class="muscle">
        <tendon width="0.010" rgba="0.15 0.35 0.85 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="arm2">
      <geom name="base_plate" material="frame" type="box" size="0.16 0.12 0.01" pos="0 0 0.01"/>
      <geom name="post" material="frame" type="box" size="0.02 0.02 0.33" pos="0 0.08 0.33"/>
      <geom name="anchor_bar" material="frame" type="box" size="0.08 0.03 0.008" pos="0 0 0.2860398163"/>
      <site name="shoulder_a_anchor" pos="-0.05 -0.015 0.2935398163"/>
      <site name="shoulder_b_anchor" pos="0.05 0.015 0.2935398163"/>
      <site name="shoulder_a_side" pos="-0.06 -0.015 0.68"/>
      <site name="shoulder_b_side" pos="0.06 0.015 0.68"/>

      <body name="upper_arm" pos="0 0 0.62">
        <joint name="shoulder" class="joint"/>
        <inertial pos="0.04916467284 0 0" mass="1.687065025" diaginertia="0.01963091666 0.01963091666 0.01963091666"/>
        <geom name="shoulder_pulley" type="cylinder" size="0.05 0.03" zaxis="0 1 0" material="pulley"/>
        <geom name="upper_bar" material="aluminium" type="box" size="0.2 0.012 0.008" pos="0.2 -0.05 0"/>
        <site name="shoulder_a_rim" pos="0 -0.015 0.050006"/>
        <site name="shoulder_b_rim" pos="0 0.015 0.050006"/>
        <site name="elbow_a_anchor" pos="0.07353981634 -0.095 0.05"/>
        <site name="elbow_b_anchor" pos="0.07353981634 -0.125 -0.05"/>
        <site name="elbow_a_side" pos="0.46 -0.095 0.06"/>
        <site name="elbow_b_side" pos="0.46 -0.125 -0.06"/>

        <body name="forearm" pos="0.4 0 0">
          <joint name="elbow" class="joint"/>
          <inertial pos="0.02946598539 0 0" mass="1.583385025" diaginertia="0.009546866267 0.009546866267 0.009546866267"/>
          <geom name="elbow_pulley" type="cylinder" size="0.05 0.03" zaxis="0 1 0" pos="0 -0.11 0" material="pulley"/>
          <geom name="forearm_bar" material="aluminium" type="box" size="0.15 0.012 0.008" pos="0.15 -0.05 0"/>
          <site name="elbow_a_rim" pos="0.050006 -0.095 0"/>
          <site name="elbow_b_rim" pos="0.050006 -0.125 0"/>
          <site name="tip" pos="0.3 -0.05 0"/>
          <body name="payload" pos="0.3 -0.05 0">
            <inertial pos="0 0 0" mass="0.000001" diaginertia="1e-10 1e-10 1e-10"/>
            <geom name="payload" type="sphere" size="0.03" material="payload"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <spatial name="shoulder_a" class="muscle">
      <site site="shoulder_a_anchor"/>
      <geom geom="shoulder_pulley" sidesite="shoulder_a_side"/>
      <site site="shoulder_a_rim"/>
    </spatial>
    <spatial name="shoulder_b" class="muscle">
      <site site="shoulder_b_anchor"/>
      <geom geom="shoulder_pulley" sidesite="shoulder_b_side"/>
      <site site="shoulder_b_rim"/>
    </spatial>
    <spatial name="elbow_a" class="muscle">
      <site site="elbow_a_anchor"/>
      <geom geom="elbow_pulley" sidesite="elbow_a_side"/>
      <site site="elbow_a_rim"/>
    </spatial>
    <spatial name="elbow_b" class="muscle">
      <site site="elbow_b_anchor"/>
      <geom geom="elbow_pulley" sidesite="elbow_b_side"/>
      <site site="elbow_b_rim"/>
    </spatial>
  </tendon>

  <actuator>
    <general name="shoulder_a" class="pam" tendon="shoulder_a"/>
    <general name="shoulder_b" class="pam" tendon="shoulder_b"/>
    <general name="elbow_a" class="pam" tendon="elbow_a"/>
    <general name="elbow_b" class="pam" tendon="elbow_b"/>
  </actuator>

  <sensor>
    <jointpos name="shoulder_angle" joint="shoulder"/>
    <jointpos name="elbow_angle" joint="elbow"/>
    <user name="shoulder_a_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="shoulder_a"/>
    <user name="shoulder_b_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="shoulder_b"/>
    <user name="elbow_a_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="elbow_a"/>
    <user name="elbow_b_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="elbow_b"/>
  </sensor>
</mujoco>
