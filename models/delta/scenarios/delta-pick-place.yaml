# The Adept cycle (25 mm up, 305 mm across, 25 mm down, and back) with a 35 ms
# dwell at each end, fifth-order profiles, by the per-axis cascade of the PAM Delta.
name: delta-pick-place
robot: delta
description: "Adept cycle 25/305/25 mm, 1.0 s per cycle, 2 cycles, no payload; the per-axis cascade"
payload_kg: 0.0
trajectory: {type: adept, cycle_time_s: 1.0, cycles: 2}
controller: {type: cascade}
