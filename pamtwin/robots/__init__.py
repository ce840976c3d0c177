"""What a robot of the package needs that cannot be data: one module per robot, named by its ``robot.yaml``'s ``code``.

A module here gives the controller's nominal model of the robot's mechanics:
``nominal_model(mechanics, gravity_m_s2, payload_kg)`` returns an object with
``inverse_dynamics(theta, thetadot, thetaddot)`` (the computed torque of
:class:`controllers.joints.JointCascade`), ``arm_inertia_kg_m2`` and
``gravity_torque_nm(theta)``, and ``with_payload(kg)``.
"""
