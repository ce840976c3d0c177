# pamtwin testbed parameters, BENCH profile (the default): the rotating-arm PAM
# testbed of Chikh et al., ACC 2010 (FESTO MAS-20-450N muscles, MPYE-5-1/4-010-B
# valves) with the non-idealities of a real bench.  Every number is SI with its
# unit, its source and, where it is uncertain, its plausible range (a value
# outside its range is refused on load, so neither a fit nor --set can leave it).
# Sources: "ref." = the reference table pam-bench-and-delta-data.md (row keys V1-V4,
# F1-F5, P1, B1-B3, C1 as listed there).  The IDEAL profile (params/ideal.yaml,
# `--profile ideal`) is the twin without them.  Pressures are ABSOLUTE.
gas:
  atmospheric_pa: {value: 101325.0, unit: Pa, source: "standard atmosphere; p0 of eq. (3)"}
  temperature_k: {value: 293.15, unit: K, source: "lab air, 20 C; T of eq. (3)"}
  gas_constant_j_kg_k: {value: 287.05, unit: J/(kg K), source: "specific gas constant of dry air"}
  gamma: {value: 1.2, unit: "-", source: "polytropic exponent, between isothermal (1.0) and adiabatic (1.4); usual choice for PAM filling"}

muscle:
  rest_length_m: {value: 0.45, unit: m, source: "MAS-20-450N nominal length (datasheet)"}
  min_length_m: {value: 0.3375, unit: m, source: "25 % maximum contraction (datasheet), = 0.75 * 0.45 m"}
  volume_coeffs:
    value: [0.0, 0.001867055167, 0.0, -0.00768367435]
    unit: "m^3, s in m"
    source: >-
      eq. (4) b0..b3: ideal braid V = s (b^2 - s^2)/(4 pi n^2), b = 0.49294 m thread length,
      n = 3.2182 turns, through Fig. 3's end points V(0.45)=1.4e-4, V(0.33)=3.4e-4 m^3
      (20 mm bore at rest); tools/derive_params.py
  force_coeffs:
    value: [1.29885711725, -14.5252607961, 62.3101863432, -125.597302868, 113.784844711, -32.4280485416]
    unit: "N/Pa, s in m"
    source: >-
      eq. (6) c0..c5: least squares on the DMSP-20-300 force map (Martens & Boblan 2017, Table A1)
      moved to the 450 mm muscle at equal contraction (s = 0.45 (1 - L/0.300)), constrained to
      0 <= g(s) <= -dV/ds and g' >= 0 on [0.33, 0.45] m; rms residual 85 N; tools/derive_params.py
  friction_n: {value: 6.337, unit: N, range: [0.5, 20.0], source: "braid dry friction at 0 bar gauge: no number for Festo muscles (ref. F row 'gap'); bounded at < 2 % of the 1 bar force (271 N, ref. F1); calibrated within the range by pamtwin calibrate (docs/experiments.md)"}
  friction_n_per_pa: {value: 2.675e-05, unit: N/Pa, range: [0.0, 1.35e-04], source: "pressure-proportional dry friction (Tondu & Lopez 2000); gap for MAS-20: bounded at 5 % of the force per Pa at 0 % contraction (2.7e-3 N/Pa, ref. F1); calibrated within the range by pamtwin calibrate (docs/experiments.md)"}
  friction_stiffness_n_m: {value: 7.676e+05, unit: N/m, range: [2.0e+04, 1.0e+06], source: "Dahl slope after reversal: gap; bounded between the muscle's own axial stiffness (19 kN/m at 4 bar, ref. F1/D) and 50x it; calibrated within the range by pamtwin calibrate (docs/experiments.md)"}
  damping_n_s_m: {value: 624.8, unit: N s/m, range: [0.0, 3000.0], source: "viscous braid damping: Reynolds et al. 2003 give 300-2900 N s/m for another muscle (ref. F4/Q1, low confidence); bounded by it; calibrated within the range by pamtwin calibrate (docs/experiments.md)"}
  force_law: map
  map_pressure_coeffs:
    value: [-0.256145426804, 1.88829114814, -4.64194418415, 3.83274634592]
    unit: "N/Pa, s in m"
    source: "the twin's force law (p - p0) G(s) + H(s): measured DMSP-20-300 static force map, Martens & Boblan, Actuators 2017, 6(4), 33, Table A1 (CC BY 4.0), read as contraction 1 - s/0.45 m for the MAS-20-450N (the same 20 mm muscle); censored least squares, RMS 12.6 N on the 60 non-zero points (tools/force_map_fit.py). The controller keeps eq. (6), force_coeffs"
  map_offset_coeffs:
    value: [12783.0495437, -67009.4060328, 85469.0097133]
    unit: "N, s in m"
    source: "the same fit: the force the muscle lacks before it pulls at a contraction (the map's zeros)"

valve:
  model: iso6358
  supply_pa: {value: 701325.0, unit: Pa, source: "6 bar gauge supply (MPYE-5 rated 0-10 bar)"}
  sonic_conductance_m3_s_pa:
    value: 6.25e-08
    unit: m^3/(s Pa)
    range: [5.6e-08, 6.9e-08]
    source: "MPYE-5-1/4 (G1/4 body) C = 6.25 l/(s bar) (ref. V3, DS; 1400 l/min +/-10 % nominal flow, V1)"
  critical_pressure_ratio: {value: 0.23, unit: "-", range: [0.2, 0.3], source: "MPYE-5-1/4 b = 0.23 (ref. V3, DS)"}
  closed_voltage_v: {value: 5.0, unit: V, source: "MPYE-5 datasheet: mid position at 5 V"}
  max_voltage_v: {value: 10.0, unit: V, source: "MPYE-5 datasheet: 0-10 V set-point input"}
  phi_coeffs:
    value: [-0.020989116315, -3.8706176935e-08, -3.6952672004999997e-13, 1.9539011154999997e-18, -3.52584827e-24, 2.2453541024999998e-30]
    unit: "kg/s, p in Pa"
    source: "eq. (5) phi(p): the controller's identified valve: least squares on the ideal G1/4 ISO 6358 valve over u 0-10 V, p p0-ps, phi = -5 psi; rms 8.3e-3 kg/s; tools/derive_params.py"
  psi_coeffs:
    value: [0.004197823263, 7.741235387e-09, 7.390534401e-14, -3.907802231e-19, 7.05169654e-25, -4.490708205e-31]
    unit: "kg/(s V), p in Pa"
    source: "eq. (5) psi(p): same fit"
  spool_bandwidth_hz: {value: 80.0, unit: Hz, range: [60.0, 100.0], source: "MPYE G1/4 limit frequency -3 dB at full stroke 80 Hz (ref. V1, DS); 2nd-order lag (ref. spool-model row, A)"}
  spool_damping_ratio: {value: 0.7071, unit: "-", range: [0.5, 1.0], source: "not published (gap): 1/sqrt(2) puts the -3 dB corner at wn; bound 0.5-1 (ref. A)"}
  leak_conductance_m3_s_pa: {value: 7.0e-10, unit: m^3/(s Pa), range: [0.0, 1.0e-09], source: "centre leakage <= 30 l/min (ref. V2, DS) ~ 0.07 l/(s bar) (ref. D); per metering edge"}
  hysteresis_v: {value: 0.04, unit: V, range: [0.0, 0.04], source: "max. hysteresis 0.4 % of the spool stroke (ref. V1, DS) = 0.04 V of the 0-10 V set-point"}
  opening_curve_v:
    value: [0.0, 0.36, 2.88, 3.67, 4.2, 4.49, 4.66, 4.81, 4.91, 5.0, 5.21, 5.43, 5.58, 7.0, 9.68, 10.0]
    unit: V
    source: "MPYE-5-...-010-B flow at 6 -> 5 bar against the set-point (ref. V4, DS*: Festo catalogue 2006/03 p. 1.5-5, digitised); 0 and 10 V: full opening"
  opening_curve:
    value: [-1.0, -0.97, -0.5, -0.3, -0.135, -0.045, -0.015, -0.005, -0.002, 0.0, 0.002, 0.006, 0.022, 0.42, 0.97, 1.0]
    unit: "-"
    source: "the same curve as a signed fraction of the nominal flow: soft, near-zero-lap centre, < 1 % within about +/-0.3 V, mildly asymmetric (ref. V4, D); the muscle on the work port fed above 5 V"

line:
  model: two-node
  pressure_sensor: muscle
  tube_length_m: {value: 0.0, unit: m, source: "valves mounted at the muscles; the paper's Fig. 11 test uses 10 m"}
  tube_inner_diameter_m: {value: 0.0057, unit: m, source: "PUN-8 tubing (8 mm OD, 5.7 mm bore) for the valves G1/4 ports (assumed)"}
  sound_speed_m_s: {value: 343.0, unit: m/s, source: "speed of sound in air at 20 C: transport delay L/c (lumped model)"}
  air_viscosity_pa_s: {value: 1.81e-5, unit: Pa s, source: "dynamic viscosity of air at 20 C (pipe friction, two-node model)"}

arm:
  pulley_radius_m: {value: 0.06, unit: m, source: "chosen: +/-40 deg keeps both muscles within 0-25 % contraction"}
  length_at_zero_m: {value: 0.405, unit: m, source: "chosen: 10 % pre-contraction at angle 0"}
  pulley_mass_kg: {value: 2.106, unit: kg, range: [1.2215, 5.33], source: "the paper gives neither the pulley's size nor its material: the drawn disc R 60 mm, 40 to 60 mm wide (two cable grooves 30 mm apart), pi R^2 w rho, spans 1.22 kg (aluminium, 2700 kg/m^3, 40 mm) to 5.33 kg (steel, 7850 kg/m^3, 60 mm); an uncertain parameter of the calibration within that range; calibrated within the range by pamtwin calibrate (docs/experiments.md)"}
  arm_mass_kg: {value: 0.756, unit: kg, source: "aluminium bar 350 x 40 x 20 mm (2700 kg/m^3), the link of Fig. 1"}
  arm_length_m: {value: 0.35, unit: m, source: "estimate from Fig. 1"}
  arm_com_m: {value: 0.175, unit: m, source: "uniform link: half its length"}
  arm_inertia_kg_m2: {value: 0.030870, unit: kg m^2, source: "uniform link about the hinge, m L^2/3 (the bar's width adds 0.03 %)"}
  payload_kg: {value: 0.0, unit: kg, source: "no payload; Fig. 12 adds 1 and 5 kg"}
  payload_distance_m: {value: 0.35, unit: m, source: "at the arm tip"}
  viscous_friction_nm_s_rad: {value: 0.002, unit: N m s/rad, range: [0.0, 0.02], source: "bearing viscous friction: gap (ref. B row); bounded well under the muscles' damping"}
  coulomb_friction_nm: {value: 0.009, unit: N m, range: [0.005, 0.05], source: "ball bearing M = mu P d / 2, mu 0.0015, P ~ 1000 N of co-contracted muscles, d 12 mm (ref. B1, A); 2RS seals up to 5x"}
  angle_limit_rad: {value: 0.698, unit: rad, source: "mechanical stops at +/-40 deg"}
  gravity_m_s2: {value: 9.81, unit: m/s^2, source: "standard gravity"}
  friction_model: lugre
  stiction_nm: {value: 0.0135, unit: N m, range: [0.005, 0.1], source: "breakaway up to ~2x running for rolling bearings (ref. B3, Q): 1.5 x coulomb_friction_nm"}
  stribeck_velocity_rad_s: {value: 0.01, unit: rad/s, range: [0.001, 0.1], source: "gap; LuGre's usual order for bearings (Canudas de Wit et al. 1995)"}
  bristle_stiffness_nm_rad: {value: 100.0, unit: N m/rad, range: [20.0, 1000.0], source: "pre-sliding ~ 1e-4 rad at the breakaway torque (rolling bearings); gap"}
  bristle_damping_nm_s_rad: {value: 0.3, unit: N m s/rad, range: [0.0, 3.7], source: "below the bristles' critical damping 2 sqrt(sigma0 I) with the bare pulley"}

tendon:
  stiffness_n_m: {value: 2.659e+05, unit: N/m, range: [5.0e+04, 2.0e+06], source: "cable and end fittings: no number (ref. C1 blames vibrations on elasticity); a 2 mm steel rope of 0.2 m is 1.6e6 N/m, clevis play and the muscle's end caps lower it; calibrated within the range by pamtwin calibrate (docs/experiments.md)"}
  damping_n_s_m: {value: 20.0, unit: N s/m, range: [0.0, 200.0], source: "structural damping of the attachment: gap; a few % of critical with the arm's reflected mass"}

sensors:
  pressure_time_constant_s: {value: 0.0014, unit: s, range: [0.001, 0.002], source: "SPAU-P10R rise time 3 ms (ref. P1, DS) as a first-order lag (10-90 % = 2.2 tau)"}

sim:
  physics_dt_s: {value: 0.0005, unit: s, source: "2 physics steps per control period, chosen by measurement: Euler at 0.5 ms errs 0.014 deg against RK4 at 0.1 ms on open-loop-steps with every component on (docs/experiments.md, integrator table)"}
  control_dt_s: {value: 0.001, unit: s, source: "1 kHz loop (paper, xPC Target)"}
  integrator: euler
  kernel: native   # the PAM physics in C (pamtwin.twin.native, built at first use; the Python kernel where no C compiler is found); python: the reference, pinned to it bit for bit

muscles:
  muscle_1:
    pressure_offset_pa: {value: 0.0, unit: Pa, range: [-15000.0, 15000.0], source: "SPAU-P10R accuracy +/-1.5 % of its 10 bar span (ref. P1, DS): the sensor's offset, unknown in sign"}
    force_gain: {value: 1.0, unit: "-", range: [0.95, 1.05], source: "muscle-to-muscle spread of the force law: no Festo number (gap); bounded by the map fit's 12.6 N RMS at the operating force (about 3 %), rounded up"}
    force_length_offset_m: {value: 0.0, unit: m, range: [-0.002, 0.002], source: "length tolerance of the muscle and its fittings against the law: gap; bounded at about 0.5 % of the 450 mm length"}
  muscle_2:
    pressure_offset_pa: {value: 0.0, unit: Pa, range: [-15000.0, 15000.0], source: "as muscle_1's sensor"}
    force_gain: {value: 1.0, unit: "-", range: [0.95, 1.05], source: "as muscle_1's"}
    force_length_offset_m: {value: 0.0, unit: m, range: [-0.002, 0.002], source: "as muscle_1's"}
