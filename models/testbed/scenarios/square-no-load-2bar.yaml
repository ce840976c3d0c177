name: square-no-load-2bar
description: "Table I, low average pressure: the Fig. 7 square (+/-10 deg, period 8 s, arm not attached) at pm = 2 bar."
kind: closed-loop
duration_s: 8.4
initial: {angle_deg: -10.0, pressures_bar_gauge: [2.0, 2.0]}
reference: {type: steps, times_s: [0.0, 0.5, 4.5], values: [-10.0, 10.0, -10.0]}
controller: {type: cascade, pm_bar: 2.0, nominal_payload_kg: 0.0}   # no arm: no payload to design for
# Table I was run before the arm was attached: the text reports Fig. 7 ("the
# arm is not attached yet"), then Table I and Fig. 8, then Fig. 9, and only at
# Fig. 10 "the arm is attached"; Fig. 7's rise time (0.113 s) is Table I's at
# 4 bar (0.112 s).  So Table I's 4 bar column is square-no-load, and this is
# its 2 bar column.
params:
  arm.arm_mass_kg: 0.001
  arm.arm_com_m: 0.0
  arm.arm_inertia_kg_m2: 1.0e-6
