# The fastest Adept cycle the per-axis cascade holds with placement errors under 1 mm
# carrying a 0.5 kg part from the pick to the place (python tools/delta_study.py --carry;
# docs/delta.md): picked at the end of each pick's dwell, let go at the end of each place's.
name: delta-pick-place-fast
robot: delta
description: "Adept cycle 25/305/25 mm at 0.50 s per cycle, 2 cycles, a 0.5 kg part carried; the per-axis cascade"
payload_kg: 0.5
carry: true
trajectory: {type: adept, cycle_time_s: 0.5, cycles: 2}
controller: {type: cascade}
