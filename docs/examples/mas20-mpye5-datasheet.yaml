# Catalogue numbers of the bench's muscle and valve (../shared/reference/pam-bench-and-delta-data.md,
# sections 1 and 2), as tools/from_datasheet.py reads them.  Pressures gauge, bar; contractions as fractions.
muscle:
  name: "FESTO MAS-20-450N"
  nominal_length_m: 0.45                 # MAS-20-450N (C1)
  max_contraction: 0.25                  # 25 % of L0 (F1)
  # V(s) through two points: the ideal braid's cubic V = s (b^2 - s^2) / (4 pi n^2) (eq. 4)
  volume_points: [[0.45, 1.4e-4], [0.33, 3.4e-4]]   # [length m, volume m^3] (C1 Fig. 3)
  # catalogue force curves (F1, read from the curves): [contraction, force N] at each gauge pressure
  force_curves:
    - {pressure_bar: 1, points: [[0.0, 271], [0.06, 0]]}
    - {pressure_bar: 2, points: [[0.0, 542], [0.16, 0]]}
    - {pressure_bar: 3, points: [[0.0, 811], [0.21, 0]]}
    - {pressure_bar: 4, points: [[0.0, 1079], [0.24, 0]]}
    - {pressure_bar: 5, points: [[0.0, 1344]]}
valve:
  name: "FESTO MPYE-5-1/4-010-B"
  # either the ISO 6358 pair ...
  sonic_conductance_l_s_bar: 6.25        # C (V3)
  critical_pressure_ratio: 0.23          # b (V3)
  # ... or the standard nominal flow (6 -> 5 bar gauge) with b: nominal_flow_l_min: 1400
  check_nominal_flow_l_min: 1400         # V1, V2: 1400 +/- 10 %, compared with the flow (C, b) give
  supply_bar: 6                          # gauge
