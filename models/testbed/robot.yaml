# The 1-DOF testbed of Chikh et al. (ACC 2010): a rotating arm on a pulley,
# driven by two antagonistic FESTO MAS-20 muscles through MPYE-5 valves.
# Names refer to testbed.xml; the numbers live in the parameter profiles.
description: "1-DOF arm on a pulley, two antagonistic MAS-20 muscles, MPYE-5 valves (Chikh et al. 2010)"
model: testbed.xml
scene: scene.xml
profiles: {bench: params/bench.yaml, ideal: params/ideal.yaml}
default_profile: bench
joints:
  hinge: {encoder: angle, label: arm}
muscles:
  muscle_1: {joint: hinge, side: a, sensor: muscle_1_pressure}
  muscle_2: {joint: hinge, side: b, sensor: muscle_2_pressure}
pairs:
  hinge: {a: muscle_1, b: muscle_2, pulley_radius: arm.pulley_radius_m, length_at_zero: arm.length_at_zero_m}
payload_body: payload
frames: [arm]
view: hinge          # the one-hinge view: the arm and a ghost at its reference (pamtwin.log.scene.TestbedScene)
