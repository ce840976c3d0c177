# The Delta on the bench profile: its geometry, masses and axes are those of
# ideal.yaml; its muscles, valves, lines and sensors are the testbed bench's
# (braid friction and damping, elastic attachment, MPYE spool lag, leakage,
# play and opening curve, sensor lag and offsets, the DMSP-20 force map),
# because they are the same MAS-20 muscles and MPYE valves.  Joint friction
# stays per joint in the MJCF (each axis's bearing, reference note B1).
base_file: ideal.yaml
physics_file: ../../testbed/params/bench.yaml
