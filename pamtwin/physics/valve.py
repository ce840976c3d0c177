"""The proportional valve: ISO 6358 flow with a laminar end, spool opening, and the paper's eq. (5).

Symbols: ``u`` valve voltage (V), ``p`` absolute pressure (Pa), ``q`` mass
flow into the muscle (kg/s).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from pamtwin.physics.poly import polyval_asc

#: ISO 8778 standard reference atmosphere for ANR flow rates.
RHO_ANR_KG_M3 = 1.185
T_ANR_K = 293.15

#: Pressure ratio above which the flow is taken as laminar (linear in the pressure
#: difference), as in ISO 6358-3 and Simscape's pneumatic orifices.  The pure
#: subsonic law has an infinite slope at zero pressure difference, which an
#: explicit integrator turns into chatter around the port pressure.
LAMINAR_RATIO = 0.999


def sonic_flow_constant(conductance_m3_s_pa: float, temperature_k: float = T_ANR_K) -> float:
    """Choked mass flow per Pa of upstream pressure, ``C rho0 sqrt(T0/T)``, kg/(s Pa) (ISO 6358)."""
    return conductance_m3_s_pa * RHO_ANR_KG_M3 * math.sqrt(T_ANR_K / temperature_k)


def laminar_end_factor(critical_ratio: float, laminar_ratio: float = LAMINAR_RATIO) -> float:
    """The subsonic flow factor ``sqrt(1 - ((r - b)/(1 - b))^2)`` at ``r = laminar_ratio``."""
    x_lam = (laminar_ratio - critical_ratio) / (1.0 - critical_ratio)
    return math.sqrt(1.0 - x_lam * x_lam)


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
    f_lam = laminar_end_factor(critical_ratio, laminar_ratio)
    x = (ratio - critical_ratio) / (1.0 - critical_ratio)
    sub = np.sqrt(np.clip(1.0 - x * x, 0.0, 1.0))
    f = np.where(ratio <= critical_ratio, 1.0, np.where(ratio < laminar_ratio, sub, f_lam * (1.0 - ratio) / (1.0 - laminar_ratio)))
    return sonic_flow_constant(conductance_m3_s_pa, temperature_k) * np.asarray(p_up_pa, float) * f


def saturate_voltage(u_v: float, u_min_v: float, u_max_v: float) -> float:
    """The valve's input range: ``u`` clipped to ``[u_min_v, u_max_v]``, V."""
    return min(u_max_v, max(u_min_v, u_v))


def spool_opening(u_v: float, closed_v: float = 5.0, span_v: float = 5.0) -> float:
    """Spool opening of a 5/3 proportional valve, ``x = clip((u - closed_v) / span_v, -1, 1)``.

    ``x > 0`` connects the muscle to supply, ``x < 0`` to exhaust, 0 is closed.
    """
    return min(1.0, max(-1.0, (u_v - closed_v) / span_v))


def curve_opening(u_v: float, curve_v: Sequence[float], curve_opening: Sequence[float]) -> float:
    """Spool opening read off a measured flow-versus-set-point curve, ``x`` in ``[-1, 1]``.

    ``curve_v`` (increasing, V) and ``curve_opening`` (the flow at each
    set-point as a signed fraction of the full flow) are interpolated
    linearly; outside the curve its end values hold.  The MPYE's curve
    (Festo catalogue, flow at 6 -> 5 bar against the set-point) has a soft
    centre: 0.2 % of the flow at 4.91 V where a linear opening gives 1.8 %.
    """
    return float(np.interp(u_v, curve_v, curve_opening))


def valve_flow_iso(u_v, p_pa, supply_pa, exhaust_pa, conductance_m3_s_pa, critical_ratio,
                   temperature_k=T_ANR_K, closed_v=5.0, span_v=5.0):
    """Mass flow into a muscle through a 5/3 proportional valve (ISO 6358 model), kg/s.

    The spool opening :func:`spool_opening` scales the sonic conductance
    linearly.  Flow reverses when the muscle pressure is beyond the port it
    is connected to, so the pressure cannot be driven past either port.
    """
    x = spool_opening(u_v, closed_v, span_v)
    if x == 0.0:
        return 0.0
    port = supply_pa if x > 0.0 else exhaust_pa
    c = abs(x) * conductance_m3_s_pa
    if p_pa < port:
        return float(iso6358_mass_flow(port, p_pa, c, critical_ratio, temperature_k))
    if p_pa > port:
        return -float(iso6358_mass_flow(p_pa, port, c, critical_ratio, temperature_k))
    return 0.0


def valve_flow_eq5(u_v, p_pa, phi_coeffs: Sequence[float], psi_coeffs: Sequence[float]):
    """The paper's identified valve model, eq. (5): ``q = phi(p) + psi(p) u``, kg/s (floats or arrays).

    ``phi`` and ``psi`` are polynomials in ``p`` with ascending coefficients;
    ``u`` is taken as given (see :func:`valve_flow_poly` for the valve's range).
    """
    return polyval_asc(phi_coeffs, p_pa) + polyval_asc(psi_coeffs, p_pa) * u_v


def valve_flow_poly(u_v, p_pa, phi_coeffs: Sequence[float], psi_coeffs: Sequence[float], u_min_v=0.0, u_max_v=10.0,
                    *, supply_pa: float, exhaust_pa: float) -> float:
    """Mass flow through the valve of eq. (5), kg/s: :func:`valve_flow_eq5` at ``u`` saturated to
    ``[u_min_v, u_max_v]``, with no outflow at or below ``exhaust_pa`` and no inflow at or above ``supply_pa``.

    Why the port limits: eq. (5) is a fit over the valve's working range and
    does not vanish at the ports (the testbed's fit still vents about 12 g/s
    at atmospheric pressure with the valve at 0 V), so a sustained exhaust
    command drives the muscle below the exhaust pressure and, in about 0.1 s,
    to a negative pressure.  The valve is a passive restriction: gas flows
    from the higher pressure to the lower, so it cannot take the muscle past
    the port it connects it to.  An outflow (``q < 0``) goes to the exhaust,
    an inflow (``q > 0``) comes from the supply; beyond a port eq. (5) is cut
    to 0 in the direction that would push further, and kept in the other.
    Eq. (5) has no reverse-flow branch (unlike :func:`valve_flow_iso` it is not
    told which port the spool opens), so the cut is the one statement of the
    port limit that adds no parameter; between the ports the law is eq. (5)
    unchanged, which is what the controller's nominal inverse assumes.  An
    explicit integrator can still step past a port by one step's flow, after
    which the pressure stays there (or moves back inside).
    """
    q = float(valve_flow_eq5(saturate_voltage(u_v, u_min_v, u_max_v), p_pa, phi_coeffs, psi_coeffs))
    if (q < 0.0 and p_pa <= exhaust_pa) or (q > 0.0 and p_pa >= supply_pa):
        return 0.0
    return q


def valve_flow_leaky(u_v, p_pa, supply_pa, exhaust_pa, conductance_m3_s_pa, critical_ratio, leak_m3_s_pa,
                     temperature_k=T_ANR_K, closed_v=5.0, span_v=5.0, u_max_v=10.0, opening_curve=None):
    """Mass flow into a muscle through a closed-centre 5/3 valve whose metering edges leak, kg/s.

    Both edges are ISO 6358 restrictions, the supply edge (port 1 to the
    work port) and the exhaust edge (work port to exhaust), each of
    conductance ``C max(+/-x, 0) + C_leak`` at the spool opening ``x`` of
    :func:`spool_opening` (``u`` saturated to ``[0, u_max_v]``).  With
    ``C_leak = 0`` it is :func:`valve_flow_iso`; at the centre (5 V) the two
    leaks hold the muscle at the pressure where they balance, as the
    MPYE's centre leakage (at most 30 l/min, Festo) does on the bench.
    ``opening_curve``: ``(volts, openings)`` of :func:`curve_opening` in
    place of the linear opening (``None``: linear).
    """
    u = saturate_voltage(u_v, 0.0, u_max_v)
    x = spool_opening(u, closed_v, span_v) if opening_curve is None else curve_opening(u, *opening_curve)
    q = 0.0
    for port, opening in ((supply_pa, max(x, 0.0)), (exhaust_pa, max(-x, 0.0))):
        c = opening * conductance_m3_s_pa + leak_m3_s_pa
        if c == 0.0 or p_pa == port:
            continue
        if p_pa < port:
            q += float(iso6358_mass_flow(port, p_pa, c, critical_ratio, temperature_k))
        else:
            q -= float(iso6358_mass_flow(p_pa, port, c, critical_ratio, temperature_k))
    return q
