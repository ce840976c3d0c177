name: open-loop-chirp
description: "Open loop: a 0.2-3 Hz antagonistic voltage chirp of +/-0.4 V around 5 V from 3 bar."
kind: open-loop
duration_s: 8.0
initial:
  pressures_bar_gauge: [3.0, 3.0]
valves:
  - {type: chirp, offset: 5.0, amplitude: 0.4, f0_hz: 0.2, f1_hz: 3.0, t0_s: 0.0, t1_s: 8.0}
  - {type: mirror, of: 0}
