# The 2-DOF arm on the bench profile: its geometry and nominal mechanics are
# those of ideal.yaml; its muscles, valves, lines and sensors the testbed
# bench's (the same MAS-20 muscles and MPYE valves).
base_file: ideal.yaml
physics_file: ../../testbed/params/bench.yaml
