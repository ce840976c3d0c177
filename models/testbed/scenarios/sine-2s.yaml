name: sine-2s
description: "Fig. 9: +/-10 deg sine, period 2 s, arm not attached; max error at the switching instants and in tracking."
kind: closed-loop
duration_s: 8.0
initial: {angle_deg: 0.0, pressures_bar_gauge: [4.0, 4.0]}
reference: {type: sine, offset: 0.0, amplitude: 10.0, period_s: 2.0}
controller: {type: cascade, pm_bar: 4.0, nominal_payload_kg: 0.0}   # no arm: no payload to design for
params:
  arm.arm_mass_kg: 0.001
  arm.arm_com_m: 0.0
  arm.arm_inertia_kg_m2: 1.0e-6
