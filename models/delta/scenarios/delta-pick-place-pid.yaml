# The PID baseline on the same Adept cycle as delta-pick-place: independent joint
# PID cascades (PID -> torque -> the same allocation and H-infinity pressure loops).
name: delta-pick-place-pid
robot: delta
description: "Adept cycle 25/305/25 mm, 1.0 s per cycle, 2 cycles, no payload; independent joint PID cascades"
payload_kg: 0.0
trajectory: {type: adept, cycle_time_s: 1.0, cycles: 2}
controller: {type: pid-cascade}
