name: lqr-square
description: "The square of Table I (+/-10 deg, 4 bar) with an LQR position loop plug-in on the built-in torque loop."
kind: closed-loop
duration_s: 8.4
initial: {angle_deg: -10.0, pressures_bar_gauge: [4.0, 4.0]}
reference: {type: steps, times_s: [0.0, 0.5, 4.5], values: [-10.0, 10.0, -10.0]}
controller:
  type: python
  entry: "lqr_position:LQRPosition"
  pm_bar: 4.0
  settings: {q_angle: 100000.0, tau_limit_nm: 40.0}
