"""Feedback linearization of the muscle pressure dynamics and inverse valve.

Notes
-----
Eq. (7) of Chikh et al. (2010) gives the pressure dynamics of one muscle with
the mass flow ``q`` as input::

    dp/dt = gamma r T / V(s) * q - gamma / V(s) * dV/ds * sdot * p      (7)

Choosing (eq. 8)::

    q = V / (gamma r T) * (v + gamma / V * dV/ds * sdot * p)            (8)

turns it into the integrator ``dp/dt = v`` (eq. 9).  The valve model (eq. 5)
``q = phi(p) + psi(p) u`` is then inverted, ``u = (q - phi(p)) / psi(p)``,
and the voltage saturated to ``[u_min_v, u_max_v]`` (0..10 V).

Behaviour near ``psi(p) = 0``: the valve gain is physically positive (more
voltage, more inflow).  The inversion uses ``psi_eff = max(psi(p),
psi_floor_kg_s_v)``; values below the floor (including zero or negative
fitted values, which would flip the sign of the law) are replaced by the
floor.  The law therefore stays continuous in ``p`` and, where the fitted
gain vanishes, it commands a large voltage of the sign of ``q - phi(p)``
that the saturation turns into fully open (0 V or 10 V).

Valve-centre compensation (a departure from the paper, ``centre_compensation``):
eq. (5) is linear in ``u``, so its inverse asks for the opening
``x = (u - u_c) / (u_max - u_c)`` (``u_c`` the closed set-point, where the
curve's opening is 0); a real MPYE's opening is soft around the centre
(Festo's flow-versus-set-point curve: 0.2 % of the flow at 5.21 V), which
divides the pressure loops' gain near rest by up to 20.  With the datasheet
curve in the nominal model, the compensated voltage is the set-point at which
the curve gives that opening, ``u' = curve^-1(x)`` (piecewise-linear, exact
on the curve's points).  docs/experiments.md gives the measured reason.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from .errors import config_error
from .nominal import NominalPlant

__all__ = [
    "mass_flow_for_rate_kg_s",
    "inverse_valve_v",
    "FeedbackLinearization",
]


def mass_flow_for_rate_kg_s(nominal: NominalPlant, v_pa_s, p_pa, s_m, sdot_m_s):
    """Mass flow that produces the desired pressure rate (eq. 8).

    Parameters
    ----------
    nominal : NominalPlant
        Nominal model (volume law, gas constants).
    v_pa_s : float or array
        Desired pressure rate ``dp/dt``, Pa/s.
    p_pa : float or array
        Absolute chamber pressure, Pa.
    s_m : float or array
        Muscle length, m.
    sdot_m_s : float or array
        Muscle length rate, m/s.

    Returns
    -------
    float or ndarray
        Mass flow ``q`` in kg/s.

    Notes
    -----
    ``q = V/(gamma r T) (v + gamma/V dV/ds sdot p)``, eq. (8); with ``V``
    including the dead volume ``extra_volume_m3``.
    """
    vol = nominal.volume_m3(s_m)
    g = nominal.gamma
    rt = nominal.gas_constant_j_kg_k * nominal.temperature_k
    v = float(v_pa_s) if isinstance(v_pa_s, (int, float)) else np.asarray(v_pa_s, dtype=float)
    return vol / (g * rt) * (v + g / vol * nominal.dvolume_ds_m2(s_m) * sdot_m_s * p_pa)


def inverse_valve_v(
    nominal: NominalPlant,
    q_kg_s,
    p_pa,
    u_min_v: float = 0.0,
    u_max_v: float = 10.0,
    psi_floor_kg_s_v: float = 1e-7,
):
    """Valve voltage that gives mass flow ``q`` at pressure ``p`` (inverse of eq. 5).

    Parameters
    ----------
    nominal : NominalPlant
        Nominal valve law ``q = phi(p) + psi(p) u``.
    q_kg_s : float or array
        Desired mass flow into the muscle, kg/s.
    p_pa : float or array
        Absolute chamber pressure, Pa.
    u_min_v, u_max_v : float
        Voltage saturation, V (0 and 10 V for the MPYE valve).
    psi_floor_kg_s_v : float
        Lower bound used for ``psi(p)`` in the division, kg/s/V.

    Returns
    -------
    float or ndarray
        Valve voltage in V, inside ``[u_min_v, u_max_v]``.

    Notes
    -----
    ``u = (q - phi(p)) / max(psi(p), psi_floor)``, clipped; see the module
    docstring for the behaviour where ``psi`` vanishes.
    """
    if isinstance(q_kg_s, (int, float)) and isinstance(p_pa, (int, float)):   # the 1 kHz path: floats only
        psi = max(nominal.valve_psi_kg_s_v(p_pa), psi_floor_kg_s_v)
        u = (q_kg_s - nominal.valve_phi_kg_s(p_pa)) / psi
        return min(u_max_v, max(u_min_v, u))
    psi = np.maximum(nominal.valve_psi_kg_s_v(p_pa), psi_floor_kg_s_v)
    u = (np.asarray(q_kg_s, dtype=float) - nominal.valve_phi_kg_s(p_pa)) / psi
    u = np.clip(u, u_min_v, u_max_v)
    return float(u) if np.ndim(u) == 0 else u


class FeedbackLinearization:
    """Static map desired pressure rate -> valve voltage for one muscle.

    Parameters
    ----------
    nominal : NominalPlant
        Nominal model.
    u_min_v, u_max_v : float, optional
        Voltage saturation in V (default 0 .. 10 V).
    psi_floor_kg_s_v : float, optional
        Floor on the valve gain used by the inversion, kg/s/V (1e-7).

    Notes
    -----
    Composition of eq. (8) and the inverse of eq. (5).  The object is
    stateless; ``reset`` exists for interface uniformity.
    """

    def __init__(
        self,
        nominal: NominalPlant,
        u_min_v: float = 0.0,
        u_max_v: float = 10.0,
        psi_floor_kg_s_v: float = 1e-7,
        centre_compensation: bool = False,
    ) -> None:
        if not (math.isfinite(u_min_v) and math.isfinite(u_max_v) and u_min_v < u_max_v):
            raise config_error("u_min_v/u_max_v", (u_min_v, u_max_v), "finite values with u_min_v < u_max_v")
        if not (math.isfinite(psi_floor_kg_s_v) and psi_floor_kg_s_v > 0):
            raise config_error("psi_floor_kg_s_v", psi_floor_kg_s_v, "a finite number > 0")
        self.nominal = nominal
        self.u_min_v = float(u_min_v)
        self.u_max_v = float(u_max_v)
        self.psi_floor_kg_s_v = float(psi_floor_kg_s_v)
        self._vc = tuple(reversed(nominal.volume_coeffs))
        self._dvc = tuple(reversed(nominal.dvolume_coeffs))
        self._phi = tuple(reversed(nominal.valve_phi_coeffs))
        self._psi = tuple(reversed(nominal.valve_psi_coeffs))
        self._extra = nominal.extra_volume_m3
        self._gamma = nominal.gamma
        self._inv_grt = 1.0 / (nominal.gamma * nominal.gas_constant_j_kg_k * nominal.temperature_k)
        # the inverse of the datasheet's opening curve (module docstring), where asked for and known
        self.centre_compensation = bool(centre_compensation and nominal.valve_curve_v)
        if self.centre_compensation:
            cv, cx = nominal.valve_curve_v, nominal.valve_curve_opening
            self.centre_v = float(np.interp(0.0, cx, cv))
            self.curve_opening, self.curve_v = cx, cv
            self._curve_slope = tuple((v1 - v0) / (x1 - x0) for v0, v1, x0, x1 in zip(cv, cv[1:], cx, cx[1:]))

    def reset(self) -> None:
        """Reset (no internal state)."""

    def mass_flow_kg_s(self, v_pa_s, p_pa, s_m, sdot_m_s):
        """Mass flow of eq. (8) in kg/s; see :func:`mass_flow_for_rate_kg_s`."""
        return mass_flow_for_rate_kg_s(self.nominal, v_pa_s, p_pa, s_m, sdot_m_s)

    def step(self, v_pa_s: float, p_pa: float, s_m: float, sdot_m_s: float) -> float:
        """Valve voltage in V realising the pressure rate ``v_pa_s`` (Pa/s).

        Parameters
        ----------
        v_pa_s : float
            Desired pressure rate, Pa/s.
        p_pa : float
            Absolute measured pressure, Pa.
        s_m : float
            Muscle length, m.
        sdot_m_s : float
            Muscle length rate, m/s.
        """
        # eqs. (8) and the inverse of (5), inlined in floats for the 1 kHz loop (same as
        # inverse_valve_v(mass_flow_for_rate_kg_s(...)), which the tests check it against)
        vol = dv = 0.0
        for c in self._vc:
            vol = vol * s_m + c
        for c in self._dvc:
            dv = dv * s_m + c
        vol += self._extra
        q = vol * self._inv_grt * (v_pa_s + self._gamma / vol * dv * sdot_m_s * p_pa)
        phi = psi = 0.0
        for c in self._phi:
            phi = phi * p_pa + c
        for c in self._psi:
            psi = psi * p_pa + c
        if psi < self.psi_floor_kg_s_v:
            psi = self.psi_floor_kg_s_v
        u = (q - phi) / psi
        u = self.u_max_v if u > self.u_max_v else (self.u_min_v if u < self.u_min_v else u)
        if self.centre_compensation:
            u = self.compensate(u)
        return u

    def compensate(self, u_v: float) -> float:
        """The set-point at which the datasheet curve opens as eq. (5)'s linear valve would at ``u_v``."""
        c = self.centre_v
        x = (u_v - c) / ((self.u_max_v - c) if u_v >= c else (c - self.u_min_v))
        cx = self.curve_opening
        i = bisect.bisect_right(cx, x) - 1
        i = 0 if i < 0 else (len(cx) - 2 if i > len(cx) - 2 else i)
        return self.curve_v[i] + (x - cx[i]) * self._curve_slope[i]
