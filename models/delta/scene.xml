<!--
  The PAM Delta in its cell: delta.xml (the robot) over a floor with a work
  table at the pick and place height, sky, lights and the fixed cameras
  `front`, `side` and `top` (the robot brings `track`, following the plate).
  pamtwin.robots.delta.DeltaTwin loads this file; `python -m mujoco.viewer
  --mjcf models/delta/scene.xml` opens it as it is (the muscles slack).
-->
<mujoco model="pam_delta scene">
  <include file="delta.xml"/>

  <visual>
    <global offwidth="1920" offheight="1080" azimuth="90" elevation="-15"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.42 0.52 0.66" rgb2="0.06 0.07 0.10" width="512" height="3072"/>
    <texture name="grid" type="2d" builtin="checker" rgb1=".82 .84 .86" rgb2=".74 .76 .78" width="512" height="512"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="table" rgba="0.55 0.50 0.42 1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.8 -1.4 2.0" dir="-0.3 0.7 -0.7" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <light name="fill" pos="-0.9 -0.9 1.4" dir="0.5 0.5 -0.5" diffuse="0.3 0.3 0.3" castshadow="false"/>
    <geom name="floor" type="plane" size="1.5 1.5 0.05" material="floor" contype="0" conaffinity="0"/>
    <!-- the table top lies just below the pick/place level of the Adept cycle (plate at z = 0.44 m, cup 0.08 m under it) -->
    <geom name="table" type="box" size="0.3 0.12 0.01" pos="0 0 0.35" material="table" contype="0" conaffinity="0"/>
    <camera name="front" pos="0 -1.6 0.75" xyaxes="1 0 0 0 0.12 1" fovy="40"/>
    <camera name="side" pos="1.3 -1.0 1.05" xyaxes="0.61 0.79 0 -0.25 0.19 0.95" fovy="45"/>
    <camera name="top" pos="0 0 2.2" xyaxes="1 0 0 0 1 0" fovy="35"/>
  </worldbody>
</mujoco>
