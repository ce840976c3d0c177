name: tube-10m
description: "Fig. 11: a 10 m tube between each valve and its muscle (29 ms delay, +1.3e-4 m^3); +/-10 deg sine, period 4 s, arm attached. The controller does not know the tube."
kind: closed-loop
duration_s: 8.0
initial: {angle_deg: 0.0, pressures_bar_gauge: [4.0, 4.0]}
reference: {type: sine, offset: 0.0, amplitude: 10.0, period_s: 4.0}
controller: {type: cascade, pm_bar: 4.0}
params:
  line.tube_length_m: 10.0
  line.pressure_sensor: valve     # "valve and pressure sensors have been transferred at 10 m"
