# The cascade's robustness map on the bench profile: a sine of every period and amplitude the paper
# tracks, through every tube length it tried, with every payload of its load tests (the controller's
# design payload is its default; the tube and the payload are unknown to it).
#   pamtwin sweep robustness-map -o DIR        # 108 runs of 8 s: a few minutes on 2 cores
#   python tools/robustness_map.py DIR         # the map as a PNG (docs/experiments.md)
name: robustness-map
description: >-
  Tracking of a sine (period 0.5 to 4 s, i.e. 0.25 to 2 Hz; amplitude 5 to 25 deg), arm attached,
  pm = 4 bar, pressure sensors at the valve end, through tubes of 0, 5 and 10 m, with payloads of 0 to
  5 kg: the cascade on the bench profile, stable everywhere or the unstable region named.
base: tube-10m
duration_s: 8.0
metrics:
  t_start_s: 1.0          # skip the start-up transient (the sine starts at full slope)
grid:
  - study: sine, tube and payload
    reference.period_s: [4.0, 2.0, 1.0, 0.5]
    reference.amplitude: [5.0, 15.0, 25.0]
    params.line.tube_length_m: [0.0, 5.0, 10.0]
    payload.mass_kg: [0.0, 2.5, 5.0]
