<!--
  PAM testbed of Chikh et al. (ACC 2010): a rotating arm driven through a
  pulley by two antagonistic FESTO MAS-20-450N muscles.  The robot alone;
  scene.xml adds the floor, sky, lights and the lab cameras.

  Frame: the hinge axis is -y, so a positive angle lifts the arm tip (+x at 0).
  Muscle 1 hangs on the -x side and shortens as the angle grows; muscle 2 hangs
  on the +x side.  Each muscle plus its cable is one spatial tendon from an
  anchor on the base, around the pulley, to a site on the pulley rim: its
  length is s0 - R*angle (muscle 1) and s0 + R*angle (muscle 2).

  The numbers here are what pamtwin.Twin writes from the defaults of
  testbed.yaml, the bench profile (tests/test_model_files.py checks that they
  agree): the arm's inertial is the aluminium link (0.756 kg) plus the
  calibrated pulley (2.106 kg, within its aluminium-to-steel range) about
  their common centre of mass; the joint's
  friction is pamtwin's LuGre law on an actuator the twin adds, so MuJoCo's
  damping and frictionloss are 0; the anchor and side sites follow from the
  pulley radius and the muscle length at angle 0.  Twin rewrites them from
  the parameter file it is given when it loads the model, so a changed
  parameter file needs no change here.  Actuators of class "pam" get the
  pneumatic physics (gas content in the actuator activation, force from the
  muscle law) from pamtwin's callbacks; without pamtwin the model loads and
  renders, and the muscles are slack.
-->
<mujoco model="pam_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler" gravity="0 0 -9.81"/>

  <asset>
    <material name="frame" rgba="0.25 0.27 0.30 1"/>
    <material name="aluminium" rgba="0.78 0.80 0.83 1" specular="0.6" shininess="0.6"/>
    <material name="pulley" rgba="0.35 0.38 0.42 1" specular="0.5"/>
    <material name="payload" rgba="0.80 0.45 0.15 1"/>
  </asset>

  <default>
    <default class="pam_arm">
      <!-- visual geometry only: nothing collides, the stops are the hinge's range -->
      <geom contype="0" conaffinity="0"/>
      <site size="0.004" rgba="0.9 0.2 0.2 0.6" group="4"/>
      <default class="frame">
        <geom material="frame"/>
      </default>
      <default class="aluminium">
        <geom material="aluminium"/>
      </default>
      <default class="hinge">
        <!-- mechanical stops: stiff (2 ms time constant at a 0.5 ms step) so the arm does not sink into them -->
        <joint type="hinge" axis="0 -1 0" solreflimit="0.002 1"/>
      </default>
      <default class="pam">
        <!-- gas content is the activation (dyntype user), force is the bias (biastype user) -->
        <general dyntype="user" gaintype="fixed" gainprm="0" biastype="user" ctrlrange="0 10"/>
      </default>
      <default class="muscle">
        <tendon width="0.010" rgba="0.15 0.35 0.85 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="pam_arm">
      <geom name="base_plate" class="frame" type="box" size="0.16 0.08 0.01" pos="0 0 0.01"/>
      <geom name="post" class="frame" type="box" size="0.02 0.02 0.25" pos="0 0.06 0.26"/>
      <geom name="anchor_bar" class="frame" type="box" size="0.1 0.03 0.008" pos="0 0 0.19"/>
      <site name="muscle_1_anchor" pos="-0.06 -0.015 0.1892478362"/>
      <site name="muscle_2_anchor" pos="0.06 0.015 0.1892478362"/>
      <site name="muscle_1_side" pos="-0.0593969696 -0.015 0.5593969696"/>
      <site name="muscle_2_side" pos="0.0593969696 0.015 0.5593969696"/>

      <body name="arm" pos="0 0 0.5">
        <joint name="hinge" class="hinge" range="-0.698 0.698" damping="0" frictionloss="0"/>
        <inertial pos="0.04622641509433962 0 0" mass="2.862" diaginertia="0.028545045283018867 0.028545045283018867 0.028545045283018867"/>
        <geom name="pulley" type="cylinder" size="0.06 0.03" zaxis="0 1 0" material="pulley"/>
        <geom name="hub" class="aluminium" type="cylinder" size="0.012 0.045" zaxis="0 1 0"/>
        <geom name="link" class="aluminium" type="box" size="0.175 0.012 0.008" pos="0.175 -0.045 0"/>
        <site name="muscle_1_rim" pos="0 -0.015 0.060006"/>
        <site name="muscle_2_rim" pos="0 0.015 0.060006"/>
        <site name="tip" pos="0.35 -0.045 0"/>
        <camera name="track" mode="track" pos="0.2 -0.9 0.1" xyaxes="1 0 0 0 0 1" fovy="45"/>
        <body name="payload" pos="0.35 -0.045 0">
          <!-- no payload by default; Twin sets the mass (and hides the sphere when it is 0) -->
          <inertial pos="0 0 0" mass="0.000001" diaginertia="1e-10 1e-10 1e-10"/>
          <geom name="payload" type="sphere" size="0.03" material="payload"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <spatial name="muscle_1" class="muscle">
      <site site="muscle_1_anchor"/>
      <geom geom="pulley" sidesite="muscle_1_side"/>
      <site site="muscle_1_rim"/>
    </spatial>
    <spatial name="muscle_2" class="muscle">
      <site site="muscle_2_anchor"/>
      <geom geom="pulley" sidesite="muscle_2_side"/>
      <site site="muscle_2_rim"/>
    </spatial>
  </tendon>

  <actuator>
    <general name="muscle_1" class="pam" tendon="muscle_1"/>
    <general name="muscle_2" class="pam" tendon="muscle_2"/>
  </actuator>

  <sensor>
    <jointpos name="angle" joint="hinge"/>
    <jointvel name="velocity" joint="hinge"/>
    <actuatorpos name="muscle_1_length" actuator="muscle_1"/>
    <actuatorpos name="muscle_2_length" actuator="muscle_2"/>
    <actuatorfrc name="muscle_1_force" actuator="muscle_1"/>
    <actuatorfrc name="muscle_2_force" actuator="muscle_2"/>
    <user name="muscle_1_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="muscle_1"/>
    <user name="muscle_2_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="muscle_2"/>
  </sensor>

  <keyframe>
    <!-- arm level, both valves at their closed (mid) voltage; Twin.reset sets the pressures -->
    <key name="home" qpos="0" ctrl="5 5"/>
  </keyframe>
</mujoco>
