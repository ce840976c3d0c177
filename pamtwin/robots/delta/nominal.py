"""The controllers' nominal models of the Delta, from its parameter file: the lumped Delta and each axis's plant."""
from __future__ import annotations

from pamtwin.robots.delta.params import DeltaSetup
from pamtwin.run.closed_loop import nominal_plant


def delta_model(s: DeltaSetup, payload_kg: float = 0.0, elbow_share: float | None = None):
    """The lumped Delta (:class:`controllers.delta.DeltaModel`) of a parameter set: the pulley (solid disc)
    and the upper arm (uniform rod, ``m L^2 / 3``, D4's usage) about each axis; ``r`` from ``delta.lumped``."""
    from controllers.delta import DeltaModel
    d = s.delta
    ax = d.axis(0)
    la = d.geometry.upper_arm_m
    inertia = d.masses.pulley_kg * ax.pulley_radius_m ** 2 / 2 + d.masses.upper_arm_kg * la * la / 3
    return DeltaModel(geometry=d.kinematics(), axis_inertia_kg_m2=inertia, upper_arm_kg=d.masses.upper_arm_kg,
                      elbow_kg=d.masses.elbow_kg, forearm_pair_kg=2 * d.masses.forearm_rod_kg,
                      plate_kg=d.masses.plate_kg, payload_kg=payload_kg,
                      elbow_share=d.lumped.elbow_share if elbow_share is None else elbow_share,
                      viscous_nm_s_rad=ax.viscous_friction_nm_s_rad, gravity_m_s2=s.params.arm.gravity_m_s2)


def axis_plants(s: DeltaSetup) -> list:
    """Each axis's :class:`controllers.NominalPlant`: the testbed's muscle, valve and gas laws on the axis's
    pulley (its inertia terms are not used by the Delta controllers)."""
    return [nominal_plant(s.params) for _ in range(3)]
