# A rotary Delta (Clavel) robot driven by three antagonistic PAM pairs, each
# axis a pulley pulled by two MAS-20 muscles through its own MPYE valve.
# Names refer to delta.xml; the numbers live in the parameter profiles.
description: "rotary Delta robot, three axes, six MAS-20 muscles in antagonistic pairs, MPYE-5 valves"
model: delta.xml
scene: scene.xml
profiles: {ideal: params/ideal.yaml, bench: params/bench.yaml}
default_profile: ideal
joints:
  axis_1: {encoder: axis_1_angle, label: axis 1}
  axis_2: {encoder: axis_2_angle, label: axis 2}
  axis_3: {encoder: axis_3_angle, label: axis 3}
muscles:
  axis_1_a: {joint: axis_1, side: a, sensor: axis_1_a_pressure}
  axis_1_b: {joint: axis_1, side: b, sensor: axis_1_b_pressure}
  axis_2_a: {joint: axis_2, side: a, sensor: axis_2_a_pressure}
  axis_2_b: {joint: axis_2, side: b, sensor: axis_2_b_pressure}
  axis_3_a: {joint: axis_3, side: a, sensor: axis_3_a_pressure}
  axis_3_b: {joint: axis_3, side: b, sensor: axis_3_b_pressure}
pairs:
  axis_1: {a: axis_1_a, b: axis_1_b, pulley_radius: arm.pulley_radius_m, length_at_zero: arm.length_at_zero_m}
  axis_2: {a: axis_2_a, b: axis_2_b, pulley_radius: arm.pulley_radius_m, length_at_zero: arm.length_at_zero_m}
  axis_3: {a: axis_3_a, b: axis_3_b, pulley_radius: arm.pulley_radius_m, length_at_zero: arm.length_at_zero_m}
payload_body: payload
payload_shape: cube         # the 4 cm box of delta.xml
payload_size_m: 0.02
frames: [upper_arm_1, upper_arm_2, upper_arm_3, rod_1_a, rod_1_b, rod_2_a, rod_2_b, rod_3_a, rod_3_b, plate]
code: pamtwin.robots.delta
# the generic stages' questions the Delta's own code answers (docs/robots.md)
hooks:
  load_scenario: pamtwin.robots.delta.scenario:load_delta_scenario   # its scenario format
  load_setup: pamtwin.robots.delta.params:load_delta                 # its parameter file's mechanics
  twin_class: pamtwin.robots.delta.twin:DeltaTwin                    # its closed chains and plate
  prepare: pamtwin.robots.delta.drivers:prepare_delta                # its start, driver and plate path
  run_task: pamtwin.robots.delta.run:DeltaTask                       # its plate topic and metrics
  format_summary: pamtwin.robots.delta.run:format_summary
  task_metric_keys: pamtwin.robots.delta.metrics:metric_keys
  log_view: pamtwin.robots.delta.render:DeltaLogView                 # its pose, marker and caption in a render
