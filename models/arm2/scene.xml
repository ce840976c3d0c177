<!--
  The 2-DOF PAM arm in its lab: arm2.xml (the robot) on a floor, with sky,
  lights and the fixed cameras `front` and `side`.  What the twin loads.
-->
<mujoco model="arm2 scene">
  <include file="arm2.xml"/>

  <visual>
    <global offwidth="1920" offheight="1080" azimuth="90" elevation="-10"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.42 0.52 0.66" rgb2="0.06 0.07 0.10" width="512" height="3072"/>
    <texture name="grid" type="2d" builtin="checker" rgb1=".82 .84 .86" rgb2=".74 .76 .78" width="512" height="512"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.6 -1.2 1.6" dir="-0.3 0.7 -0.6" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <light name="fill" pos="-0.8 -0.8 1.0" dir="0.5 0.5 -0.4" diffuse="0.3 0.3 0.3" castshadow="false"/>
    <geom name="floor" type="plane" size="1.2 1.2 0.05" material="floor" contype="0" conaffinity="0"/>
    <camera name="front" pos="0.3 -1.7 0.55" xyaxes="1 0 0 0 0 1" fovy="40"/>
    <camera name="side" pos="1.5 -1.1 0.8" xyaxes="0.6 0.8 0 -0.15 0.11 0.98" fovy="45"/>
  </worldbody>
</mujoco>
