"""The pneumatic line between valve and muscle: tube volume, pipe flow, transport delay.

Isothermal pipe flow ``pa^2 - pb^2 = K q^n`` (pa at the valve end, pb at the
muscle): Hagen-Poiseuille, laminar, ``n = 1``; Blasius, turbulent,
``n = 7/4`` (friction factor ``0.3164 Re^-1/4``).  ``rt_j_kg`` is ``r T``, J/kg.
"""
from __future__ import annotations

import math


def tube_volume_m3(length_m: float, diameter_m: float) -> float:
    """Volume of a tube of inner diameter ``diameter_m``, m^3."""
    return math.pi * diameter_m ** 2 / 4.0 * length_m


def two_node_volumes(tube_volume: float) -> tuple[float, float]:
    """The pi model of the two-node line: (volume joined to the muscle, volume of the valve-end node), m^3."""
    return tube_volume / 2, tube_volume / 2


def laminar_flow_coefficient(length_m: float, diameter_m: float, viscosity_pa_s: float, rt_j_kg: float) -> float:
    """``K_lam`` of ``pa^2 - pb^2 = K_lam q`` (Hagen-Poiseuille), Pa^2 s/kg; 0 for no tube."""
    if not length_m > 0:
        return 0.0
    return 256.0 * viscosity_pa_s * length_m * rt_j_kg / (math.pi * diameter_m ** 4)


def turbulent_flow_coefficient(length_m: float, diameter_m: float, viscosity_pa_s: float, rt_j_kg: float) -> float:
    """``K_turb`` of ``pa^2 - pb^2 = K_turb q^(7/4)`` (Blasius), SI; 0 for no tube."""
    if not length_m > 0:
        return 0.0
    area = math.pi * diameter_m * diameter_m / 4
    return 0.3164 * (math.pi * diameter_m * viscosity_pa_s / 4) ** 0.25 * length_m * rt_j_kg / (diameter_m * area * area)


def tube_mass_flow(pa_pa: float, pb_pa: float, k_lam: float, k_turb: float) -> float:
    """Mass flow through the tube from the valve end (``pa``) to the muscle (``pb``), kg/s.

    The smaller of the laminar and the turbulent flow for the same
    ``|pa^2 - pb^2|`` (the two meet near Re = 1190), signed by the pressure
    difference.  Inertia of the gas column and choking at the tube's end are
    neglected.
    """
    dp2 = pa_pa * pa_pa - pb_pa * pb_pa
    if dp2 == 0.0:
        return 0.0
    x = abs(dp2)
    q = min(x / k_lam, (x / k_turb) ** (4.0 / 7.0))
    return q if dp2 > 0 else -q


def transport_delay_s(length_m: float, sound_speed_m_s: float) -> float:
    """Transport delay of a command through the tube, ``L / c``, s (the lumped line)."""
    return length_m / sound_speed_m_s
