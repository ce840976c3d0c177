# The paper's robustness questions on the twin (Chikh et al., ACC 2010, Section IV):
# tracking and stability of the cascade against the PID baseline when the payload,
# the tube length or the controller's model of the plant changes.
#   pamtwin sweep robustness -o DIR              # 56 runs of 8 s: 48 s on 2 cores shared with other work, 115 s on a busier 2-core machine
#   pamtwin sweep robustness -o DIR --density 2  # every axis twice as fine (108 runs)
name: robustness
description: >-
  Tracking of a +/-10 deg sine (period 4 s, arm attached, pm = 4 bar, pressure sensors at the
  valve end as in the paper's tube test) against payload mass (unknown to the controller, which is
  designed for 1.5 kg, its default design payload), tube length (unknown to the controller) and controller-model mismatch
  (valve flow, muscle force, mechanical inertia, +/-30 %), cascade (GPC + computed torque +
  H-infinity pressure loops) against the PID-cascade baseline.
base: tube-10m
duration_s: 8.0
sets:
  params.line.tube_length_m: 0.0
metrics:
  t_start_s: 1.0          # skip the start-up transient (the sine starts at full slope)
report:
  type: robustness
  threshold_deg: 3.0      # "broken": max |error| above this, or diverged / failed
  ratio: 2.0
grid:
  - study: payload mass
    controller.type: [cascade, pid-cascade]
    payload.mass_kg: {linspace: [0, 10, 11]}
  - study: tube length
    controller.type: [cascade, pid-cascade]
    params.line.tube_length_m: {linspace: [0, 20, 5]}
  - study: valve mismatch
    controller.type: [cascade, pid-cascade]
    mismatch.valve_pct: {linspace: [-30, 30, 5]}
  - study: force mismatch
    controller.type: [cascade, pid-cascade]
    mismatch.force_pct: {linspace: [-30, 30, 5]}
  - study: inertia mismatch
    controller.type: [cascade, pid-cascade]
    mismatch.inertia_pct: {linspace: [-30, 30, 5]}
