"""The muscle: volume, eq. (4); force, eq. (6); the polytropic gas content the twin integrates.

Symbols: ``s`` muscle length (m), ``p`` absolute pressure (Pa), ``theta``
polytropic gas content (Pa), ``V`` volume of the muscle and the gas space
joined to it (m^3).
"""
from __future__ import annotations

import math

from typing import Sequence

import numpy as np

from pamtwin.physics.poly import polyder_asc, polyval_asc


def volume_m3(s_m, volume_coeffs: Sequence[float], extra_m3: float = 0.0):
    """Volume of eq. (4), ``V(s) = sum b_i s^i``, plus a dead volume ``extra_m3`` (tube, fittings), m^3."""
    return polyval_asc(volume_coeffs, s_m) + extra_m3


def volume_slope_m2(s_m, volume_coeffs: Sequence[float]):
    """``dV/ds`` of eq. (4), m^2 (the dead volume does not depend on ``s``)."""
    return polyval_asc(polyder_asc(volume_coeffs), s_m)


def force_gain_m2(s_m, force_coeffs: Sequence[float]):
    """Force per gauge pressure of eq. (6), ``g(s) = sum c_i s^i``, N/Pa (= m^2)."""
    return polyval_asc(force_coeffs, s_m)


def force_gain_slope_m(s_m, force_coeffs: Sequence[float]):
    """``dg/ds`` of eq. (6), N/(Pa m): times the gauge pressure, the muscle's stiffness ``dF/ds``."""
    return polyval_asc(polyder_asc(force_coeffs), s_m)


def force_n(p_pa, s_m, atmospheric_pa: float, force_coeffs: Sequence[float]):
    """Muscle force of eq. (6), ``F = (p - p0) g(s)``, N, as the fitted law gives it (any sign)."""
    return (p_pa - atmospheric_pa) * force_gain_m2(s_m, force_coeffs)


def shifted_coeffs(coeffs: Sequence[float], offset_m: float, gain: float = 1.0) -> tuple[float, ...]:
    """Ascending coefficients of ``gain * c(s - offset_m)`` (a muscle whose law sits ``offset_m`` longer)."""
    out = [0.0] * len(coeffs)
    for i, c in enumerate(coeffs):          # c (s - d)^i = c sum_j binom(i, j) s^j (-d)^(i - j)
        for j in range(i + 1):
            out[j] += c * math.comb(i, j) * (-offset_m) ** (i - j)
    return tuple(gain * x for x in out)


def map_force_n(p_pa, s_m, atmospheric_pa: float, pressure_coeffs: Sequence[float], offset_coeffs: Sequence[float]):
    """The bench twin's muscle force, fitted to a measured force map: ``(p - p0) G(s) + H(s)``, N (any sign).

    Richer than eq. (6): ``H`` gives the pressure a muscle needs before it
    pulls at all at a contraction (the map's zeros), and ``G`` its own
    stiffness; ``tools/force_map_fit.py`` fits both to the DMSP-20 map of
    Martens & Boblan (2017).  A muscle's tolerances enter through
    :func:`shifted_coeffs` (a force gain and a length offset).
    """
    return (p_pa - atmospheric_pa) * polyval_asc(pressure_coeffs, s_m) + polyval_asc(offset_coeffs, s_m)


def map_stiffness_n_m(p_pa, s_m, atmospheric_pa: float, pressure_coeffs: Sequence[float],
                      offset_coeffs: Sequence[float]):
    """``dF/ds`` of :func:`map_force_n`, N/m."""
    return ((p_pa - atmospheric_pa) * polyval_asc(polyder_asc(pressure_coeffs), s_m)
            + polyval_asc(polyder_asc(offset_coeffs), s_m))


def tension_n(p_pa, s_m, atmospheric_pa: float, force_coeffs: Sequence[float]):
    """Tension of the muscle, eq. (6) limited to ``F >= 0`` (a muscle pulls, never pushes), N.

    A force that is not > 0 (negative, or NaN) gives 0, for floats and arrays alike.
    """
    f = force_n(p_pa, s_m, atmospheric_pa, force_coeffs)
    if isinstance(f, float):
        return f if f > 0.0 else 0.0
    return np.where(f > 0.0, f, 0.0)


def content_pa(p_pa, volume_m3_, reference_volume_m3: float, gamma: float):
    """Polytropic gas content ``theta = p (V / V_ref)^gamma``, Pa: constant while no gas flows.

    ``V_ref`` is the volume at rest length (muscle plus joined tube), where
    ``theta`` equals the pressure.
    """
    return p_pa * (volume_m3_ / reference_volume_m3) ** gamma


def pressure_pa(theta_pa, volume_m3_, reference_volume_m3: float, gamma: float):
    """Pressure from the polytropic content, the inverse of :func:`content_pa`: ``p = theta (V_ref / V)^gamma``, Pa."""
    return theta_pa * (reference_volume_m3 / volume_m3_) ** gamma


def gas_mass_kg(theta_pa, reference_volume_m3: float, reference_pa: float, rt_j_kg: float, gamma: float):
    """Gas mass of a volume with polytropic content ``theta``, kg.

    ``m = rho_ref V_ref (theta / p_ref)^(1/gamma)`` with ``rho_ref = p_ref / (r T)``
    (``rt_j_kg`` is the product ``r T``): the polytropic law through the
    reference state ``(p_ref, V_ref)``.  For gamma = 1 it is exactly the
    ideal-gas mass ``p V / (r T)`` of eq. (2).
    """
    return reference_pa / rt_j_kg * reference_volume_m3 * (theta_pa / reference_pa) ** (1.0 / gamma)
