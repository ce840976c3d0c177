"""Rigid-body lumping of the rotating arm: arm + pulley (+ a point payload) about the hinge."""
from __future__ import annotations

from typing import NamedTuple


class LumpedArm(NamedTuple):
    """Mass, hinge-to-centre-of-mass distance and inertia about the hinge of the moving parts."""
    mass_kg: float
    com_distance_m: float
    hinge_inertia_kg_m2: float


def lumped_arm(arm_mass_kg: float, arm_com_m: float, arm_inertia_kg_m2: float, pulley_mass_kg: float,
               pulley_radius_m: float, payload_kg: float = 0.0, payload_distance_m: float = 0.0) -> LumpedArm:
    """Lump the arm (inertia about the hinge), the pulley (solid disc on the hinge) and a point payload.

    ``M = m_arm + m_pulley + m_load``, ``d = (m_arm d_arm + m_load d_load) / M``,
    ``I = I_arm + m_pulley R^2 / 2 + m_load d_load^2``: the ``I``, ``M``, ``d``
    of the arm dynamics (eq. (38)-(39)).
    """
    mass = arm_mass_kg + pulley_mass_kg + payload_kg
    moment = arm_mass_kg * arm_com_m + payload_kg * payload_distance_m
    inertia = arm_inertia_kg_m2 + 0.5 * pulley_mass_kg * pulley_radius_m * pulley_radius_m + payload_kg * payload_distance_m ** 2
    return LumpedArm(mass, moment / mass, inertia)


def inertia_about_com(hinge_inertia_kg_m2: float, mass_kg: float, com_distance_m: float) -> float:
    """Parallel-axis theorem: the inertia about the centre of mass, ``I_hinge - M d^2``, kg m^2."""
    return hinge_inertia_kg_m2 - mass_kg * com_distance_m * com_distance_m
