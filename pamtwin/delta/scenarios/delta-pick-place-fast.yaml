# The fastest Adept cycle the per-axis cascade holds with placement errors under 1 mm
# with 0.5 kg at the plate (python -m pamtwin.delta.study; docs/delta.md).
name: delta-pick-place-fast
robot: delta
description: "Adept cycle 25/305/25 mm at 0.55 s per cycle, 2 cycles, 0.5 kg; the per-axis cascade"
payload_kg: 0.5
trajectory: {type: adept, cycle_time_s: 0.55, cycles: 2}
controller: {type: cascade}
