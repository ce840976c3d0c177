<!--
  A rotary Delta (Clavel) robot driven by pneumatic artificial muscles: three
  axes, each a pulley pulled by an antagonistic pair of FESTO MAS-20-450N
  muscles through its own MPYE valve, as on the 1-DOF testbed (models/testbed/testbed.xml).
  The robot alone; scene.xml adds the floor, the lights, the fixed
  cameras and the work table.

  Generated from params/ideal.yaml by `python tools/delta_mjcf.py` (do not edit by
  hand: tests/test_delta.py checks that this file is what it writes).  Frame
  and conventions: pamtwin/robots/delta/kinematics.py.  Each axis's joint angle is the
  upper arm's angle below the horizontal; its `ref` is the axis's mid angle,
  where both muscles are 0.405 m long, so qpos0 is the assembled reference
  pose (the `home` keyframe).  Parallelograms: two rods per leg on universal
  joints at the elbow, tied to the free plate by `connect` equalities (six
  ball joints on the plate side), which keep the plate parallel to the base.
  Actuators of class "pam" get the pneumatic physics from pamtwin.Twin.
-->
<mujoco model="pam_delta">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler" gravity="0 0 -9.81"/>

  <asset>
    <material name="frame" rgba="0.25 0.27 0.30 1"/>
    <material name="aluminium" rgba="0.78 0.80 0.83 1" specular="0.6" shininess="0.6"/>
    <material name="pulley" rgba="0.35 0.38 0.42 1" specular="0.5"/>
    <material name="rod" rgba="0.15 0.15 0.17 1"/>
    <material name="plate" rgba="0.70 0.72 0.75 1" specular="0.5"/>
    <material name="payload" rgba="0.80 0.45 0.15 1"/>
  </asset>

  <default>
    <default class="delta">
      <!-- visual geometry only: nothing collides, the stops are the joints' ranges -->
      <geom contype="0" conaffinity="0"/>
      <site size="0.004" rgba="0.9 0.2 0.2 0.6" group="4"/>
      <default class="frame">
        <geom material="frame"/>
      </default>
      <default class="aluminium">
        <geom material="aluminium"/>
      </default>
      <default class="axis">
        <!-- mechanical stops as stiff as the testbed's -->
        <joint type="hinge" axis="0 1 0" solreflimit="0.002 1"/>
      </default>
      <default class="rod">
        <joint type="hinge" limited="false" damping="0"/>
        <geom type="capsule" size="0.005" material="rod"/>
      </default>
      <default class="pam">
        <!-- gas content is the activation (dyntype user), force is the bias (biastype user) -->
        <general dyntype="user" gaintype="fixed" gainprm="0" biastype="user" ctrlrange="0 10"/>
      </default>
      <default class="muscle">
        <tendon width="0.010" rgba="0.15 0.35 0.85 1"/>
      </default>
      <default class="forearm">
        <equality solref="0.001 1" solimp="0.999 0.999 0.001 0.5 2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.8" childclass="delta">
      <geom name="base_plate" class="frame" type="cylinder" size="0.22 0.01" pos="0 0 0.02"/>

      <body name="shoulder_1" pos="0.16 0 0" quat="1 0 0 0">
        <geom name="housing_1" class="frame" type="box" size="0.03 0.045 0.03" pos="0 0 0.05"/>
        <geom name="muscle_frame_1" class="frame" type="box" size="0.07 0.01 0.006" pos="0 0 0.3324601365"/>
        <site name="axis_1_a_anchor" pos="-0.05 -0.015 0.3264601365"/>
        <site name="axis_1_b_anchor" pos="0.05 0.015 0.3264601365"/>
        <site name="axis_1_a_side" pos="-0.04949747468 -0.015 -0.04949747468"/>
        <site name="axis_1_b_side" pos="0.04949747468 0.015 -0.04949747468"/>
        <body name="upper_arm_1" quat="0.9689124217 0 0.2474039593 0">
          <joint name="axis_1" class="axis" ref="0.5" range="-0.34 1.34" damping="0.01" frictionloss="0.009"/>
          <inertial pos="0.02509225092 0 0" mass="0.542" diaginertia="0.0002791333333 0.002242078721 0.001991212054"/>
          <geom name="pulley_1" type="cylinder" size="0.05 0.03" zaxis="0 1 0" material="pulley"/>
          <geom name="upper_arm_1" class="aluminium" type="capsule" size="0.008" fromto="0 0 0 0.2 0 0"/>
          <geom name="elbow_bar_1" class="aluminium" type="capsule" size="0.006" fromto="0.2 -0.03 0 0.2 0.03 0"/>
          <site name="axis_1_a_rim" pos="0.02397367406 -0.015 -0.04388351601"/>
          <site name="axis_1_b_rim" pos="0.02397367406 0.015 -0.04388351601"/>
          <site name="elbow_1" pos="0.2 0 0"/>
          <body name="rod_1_a" childclass="rod" pos="0.2 -0.03 0" quat="0.1244402378 -0.6960708493 -0.6960708493 0.1244402378">
            <joint name="rod_1_a_pin" axis="1 0 0"/>
            <joint name="rod_1_a_swing" axis="0 1 0"/>
            <inertial pos="0 0 0.2" mass="0.045" diaginertia="0.0006 0.0006 5.625e-07"/>
            <geom name="rod_1_a" fromto="0 0 0 0 0 0.4"/>
            <site name="rod_1_a_end" pos="0 0 0.4"/>
          </body>
          <body name="rod_1_b" childclass="rod" pos="0.2 0.03 0" quat="0.1244402378 -0.6960708493 -0.6960708493 0.1244402378">
            <joint name="rod_1_b_pin" axis="1 0 0"/>
            <joint name="rod_1_b_swing" axis="0 1 0"/>
            <inertial pos="0 0 0.2" mass="0.045" diaginertia="0.0006 0.0006 5.625e-07"/>
            <geom name="rod_1_b" fromto="0 0 0 0 0 0.4"/>
            <site name="rod_1_b_end" pos="0 0 0.4"/>
          </body>
        </body>
      </body>
      <body name="shoulder_2" pos="-0.08 0.1385640646 0" quat="0.5 0 0 0.8660254038">
        <geom name="housing_2" class="frame" type="box" size="0.03 0.045 0.03" pos="0 0 0.05"/>
        <geom name="muscle_frame_2" class="frame" type="box" size="0.07 0.01 0.006" pos="0 0 0.3324601365"/>
        <site name="axis_2_a_anchor" pos="-0.05 -0.015 0.3264601365"/>
        <site name="axis_2_b_anchor" pos="0.05 0.015 0.3264601365"/>
        <site name="axis_2_a_side" pos="-0.04949747468 -0.015 -0.04949747468"/>
        <site name="axis_2_b_side" pos="0.04949747468 0.015 -0.04949747468"/>
        <body name="upper_arm_2" quat="0.9689124217 0 0.2474039593 0">
          <joint name="axis_2" class="axis" ref="0.5" range="-0.34 1.34" damping="0.01" frictionloss="0.009"/>
          <inertial pos="0.02509225092 0 0" mass="0.542" diaginertia="0.0002791333333 0.002242078721 0.001991212054"/>
          <geom name="pulley_2" type="cylinder" size="0.05 0.03" zaxis="0 1 0" material="pulley"/>
          <geom name="upper_arm_2" class="aluminium" type="capsule" size="0.008" fromto="0 0 0 0.2 0 0"/>
          <geom name="elbow_bar_2" class="aluminium" type="capsule" size="0.006" fromto="0.2 -0.03 0 0.2 0.03 0"/>
          <site name="axis_2_a_rim" pos="0.02397367406 -0.015 -0.04388351601"/>
          <site name="axis_2_b_rim" pos="0.02397367406 0.015 -0.04388351601"/>
          <site name="elbow_2" pos="0.2 0 0"/>
          <body name="rod_2_a" childclass="rod" pos="0.2 -0.03 0" quat="0.1244402378 -0.6960708493 -0.6960708493 0.1244402378">
            <joint name="rod_2_a_pin" axis="1 0 0"/>
            <joint name="rod_2_a_swing" axis="0 1 0"/>
            <inertial pos="0 0 0.2" mass="0.045" diaginertia="0.0006 0.0006 5.625e-07"/>
            <geom name="rod_2_a" fromto="0 0 0 0 0 0.4"/>
            <site name="rod_2_a_end" pos="0 0 0.4"/>
          </body>
          <body name="rod_2_b" childclass="rod" pos="0.2 0.03 0" quat="0.1244402378 -0.6960708493 -0.6960708493 0.1244402378">
            <joint name="rod_2_b_pin" axis="1 0 0"/>
            <joint name="rod_2_b_swing" axis="0 1 0"/>
            <inertial pos="0 0 0.2" mass="0.045" diaginertia="0.0006 0.0006 5.625e-07"/>
            <geom name="rod_2_b" fromto="0 0 0 0 0 0.4"/>
            <site name="rod_2_b_end" pos="0 0 0.4"/>
          </body>
        </body>
      </body>
      <body name="shoulder_3" pos="-0.08 -0.1385640646 0" quat="0.5 0 0 -0.8660254038">
        <geom name="housing_3" class="frame" type="box" size="0.03 0.045 0.03" pos="0 0 0.05"/>
        <geom name="muscle_frame_3" class="frame" type="box" size="0.07 0.01 0.006" pos="0 0 0.3324601365"/>
        <site name="axis_3_a_anchor" pos="-0.05 -0.015 0.3264601365"/>
        <site name="axis_3_b_anchor" pos="0.05 0.015 0.3264601365"/>
        <site name="axis_3_a_side" pos="-0.04949747468 -0.015 -0.04949747468"/>
        <site name="axis_3_b_side" pos="0.04949747468 0.015 -0.04949747468"/>
        <body name="upper_arm_3" quat="0.9689124217 0 0.2474039593 0">
          <joint name="axis_3" class="axis" ref="0.5" range="-0.34 1.34" damping="0.01" frictionloss="0.009"/>
          <inertial pos="0.02509225092 0 0" mass="0.542" diaginertia="0.0002791333333 0.002242078721 0.001991212054"/>
          <geom name="pulley_3" type="cylinder" size="0.05 0.03" zaxis="0 1 0" material="pulley"/>
          <geom name="upper_arm_3" class="aluminium" type="capsule" size="0.008" fromto="0 0 0 0.2 0 0"/>
          <geom name="elbow_bar_3" class="aluminium" type="capsule" size="0.006" fromto="0.2 -0.03 0 0.2 0.03 0"/>
          <site name="axis_3_a_rim" pos="0.02397367406 -0.015 -0.04388351601"/>
          <site name="axis_3_b_rim" pos="0.02397367406 0.015 -0.04388351601"/>
          <site name="elbow_3" pos="0.2 0 0"/>
          <body name="rod_3_a" childclass="rod" pos="0.2 -0.03 0" quat="0.1244402378 -0.6960708493 -0.6960708493 0.1244402378">
            <joint name="rod_3_a_pin" axis="1 0 0"/>
            <joint name="rod_3_a_swing" axis="0 1 0"/>
            <inertial pos="0 0 0.2" mass="0.045" diaginertia="0.0006 0.0006 5.625e-07"/>
            <geom name="rod_3_a" fromto="0 0 0 0 0 0.4"/>
            <site name="rod_3_a_end" pos="0 0 0.4"/>
          </body>
          <body name="rod_3_b" childclass="rod" pos="0.2 0.03 0" quat="0.1244402378 -0.6960708493 -0.6960708493 0.1244402378">
            <joint name="rod_3_b_pin" axis="1 0 0"/>
            <joint name="rod_3_b_swing" axis="0 1 0"/>
            <inertial pos="0 0 0.2" mass="0.045" diaginertia="0.0006 0.0006 5.625e-07"/>
            <geom name="rod_3_b" fromto="0 0 0 0 0 0.4"/>
            <site name="rod_3_b_end" pos="0 0 0.4"/>
          </body>
        </body>
      </body>
    </body>

    <body name="plate" pos="-2.30133131e-17 -9.300719759e-17 0.441269324" childclass="delta">
      <freejoint name="plate"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="4.84e-05 4.84e-05 9.68e-05"/>
      <geom name="plate" type="cylinder" size="0.044 0.006" material="plate"/>
      <geom name="suction_cup" class="frame" type="cylinder" size="0.008 0.015" pos="0 0 -0.021"/>
      <site name="plate_center" pos="0 0 0"/>
      <site name="plate_1_a" pos="0.034 -0.03 0"/>
      <site name="plate_1_b" pos="0.034 0.03 0"/>
      <site name="plate_2_a" pos="0.008980762114 0.04444486373 0"/>
      <site name="plate_2_b" pos="-0.04298076211 0.01444486373 0"/>
      <site name="plate_3_a" pos="-0.04298076211 -0.01444486373 0"/>
      <site name="plate_3_b" pos="0.008980762114 -0.04444486373 0"/>
      <camera name="track" mode="track" pos="0 -0.9 0.15" xyaxes="1 0 0 0 0 1" fovy="45"/>
      <body name="payload" pos="0 0 -0.056">
        <!-- no payload by default; the Delta twin sets the mass (and hides the box when it is 0) -->
        <inertial pos="0 0 0" mass="0.000001" diaginertia="1e-10 1e-10 1e-10"/>
        <geom name="payload" type="box" size="0.02 0.02 0.02" material="payload"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="rod_1_a" class="forearm" body1="rod_1_a" body2="plate" anchor="0 0 0.4"/>
    <connect name="rod_1_b" class="forearm" body1="rod_1_b" body2="plate" anchor="0 0 0.4"/>
    <connect name="rod_2_a" class="forearm" body1="rod_2_a" body2="plate" anchor="0 0 0.4"/>
    <connect name="rod_2_b" class="forearm" body1="rod_2_b" body2="plate" anchor="0 0 0.4"/>
    <connect name="rod_3_a" class="forearm" body1="rod_3_a" body2="plate" anchor="0 0 0.4"/>
    <connect name="rod_3_b" class="forearm" body1="rod_3_b" body2="plate" anchor="0 0 0.4"/>
  </equality>

  <tendon>
    <spatial name="axis_1_a" class="muscle">
      <site site="axis_1_a_anchor"/>
      <geom geom="pulley_1" sidesite="axis_1_a_side"/>
      <site site="axis_1_a_rim"/>
    </spatial>
    <spatial name="axis_1_b" class="muscle">
      <site site="axis_1_b_anchor"/>
      <geom geom="pulley_1" sidesite="axis_1_b_side"/>
      <site site="axis_1_b_rim"/>
    </spatial>
    <spatial name="axis_2_a" class="muscle">
      <site site="axis_2_a_anchor"/>
      <geom geom="pulley_2" sidesite="axis_2_a_side"/>
      <site site="axis_2_a_rim"/>
    </spatial>
    <spatial name="axis_2_b" class="muscle">
      <site site="axis_2_b_anchor"/>
      <geom geom="pulley_2" sidesite="axis_2_b_side"/>
      <site site="axis_2_b_rim"/>
    </spatial>
    <spatial name="axis_3_a" class="muscle">
      <site site="axis_3_a_anchor"/>
      <geom geom="pulley_3" sidesite="axis_3_a_side"/>
      <site site="axis_3_a_rim"/>
    </spatial>
    <spatial name="axis_3_b" class="muscle">
      <site site="axis_3_b_anchor"/>
      <geom geom="pulley_3" sidesite="axis_3_b_side"/>
      <site site="axis_3_b_rim"/>
    </spatial>
  </tendon>

  <actuator>
    <general name="axis_1_a" class="pam" tendon="axis_1_a"/>
    <general name="axis_1_b" class="pam" tendon="axis_1_b"/>
    <general name="axis_2_a" class="pam" tendon="axis_2_a"/>
    <general name="axis_2_b" class="pam" tendon="axis_2_b"/>
    <general name="axis_3_a" class="pam" tendon="axis_3_a"/>
    <general name="axis_3_b" class="pam" tendon="axis_3_b"/>
  </actuator>

  <sensor>
    <jointpos name="axis_1_angle" joint="axis_1"/>
    <jointvel name="axis_1_velocity" joint="axis_1"/>
    <actuatorpos name="axis_1_a_length" actuator="axis_1_a"/>
    <actuatorfrc name="axis_1_a_force" actuator="axis_1_a"/>
    <user name="axis_1_a_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="axis_1_a"/>
    <actuatorpos name="axis_1_b_length" actuator="axis_1_b"/>
    <actuatorfrc name="axis_1_b_force" actuator="axis_1_b"/>
    <user name="axis_1_b_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="axis_1_b"/>
    <jointpos name="axis_2_angle" joint="axis_2"/>
    <jointvel name="axis_2_velocity" joint="axis_2"/>
    <actuatorpos name="axis_2_a_length" actuator="axis_2_a"/>
    <actuatorfrc name="axis_2_a_force" actuator="axis_2_a"/>
    <user name="axis_2_a_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="axis_2_a"/>
    <actuatorpos name="axis_2_b_length" actuator="axis_2_b"/>
    <actuatorfrc name="axis_2_b_force" actuator="axis_2_b"/>
    <user name="axis_2_b_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="axis_2_b"/>
    <jointpos name="axis_3_angle" joint="axis_3"/>
    <jointvel name="axis_3_velocity" joint="axis_3"/>
    <actuatorpos name="axis_3_a_length" actuator="axis_3_a"/>
    <actuatorfrc name="axis_3_a_force" actuator="axis_3_a"/>
    <user name="axis_3_a_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="axis_3_a"/>
    <actuatorpos name="axis_3_b_length" actuator="axis_3_b"/>
    <actuatorfrc name="axis_3_b_force" actuator="axis_3_b"/>
    <user name="axis_3_b_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="axis_3_b"/>
    <framepos name="plate_pos" objtype="site" objname="plate_center"/>
    <framequat name="plate_quat" objtype="site" objname="plate_center"/>
  </sensor>

  <keyframe>
    <!-- every axis at its mid angle, valves closed; the Delta twin sets the pressures -->
    <key name="home" qpos="0.5 0 0 0 0 0.5 0 0 0 0 0.5 0 0 0 0 -2.30133131e-17 -9.300719759e-17 0.441269324 1 0 0 0" ctrl="5 5 5 5 5 5"/>
  </keyframe>
</mujoco>
