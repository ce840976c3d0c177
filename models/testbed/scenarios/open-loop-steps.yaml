name: open-loop-steps
description: "Open loop: antagonistic 0.1 s valve pulses around 5 V from 3 bar; the arm moves and holds between pulses."
kind: open-loop
duration_s: 6.0
initial:
  angle_deg: 0.0
  pressures_bar_gauge: [3.0, 3.0]
valves:
  - {type: steps, times_s: [0.0, 0.5, 0.6, 2.0, 2.2, 3.5, 3.6], values: [5.0, 5.6, 5.0, 4.4, 5.0, 5.6, 5.0]}
  - {type: mirror, of: 0}
