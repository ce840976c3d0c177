name: wide-25deg-arm
description: "Fig. 10: +/-25 deg sine (period 4 s) with the arm attached: the widest range of the muscles."
kind: closed-loop
duration_s: 8.0
initial: {angle_deg: 0.0, pressures_bar_gauge: [4.0, 4.0]}
reference: {type: sine, offset: 0.0, amplitude: 25.0, period_s: 4.0}
controller: {type: cascade, pm_bar: 4.0}
