# The 2-DOF arm's parameters.  Its muscles, valves, gas and line are the
# testbed's ideal profile (physics_file); `arm` says what its two pulleys share
# (the MJCF's geometry: R 50 mm, each muscle 0.405 m at its joint's zero);
# `mechanics` is the controller's own nominal model of the two links (its
# computed torque), written from the same drawing as arm2.xml's inertials.
physics_file: ../../testbed/params/ideal.yaml
arm:
  pulley_radius_m: {value: 0.05, unit: m, source: "arm2.xml: the pulleys' radius"}
  length_at_zero_m: {value: 0.405, unit: m, source: "arm2.xml: each muscle at its joint's zero (10 % pre-contraction)"}
  angle_limit_rad: {value: 0.84, unit: rad, source: "arm2.xml: the joints' range, within the muscles' 0.363-0.447 m"}
muscles:
  shoulder_a: {}
  shoulder_b: {}
  elbow_a: {}
  elbow_b: {}
mechanics:
  upper_arm_m: 0.40          # shoulder to elbow
  upper_mass_kg: 1.6871      # shoulder pulley 1.2723 + bar 0.4147
  upper_com_m: 0.04916       # from the shoulder, along the link
  upper_inertia_kg_m2: 0.019631   # about its centre of mass
  fore_mass_kg: 1.5834       # elbow pulley 1.2723 + bar 0.3110
  fore_com_m: 0.02947        # from the elbow
  fore_inertia_kg_m2: 0.009547
  tip_m: 0.30                # elbow to the payload
  viscous_nm_s_rad: 0.05     # the joints' damping in arm2.xml
