# pamtwin parameters for fitting the public pneusim-antagonistic-pam recording
# (docs/hardware-data.md, "pneusim-antagonistic-pam"): models/testbed/params/bench.yaml with the
# bench's optional non-idealities switched on at start values, each with the
# range a fit may search, stated for THAT joint, not for our bench.
#
# Why not models/testbed-bench.yaml's ranges: the recording is another joint
# (6.875 mm attachment radius, an unknown muscle, the external motor's drive on
# the shaft).  The twin stands in for it on our 60 mm pulley, so a force at the
# twin's muscle is the real joint torque / 0.06 m and a muscle length change is
# the real angle x 0.06 m: the braid's Dahl slope at the twin's muscle is the
# real one x (6.875/60)^2 = 1/76, which puts it under the bench range's floor
# (2e4 N/m).  The joint's friction includes the motor drive's, well above a
# bare ball bearing's (the bench range stops at 0.05 N m; a plain fit of
# Coulomb friction here gives 0.30 N m).  The ranges below bound those numbers
# by the recording itself: the torque is +/-1 N m (+/-17 N at the twin's
# muscles), so no friction term may exceed it.
# Gravity is off: the recording's joint carries no arm.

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
    value: [0.224702281284, -2.512870117725, 10.779662237374, -21.728333396164, 19.684778135003, -5.610052397697]
    unit: "N/Pa, s in m"
    source: >-
      models/testbed/params/bench.yaml's eq. (6) c0..c5 times 0.173, the force scale the engine-friction fit of this
      recording finds (docs/hardware-data.md): the start of every fit from this file; a stand-in for the
      recorded joint's stiffness on our geometry, not a measured force law
  friction_n: {value: 0.01, unit: N, range: [0.01, 17.0], source: "start at the floor (about off); Dahl limit at 0 bar gauge, bounded by the recording's torque at the twin's muscle (1 N m / 0.06 m)"}
  friction_n_per_pa: {value: 0.0, unit: N/Pa, range: [0.0, 4.6e-05], source: "start 0 (off); the limit's growth with pressure, bounded so that the limit at the recording's 3.65 bar gauge stays under 17 N"}
  friction_stiffness_n_m: {value: 5000.0, unit: N/m, range: [100.0, 1.0e+06], source: "start; the bench range's 2e4-1e6 N/m moved to the twin's 60 mm stand-in (x 1/76, see the head) gives the floor ~260 N/m, rounded down"}
  damping_n_s_m: {value: 0.0, unit: N s/m, range: [0.0, 3000.0], source: "start 0 (off); the bench file's bound (Reynolds et al. 2003)"}

valve:
  model: iso6358
  supply_pa: {value: 701325.0, unit: Pa, source: "6 bar gauge supply (MPYE-5 rated 0-10 bar)"}
  sonic_conductance_m3_s_pa:
    value: 2.75298e-08
    unit: m^3/(s Pa)
    source: "ISO 6358 C from the datasheet standard nominal flow 700 l/min (7 -> 6 bar abs) with b = 0.30; tools/derive_params.py"
  critical_pressure_ratio: {value: 0.30, unit: "-", source: "typical of spool valves (Festo publishes b ~ 0.2-0.4); not in the MPYE datasheet"}
  closed_voltage_v: {value: 5.0, unit: V, source: "MPYE-5 datasheet: mid position at 5 V"}
  max_voltage_v: {value: 10.0, unit: V, source: "MPYE-5 datasheet: 0-10 V set-point input"}
  phi_coeffs:
    value: [-0.00951747531, -1.1280522440000001e-08, -2.0833116525e-13, 9.976913235e-19, -1.742220321e-24, 1.0897633105e-30]
    unit: "kg/s, p in Pa"
    source: "eq. (5) phi(p): least squares on the ISO 6358 model over u 0-10 V, p p0-ps, with phi = -5 psi (closed at 5 V); rms 3.7e-3 kg/s"
  psi_coeffs:
    value: [0.001903495062, 2.256104488e-09, 4.166623305e-14, -1.995382647e-19, 3.484440642e-25, -2.179526621e-31]
    unit: "kg/(s V), p in Pa"
    source: "eq. (5) psi(p): same fit"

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
  pulley_mass_kg: {value: 5.3, unit: kg, source: "solid steel pulley of the drawn size, R 60 mm x 60 mm (7850 kg/m^3); calibrated: the no-arm experiments (Figs. 7, 9) need a rotating inertia near 1e-2 kg m^2 to match the paper (docs/experiments.md)"}
  arm_mass_kg: {value: 0.8, unit: kg, source: "aluminium link 0.35 m, estimate"}
  arm_length_m: {value: 0.35, unit: m, source: "estimate from Fig. 1"}
  arm_com_m: {value: 0.175, unit: m, source: "uniform link: half its length"}
  arm_inertia_kg_m2: {value: 0.0327, unit: kg m^2, source: "uniform link about the hinge, m L^2/3"}
  payload_kg: {value: 0.0, unit: kg, source: "no payload; Fig. 12 adds 1 and 5 kg"}
  payload_distance_m: {value: 0.35, unit: m, source: "at the arm tip"}
  viscous_friction_nm_s_rad: {value: 0.3, unit: N m s/rad, range: [0.0, 3.0], source: "start: the engine-friction fit of this recording (0.32); bounded: 3 N m s/rad gives the full 1 N m at 0.33 rad/s, 3x the recording's peak speed"}
  coulomb_friction_nm: {value: 0.3, unit: N m, range: [0.01, 1.0], source: "start: the engine-friction fit of this recording (0.30); bounded by the recording's +/-1 N m torque"}
  angle_limit_rad: {value: 0.698, unit: rad, source: "mechanical stops at +/-40 deg"}
  gravity_m_s2: {value: 0.0, unit: m/s^2, source: "the recorded joint carries no arm (PROVENANCE.md)"}
  friction_model: lugre
  stiction_nm: {value: 0.35, unit: N m, range: [0.01, 1.0], source: "start 1.15 x coulomb; bounded by the recording's +/-1 N m torque"}
  stribeck_velocity_rad_s: {value: 0.01, unit: rad/s, range: [0.001, 0.5], source: "start at LuGre's usual order (Canudas de Wit et al. 1995); the recording's speeds reach 0.1 rad/s"}
  bristle_stiffness_nm_rad: {value: 50.0, unit: N m/rad, range: [2.0, 5000.0], source: "start: 1 N m over 1 deg of pre-sliding; the gap is bounded by 0.1 mrad to 0.5 rad at 1 N m"}
  bristle_damping_nm_s_rad: {value: 0.1, unit: N m s/rad, range: [0.0, 5.0], source: "start; gap, bounded well under the bristles' critical damping with the pulley"}

tendon:
  stiffness_n_m: {value: 0.0, unit: N/m, source: "rigid at the start; fit with --set tendon.stiffness_n_m=... (a base value is the scale's unit)"}
  damping_n_s_m: {value: 0.0, unit: N s/m, source: "rigid"}

sim:
  physics_dt_s: {value: 0.0005, unit: s, source: "2 physics steps per control period"}
  control_dt_s: {value: 0.001, unit: s, source: "1 kHz loop (paper, xPC Target)"}
  integrator: euler

# The recording's angle zero is its encoder's, not necessarily where the two
# muscles balance (its sign conventions and zero are not documented,
# PROVENANCE.md): each muscle's length offset may move the twin's balance by up
# to 5 mm at the 60 mm pulley (about 5 deg, the recording's whole half-range).
muscles:
  muscle_1:
    length_offset_m: {value: 0.0, unit: m, range: [-0.005, 0.005], source: "start 0; the balance angle and the pretension of the recorded joint (see above)"}
  muscle_2:
    length_offset_m: {value: 0.0, unit: m, range: [-0.005, 0.005], source: "start 0; as muscle_1"}
