name: arm2-square
robot: arm2
description: "2-DOF arm: +/-15 deg shoulder square (period 4 s) with a +/-20 deg elbow sine (period 2 s), 0.5 kg at the tip; the cascade per joint with the 2-link computed torque"
duration_s: 6.0
payload_kg: 0.5
references:
  shoulder: {type: steps, times_s: [0.0, 0.5, 2.5, 4.5], values: [0.0, 15.0, -15.0, 0.0]}
  elbow: {type: sine, offset: 0.0, amplitude: 20.0, period_s: 2.0}
controller: {type: cascade, pm_bar: 3.0}
