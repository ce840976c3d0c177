# A circle of 100 mm radius in the plate plane, 0.8 s per turn at full speed,
# three turns with smooth (fifth-order) speed-up and slow-down; the per-axis cascade.
name: delta-circle
robot: delta
description: "circle r = 100 mm at z = -0.36 m, 0.8 s per turn, 3 turns, 0.5 kg; the per-axis cascade"
payload_kg: 0.5
trajectory: {type: circle, radius_m: 0.1, period_s: 0.8, turns: 3, centre_m: [0.05, 0.0, -0.36]}
controller: {type: cascade}
