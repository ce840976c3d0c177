name: mass-1kg
description: "Fig. 12: a 1 kg load added at the arm tip at t = 10 s during a +/-10 deg sine (period 4 s); the controller does not know it."
kind: closed-loop
duration_s: 20.0
initial: {angle_deg: 0.0, pressures_bar_gauge: [4.0, 4.0]}
reference: {type: sine, offset: 0.0, amplitude: 10.0, period_s: 4.0}
payload: {mass_kg: 0.0, changes: [{t_s: 10.0, mass_kg: 1.0}]}
controller: {type: cascade, pm_bar: 4.0}
