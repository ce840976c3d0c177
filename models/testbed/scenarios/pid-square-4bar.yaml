name: pid-square-4bar
description: "Baseline: a PID position loop on the same allocation and H-infinity pressure loops, on the Table I square at 4 bar."
kind: closed-loop
duration_s: 8.4
initial: {angle_deg: -10.0, pressures_bar_gauge: [4.0, 4.0]}
reference: {type: steps, times_s: [0.0, 0.5, 4.5], values: [-10.0, 10.0, -10.0]}
controller: {type: pid-cascade, pm_bar: 4.0, kp: 60.0, ki: 60.0, kd: 3.0}   # N m/rad, N m/(rad s), N m s/rad
