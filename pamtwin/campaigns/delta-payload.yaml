# The Delta's per-axis cascade on its Adept cycle (delta-pick-place: 25/305/25 mm, 1 s a cycle,
# 2 cycles) with a payload of 0 to 1 kg held at the plate, unknown to the controller beyond
# its default (the computed torque is designed for the true payload: controller.nominal_payload_kg
# unset); the table holds each axis's errors and the Delta's task metrics (placement, settling, ...).
#   pamtwin sweep delta-payload -o DIR        # 5 runs of 2.3 s: well under a minute on 2 cores
name: delta-payload
description: >-
  The Delta's per-axis cascade on the Adept cycle (delta-pick-place) with 0 to 1 kg at the plate:
  path, placement and joint errors against the payload.
base: delta-pick-place
grid:
  payload_kg: {linspace: [0.0, 1.0, 5]}
