name: square-2bar
description: "Table I, low average pressure: the same +/-10 deg square, cascade at pm = 2 bar."
kind: closed-loop
duration_s: 8.4
initial: {angle_deg: -10.0, pressures_bar_gauge: [2.0, 2.0]}
reference: {type: steps, times_s: [0.0, 0.5, 4.5], values: [-10.0, 10.0, -10.0]}
controller: {type: cascade, pm_bar: 2.0}
