name: square-no-load
description: "Fig. 7: +/-10 deg square (period 8 s) with the arm not attached: only the pulley turns (no link inertia, no gravity torque)."
kind: closed-loop
duration_s: 8.4
initial: {angle_deg: -10.0, pressures_bar_gauge: [4.0, 4.0]}
reference: {type: steps, times_s: [0.0, 0.5, 4.5], values: [-10.0, 10.0, -10.0]}
controller: {type: cascade, pm_bar: 4.0, nominal_payload_kg: 0.0}   # no arm: no payload to design for
# "Arm not attached": the link is off the pulley.  The moving body is the
# pulley alone (its inertia 0.5 m R^2); the link's mass and gravity moment
# vanish.  The controller's nominal model is built from the same testbed
# description, so it knows the arm is off.
params:
  arm.arm_mass_kg: 0.001
  arm.arm_com_m: 0.0
  arm.arm_inertia_kg_m2: 1.0e-6
