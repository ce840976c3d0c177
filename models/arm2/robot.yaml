# A planar 2-DOF PAM arm: a shoulder and an elbow, each driven by an
# antagonistic pair of MAS-20 muscles through MPYE valves.
# Names refer to arm2.xml; the numbers live in the parameter profiles.
description: "planar 2-DOF arm (shoulder, elbow), four MAS-20 muscles in two antagonistic pairs, MPYE-5 valves"
model: arm2.xml
scene: scene.xml
profiles: {ideal: params/ideal.yaml, bench: params/bench.yaml}
default_profile: ideal
joints:
  shoulder: {encoder: shoulder_angle, label: shoulder}
  elbow: {encoder: elbow_angle, label: elbow}
muscles:
  shoulder_a: {joint: shoulder, side: a, sensor: shoulder_a_pressure}
  shoulder_b: {joint: shoulder, side: b, sensor: shoulder_b_pressure}
  elbow_a: {joint: elbow, side: a, sensor: elbow_a_pressure}
  elbow_b: {joint: elbow, side: b, sensor: elbow_b_pressure}
pairs:
  shoulder: {a: shoulder_a, b: shoulder_b, pulley_radius: arm.pulley_radius_m, length_at_zero: arm.length_at_zero_m}
  elbow: {a: elbow_a, b: elbow_b, pulley_radius: arm.pulley_radius_m, length_at_zero: arm.length_at_zero_m}
payload_body: payload
frames: [upper_arm, forearm]
code: pamtwin.robots.arm2
hooks:
  nominal_model: pamtwin.robots.arm2:nominal_model   # the 2-link inverse dynamics of its computed torque
