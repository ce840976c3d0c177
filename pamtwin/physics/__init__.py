"""Pure physics of the PAM testbed: volume, force, valve flow and gas laws.

Every function here is plain Python/numpy, free of MuJoCo, so that tests and
tools can evaluate the same equations the twin integrates.  Paper equation
numbers refer to Chikh et al., ACC 2010 (``eq. (3)`` etc.).

Symbols: ``s`` muscle length (m), ``p`` absolute pressure (Pa), ``u`` valve
voltage (V), ``q`` mass flow into the muscle (kg/s).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

#: ISO 8778 standard reference atmosphere for ANR flow rates.
RHO_ANR_KG_M3 = 1.185
T_ANR_K = 293.15


def polyval_asc(coeffs: Sequence[float], x):
    """Evaluate ``sum coeffs[i] * x**i`` by Horner's rule (ascending powers)."""
    acc = 0.0 * x
    for c in reversed(coeffs):
        acc = acc * x + c
    return acc


#: Pressure ratio above which the flow is taken as laminar (linear in the pressure
#: difference), as in ISO 6358-3 and Simscape's pneumatic orifices.  The pure
#: subsonic law has an infinite slope at zero pressure difference, which an
#: explicit integrator turns into chatter around the port pressure.
LAMINAR_RATIO = 0.999


def iso6358_mass_flow(p_up_pa, p_down_pa, conductance_m3_s_pa, critical_ratio, temperature_k=T_ANR_K,
                      laminar_ratio=LAMINAR_RATIO):
    """ISO 6358 mass flow through a restriction from ``p_up`` to ``p_down``, kg/s.

    Parameters
    ----------
    p_up_pa, p_down_pa : float or array. Absolute upstream/downstream pressure, Pa.
        Only ``p_up >= p_down`` is meaningful; the flow is 0 at equality.
    conductance_m3_s_pa : float. Sonic conductance C, m^3/(s Pa).
    critical_ratio : float. Critical pressure ratio b (0 < b < 1).
    temperature_k : float. Upstream stagnation temperature, K.

    Notes
    -----
    ``q = C rho0 p_up sqrt(T0/T_up)`` when choked (``p_down/p_up <= b``), times
    ``sqrt(1 - ((r - b)/(1 - b))**2)`` when subsonic, with ``r = p_down/p_up``,
    and linear in ``1 - r`` above ``laminar_ratio`` (continuous there).
    """
    ratio = np.clip(np.asarray(p_down_pa, float) / np.asarray(p_up_pa, float), 0.0, 1.0)
    x_lam = (laminar_ratio - critical_ratio) / (1.0 - critical_ratio)
    f_lam = math.sqrt(1.0 - x_lam * x_lam)
    x = (ratio - critical_ratio) / (1.0 - critical_ratio)
    sub = np.sqrt(np.clip(1.0 - x * x, 0.0, 1.0))
    f = np.where(ratio <= critical_ratio, 1.0, np.where(ratio < laminar_ratio, sub, f_lam * (1.0 - ratio) / (1.0 - laminar_ratio)))
    return conductance_m3_s_pa * RHO_ANR_KG_M3 * np.asarray(p_up_pa, float) * math.sqrt(T_ANR_K / temperature_k) * f


def _iso_scalar(p_up, p_down, c, b, sqrt_t):
    return float(iso6358_mass_flow(p_up, p_down, c, b, T_ANR_K / sqrt_t ** 2))


def valve_flow_iso(u_v, p_pa, supply_pa, exhaust_pa, conductance_m3_s_pa, critical_ratio,
                   temperature_k=T_ANR_K, closed_v=5.0, span_v=5.0):
    """Mass flow into a muscle through a 5/3 proportional valve (ISO 6358 model), kg/s.

    The spool opening ``x = clip((u - closed_v) / span_v, -1, 1)`` scales the
    sonic conductance linearly: ``x > 0`` connects the muscle to supply,
    ``x < 0`` to exhaust.  Flow reverses when the muscle pressure is beyond the
    port it is connected to, so the pressure cannot be driven past either port.
    """
    x = min(1.0, max(-1.0, (u_v - closed_v) / span_v))
    if x == 0.0:
        return 0.0
    sqrt_t = math.sqrt(T_ANR_K / temperature_k)
    port = supply_pa if x > 0.0 else exhaust_pa
    c = abs(x) * conductance_m3_s_pa
    if p_pa < port:
        return _iso_scalar(port, p_pa, c, critical_ratio, sqrt_t)
    if p_pa > port:
        return -_iso_scalar(p_pa, port, c, critical_ratio, sqrt_t)
    return 0.0


def valve_flow_poly(u_v, p_pa, phi_coeffs, psi_coeffs, u_min_v=0.0, u_max_v=10.0):
    """Mass flow of the paper's identified valve model, eq. (5): ``q = phi(p) + psi(p) u``, kg/s."""
    u = min(u_max_v, max(u_min_v, u_v))
    return polyval_asc(phi_coeffs, p_pa) + polyval_asc(psi_coeffs, p_pa) * u


def pressure_rate(p_pa, q_kg_s, volume_m3, dvolume_ds_m2, sdot_m_s, gas_constant, temperature_k, gamma):
    """Pressure rate of a muscle, eq. (3): ``dp/dt = gamma/V (r T q - p dV/ds sdot)``, Pa/s."""
    return gamma / volume_m3 * (gas_constant * temperature_k * q_kg_s - p_pa * dvolume_ds_m2 * sdot_m_s)
