# A rotary Delta (Clavel) robot driven by antagonistic PAM pairs: three axes,
# each a pulley pulled by two FESTO MAS-20-450N muscles through its own
# MPYE valve, exactly as on the 1-DOF testbed.  Every number is SI with its
# source; "D3", "D4", "B1" are rows of the reference notes on PAM benches
# and Delta robots (section 4: Delta; section 3: bearings).
#
# The pneumatic sections (gas, muscle, valve, line, sim) are the testbed's,
# read from physics_file, so the muscles and valves are the same physics.
physics_file: ../../testbed/params/ideal.yaml   # the ideal profile: the bench's non-idealities are calibrated for the 1-DOF arm

# One axis's pulley, for the parameter checks of the shared file's loader
# (muscle lengths over the stops); the masses are the Delta's (below) and are
# not read from here by the Delta model.
arm:
  pulley_radius_m: {value: 0.05, unit: m, source: "chosen: +/-0.84 rad (+/-48 deg) of joint travel within the testbed's muscle range 0.363-0.447 m (<= 19.3 % contraction)"}
  length_at_zero_m: {value: 0.405, unit: m, source: "as the testbed: 10 % pre-contraction at the axis's mid angle"}
  angle_limit_rad: {value: 0.84, unit: rad, source: "= mechanics.axes.*.angle_limit_rad"}

muscles:
  axis_1_a: {}
  axis_1_b: {}
  axis_2_a: {}
  axis_2_b: {}
  axis_3_a: {}
  axis_3_b: {}

mechanics:
  geometry:
    base_radius_m: {value: 0.160, unit: m, source: "D3: (R - r)/L_A = 0.63 (Clavel proportions), with r below"}
    plate_radius_m: {value: 0.034, unit: m, source: "chosen: R - r = 0.126 m = 0.63 L_A (D3)"}
    upper_arm_m: {value: 0.20, unit: m, source: "D3: L_A = 0.20 m, small Delta of Clavel's proportions"}
    forearm_m: {value: 0.40, unit: m, source: "D3: L_B = 0.40 m (L_B/L_A = 2 > 1.75: no singularity inside the workspace)"}
    rod_spacing_m: {value: 0.06, unit: m, source: "chosen: parallelogram width, about 0.3 L_A"}
    base_height_m: {value: 0.80, unit: m, source: "chosen: the plate works 0.35-0.45 m above the floor"}
  masses:
    upper_arm_kg: {value: 0.10, unit: kg, source: "D3: upper arm 0.10 kg"}
    elbow_kg: {value: 0.018, unit: kg, source: "D3: elbow 0.018 kg"}
    forearm_rod_kg: {value: 0.045, unit: kg, source: "D3: forearm 0.045 kg, taken per rod (a pair is 0.09 kg)"}
    plate_kg: {value: 0.10, unit: kg, source: "assumed: a small aluminium plate with a suction cup (D3 gives none)"}
    pulley_kg: {value: 0.424, unit: kg, source: "solid aluminium disc R 50 mm x 20 mm (2700 kg/m^3); the testbed's 5.3 kg steel pulley would dwarf the Delta's arms"}
  axes:
    axis_1: {azimuth_deg: 0.0, pulley_radius_m: 0.05, mid_angle_rad: 0.5, angle_limit_rad: 0.84, viscous_friction_nm_s_rad: 0.01, coulomb_friction_nm: 0.009}
    axis_2: {azimuth_deg: 120.0, pulley_radius_m: 0.05, mid_angle_rad: 0.5, angle_limit_rad: 0.84, viscous_friction_nm_s_rad: 0.01, coulomb_friction_nm: 0.009}
    axis_3: {azimuth_deg: 240.0, pulley_radius_m: 0.05, mid_angle_rad: 0.5, angle_limit_rad: 0.84, viscous_friction_nm_s_rad: 0.01, coulomb_friction_nm: 0.009}
    # mid angle 0.5 rad: the workspace's widest slice (an inscribed circle of radius >= 0.18 m at z = -0.32..-0.36 m
    # keeping 0.05 rad from the stops, docs/delta.md) holds the full 25/305/25 mm Adept cycle.
    # friction: B1, ~9 mN m Coulomb for a 12 mm shaft under ~1000 N; viscous assumed (no source, B1-B3 give none)
  lumped:
    elbow_share: {value: 0.6666666667, unit: "-", source: "D3: r = 2/3 (Clavel-parameter implementation; 1/2 also in use)"}
  constraint:
    timeconst_s: {value: 0.001, unit: s, source: "chosen: 2 physics steps, the stiffest MuJoCo keeps stable"}
    dampratio: {value: 1.0, unit: "-", source: "critically damped"}
    impedance: {value: 0.999, unit: "-", source: "chosen: the connect equalities hold to < 0.1 mm under the cycle's loads (tests/test_delta.py)"}
