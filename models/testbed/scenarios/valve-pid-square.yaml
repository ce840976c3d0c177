name: valve-pid-square
description: "Baseline: a plain PID driving the valves differentially (u1 = 5 + c, u2 = 5 - c) on the Table I square."
kind: closed-loop
duration_s: 8.4
initial: {angle_deg: -10.0, pressures_bar_gauge: [4.0, 4.0]}
reference: {type: steps, times_s: [0.0, 0.5, 4.5], values: [-10.0, 10.0, -10.0]}
# No gains stabilize a plain valve PID on the twin (scan: kp 0.5-20 V/rad, kd 0-6 V s/rad):
# the valve integrates (voltage sets a pressure rate) and the twin has almost no damping,
# so angle feedback on the valves acts as integral action without a damping term.
# These are the least bad gains; docs/experiments.md compares the three controllers.
controller: {type: valve-pid, kp: 1.0, ki: 0.0, kd: 0.0}
