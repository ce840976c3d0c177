name: square-4bar
description: "Table I, high average pressure: +/-10 deg square (period 8 s), arm attached, cascade at pm = 4 bar."
kind: closed-loop
duration_s: 8.4
initial: {angle_deg: -10.0, pressures_bar_gauge: [4.0, 4.0]}
reference: {type: steps, times_s: [0.0, 0.5, 4.5], values: [-10.0, 10.0, -10.0]}
controller: {type: cascade, pm_bar: 4.0}
