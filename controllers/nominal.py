"""Nominal (model-based) description of the antagonistic PAM testbed.

The controllers of this package only ever use the *nominal* model below; the
MuJoCo twin (``pamtwin``) is the "real" plant.  All quantities are SI:
lengths in m, pressures in Pa (absolute unless stated), mass flow in kg/s,
valve voltages in V.

Notes
-----
Model equations of Chikh et al. (ACC 2010), Section II:

* eq. (3)  ``dp/dt = gamma / V(s) * (r T q_m(u, p) - p dV/ds * sdot)``
* eq. (4)  ``V(s) = sum_i b_i s^i`` (plus an optional dead volume)
* eq. (5)  ``q_m(u, p) = phi(p) + psi(p) u``
* eq. (6)  ``F(p, s) = (p - p0) sum_i c_i s^i``

Geometry convention (shared with ``pamtwin``): muscle 1 has length
``s1 = length_at_zero_m - R * angle`` and muscle 2 ``s2 = length_at_zero_m +
R * angle``; the joint torque is ``tau = R (F1 - F2)`` (positive raises the
angle) and gravity contributes ``-M g d cos(angle)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pamtwin.physics import gas, muscle, valve
from pamtwin.physics.poly import polyder_asc, polyval_asc

from .errors import config_error

__all__ = ["NominalPlant"]


def _num(x):
    """Floats pass through; anything else becomes a float array."""
    return float(x) if isinstance(x, (int, float)) else np.asarray(x, dtype=float)


def _check_coeffs(name: str, coeffs: object, max_len: int | None = None) -> tuple[float, ...]:
    try:
        values = tuple(float(c) for c in coeffs)  # type: ignore[union-attr]
    except TypeError as exc:  # not iterable
        raise config_error(name, coeffs, "a sequence of finite floats") from exc
    if len(values) == 0:
        raise config_error(name, coeffs, "at least one coefficient")
    if max_len is not None and len(values) > max_len:
        raise config_error(name, coeffs, f"at most {max_len} coefficients")
    if not all(math.isfinite(v) for v in values):
        raise config_error(name, coeffs, "finite coefficients only")
    return values


def _check_positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise config_error(name, value, "a finite number > 0")
    return v


@dataclass(frozen=True)
class NominalPlant:
    """Nominal model of the two-muscle arm used for controller synthesis.

    Parameters
    ----------
    volume_coeffs : tuple of float
        ``b0..b3`` of ``V(s) = sum b_i s^i`` in m^3 with ``s`` in m (eq. 4).
    force_coeffs : tuple of float
        ``c0..c5`` of ``F = (p - p0) sum c_i s^i`` in N, ``p`` in Pa (eq. 6).
    valve_phi_coeffs : tuple of float
        ``phi(p) = sum a_i p^i`` in kg/s, ``p`` in Pa absolute (eq. 5).
    valve_psi_coeffs : tuple of float
        ``psi(p) = sum a_i p^i`` in kg/s/V (eq. 5).
    supply_pa : float
        Absolute supply pressure, Pa.
    pulley_radius_m : float
        Pulley radius ``R``, m.
    length_at_zero_m : float
        Muscle length at angle 0, m.
    inertia_kg_m2 : float
        Inertia of the moving link about the joint, kg m^2.
    mass_kg : float
        Mass of the moving link, kg.
    com_distance_m : float
        Distance joint -> centre of mass ``d``, m.
    atmospheric_pa : float
        Atmospheric pressure ``p0``, Pa.
    gas_constant_j_kg_k : float
        Specific gas constant ``r`` of air, J/(kg K).
    temperature_k : float
        Air temperature ``T``, K.
    gamma : float
        Polytropic constant.
    gravity_m_s2 : float
        Gravity, m/s^2.
    extra_volume_m3 : float, optional
        Dead volume (tube, fittings) added to ``V(s)``, m^3 (0).
    valve_curve_v, valve_curve_opening : tuple of float, optional
        The valve's measured flow-versus-set-point curve (datasheet): set-points,
        V, and the signed opening at each; empty when the controller does not
        know it.  Used only by the valve-centre compensation of
        :class:`controllers.linearization.FeedbackLinearization`.

    Notes
    -----
    Equations (3)-(6) of the paper, evaluated by the laws of
    :mod:`pamtwin.physics` with this plant's own parameter values.  The gas
    and gravity constants have no defaults here: they come from a parameter
    set (``pamtwin.run.closed_loop.nominal_plant``) or, for tests,
    :meth:`example`, so there is no second set of default numbers.
    ``dvolume_coeffs`` (derived) holds the coefficients of ``dV/ds``.
    """

    volume_coeffs: tuple[float, ...]
    force_coeffs: tuple[float, ...]
    valve_phi_coeffs: tuple[float, ...]
    valve_psi_coeffs: tuple[float, ...]
    supply_pa: float
    pulley_radius_m: float
    length_at_zero_m: float
    inertia_kg_m2: float
    mass_kg: float
    com_distance_m: float
    atmospheric_pa: float
    gas_constant_j_kg_k: float
    temperature_k: float
    gamma: float
    gravity_m_s2: float
    extra_volume_m3: float = 0.0
    valve_curve_v: tuple[float, ...] = ()
    valve_curve_opening: tuple[float, ...] = ()
    dvolume_coeffs: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "volume_coeffs", _check_coeffs("volume_coeffs", self.volume_coeffs))
        object.__setattr__(self, "force_coeffs", _check_coeffs("force_coeffs", self.force_coeffs))
        object.__setattr__(
            self, "valve_phi_coeffs", _check_coeffs("valve_phi_coeffs", self.valve_phi_coeffs)
        )
        object.__setattr__(
            self, "valve_psi_coeffs", _check_coeffs("valve_psi_coeffs", self.valve_psi_coeffs)
        )
        for name in (
            "supply_pa",
            "pulley_radius_m",
            "length_at_zero_m",
            "inertia_kg_m2",
            "atmospheric_pa",
            "gas_constant_j_kg_k",
            "temperature_k",
            "gamma",
        ):
            object.__setattr__(self, name, _check_positive(name, getattr(self, name)))
        for name in ("mass_kg", "com_distance_m", "gravity_m_s2", "extra_volume_m3"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0.0):
                raise config_error(name, getattr(self, name), "a finite number >= 0")
            object.__setattr__(self, name, v)
        if self.supply_pa <= self.atmospheric_pa:
            raise config_error(
                "supply_pa", self.supply_pa, f"an absolute pressure > atmospheric_pa={self.atmospheric_pa}"
            )
        cv = tuple(float(x) for x in self.valve_curve_v)
        cx = tuple(float(x) for x in self.valve_curve_opening)
        if len(cv) != len(cx) or (cv and (len(cv) < 3 or any(b <= a for a, b in zip(cv, cv[1:]))
                                           or any(b <= a for a, b in zip(cx, cx[1:]))
                                           or not all(map(math.isfinite, cv + cx)))):
            raise config_error("valve_curve_v/valve_curve_opening", (cv, cx),
                               "two sequences of equal length >= 3, both strictly increasing (or both empty)")
        object.__setattr__(self, "valve_curve_v", cv)
        object.__setattr__(self, "valve_curve_opening", cx)
        # derived once: the runtime laws run at 1 kHz and must not rebuild them
        object.__setattr__(self, "dvolume_coeffs", polyder_asc(self.volume_coeffs))

    # ------------------------------------------------------------------ factory
    @classmethod
    def example(cls) -> "NominalPlant":
        """Return plausible numbers for tests (ideal McKibben muscle).

        Returns
        -------
        NominalPlant
            ``V(s) = (b^2 s - s^3) / (4 pi n^2)`` with ``b = 0.4929`` m and
            ``4 pi n^2 = 130.15`` (``V(0.45) ~ 1.4e-4``, ``V(0.33) ~ 3.4e-4``
            m^3), ``F = 0.85 (p - p0) (-dV/ds)``, a valve with
            ``psi(p) ~ 2e-4`` kg/s/V and ``phi = -5 psi`` (closed at 5 V),
            7e5 Pa abs supply, ``R = 0.06`` m, rest length 0.405 m,
            ``I = 0.05`` kg m^2, ``M = 1`` kg, ``d = 0.2`` m; round textbook
            air (``p0 = 101325`` Pa, ``r = 287`` J/(kg K), ``T = 293.15`` K,
            adiabatic ``gamma = 1.4``) and ``g = 9.81`` m/s^2.  An example
            for tests, not the testbed (that is ``models/testbed/params/bench.yaml``).
        """
        b = 0.4929
        k = 130.15
        volume = (0.0, b * b / k, 0.0, -1.0 / k)
        eff = 0.85
        # -dV/ds = (3 s^2 - b^2)/k
        force = (-eff * b * b / k, 0.0, 3.0 * eff / k, 0.0, 0.0, 0.0)
        # psi slightly decreasing with pressure: 2.1e-4 at 0 Pa, 1.9e-4 at 7 bar.
        psi = (2.1e-4, -2.0e-5 / 7.0e5)
        phi = tuple(-5.0 * a for a in psi)
        return cls(
            volume_coeffs=volume,
            force_coeffs=force,
            valve_phi_coeffs=phi,
            valve_psi_coeffs=psi,
            supply_pa=7.0e5,
            pulley_radius_m=0.06,
            length_at_zero_m=0.405,
            inertia_kg_m2=0.05,
            mass_kg=1.0,
            com_distance_m=0.2,
            atmospheric_pa=101325.0,
            gas_constant_j_kg_k=287.0,
            temperature_k=293.15,
            gamma=1.4,
            gravity_m_s2=9.81,
        )

    # ------------------------------------------------------------------ geometry
    def muscle_lengths_m(self, angle_rad: float) -> tuple[float, float]:
        """Muscle lengths ``(s1, s2)`` in m at joint angle ``angle_rad``."""
        r = self.pulley_radius_m
        return self.length_at_zero_m - r * angle_rad, self.length_at_zero_m + r * angle_rad

    def muscle_rates_m_s(self, angle_rate_rad_s: float) -> tuple[float, float]:
        """Muscle length rates ``(s1dot, s2dot)`` in m/s from the angle rate in rad/s."""
        r = self.pulley_radius_m
        return -r * angle_rate_rad_s, r * angle_rate_rad_s

    # ------------------------------------------------------------------ eq. (4)
    def volume_m3(self, s_m):
        """Chamber volume ``V(s) + extra_volume_m3`` in m^3 (eq. 4, :func:`pamtwin.physics.muscle.volume_m3`)."""
        return muscle.volume_m3(_num(s_m), self.volume_coeffs, self.extra_volume_m3)

    def dvolume_ds_m2(self, s_m):
        """Volume derivative ``dV/ds`` in m^2 (eq. 4), ``s`` in m: the derivative polynomial
        ``dvolume_coeffs`` by :func:`pamtwin.physics.poly.polyval_asc`."""
        return polyval_asc(self.dvolume_coeffs, _num(s_m))

    # ------------------------------------------------------------------ eq. (6)
    def force_per_pa(self, s_m):
        """Force gain ``g(s) = sum c_i s^i`` in N/Pa (= m^2) of eq. (6) (:func:`pamtwin.physics.muscle.force_gain_m2`)."""
        return muscle.force_gain_m2(_num(s_m), self.force_coeffs)

    def force_n(self, p_pa, s_m):
        """Muscle force ``F = (p - p0) g(s)`` in N (eq. 6, :func:`pamtwin.physics.muscle.force_n`), unclipped."""
        return muscle.force_n(_num(p_pa), _num(s_m), self.atmospheric_pa, self.force_coeffs)

    # ------------------------------------------------------------------ eq. (5)
    def valve_phi_kg_s(self, p_pa):
        """Valve offset flow ``phi(p)`` in kg/s (eq. 5), ``p`` absolute Pa."""
        return polyval_asc(self.valve_phi_coeffs, _num(p_pa))

    def valve_psi_kg_s_v(self, p_pa):
        """Valve flow gain ``psi(p)`` in kg/s/V (eq. 5), ``p`` absolute Pa."""
        return polyval_asc(self.valve_psi_coeffs, _num(p_pa))

    def valve_flow_kg_s(self, u_v, p_pa):
        """Valve mass flow ``q = phi(p) + psi(p) u`` in kg/s (eq. 5, :func:`pamtwin.physics.valve.valve_flow_eq5`),
        ``u`` not saturated.

        Parameters
        ----------
        u_v : float or array
            Valve voltage, V.
        p_pa : float or array
            Absolute chamber pressure, Pa.
        """
        return valve.valve_flow_eq5(_num(u_v), _num(p_pa), self.valve_phi_coeffs, self.valve_psi_coeffs)

    # ------------------------------------------------------------------ eq. (3)
    def pressure_rate_pa_s(self, q_kg_s, p_pa, s_m, sdot_m_s):
        """Pressure derivative of eq. (3) / (7) in Pa/s (:func:`pamtwin.physics.gas.pressure_rate`).

        Parameters
        ----------
        q_kg_s : float
            Mass flow into the chamber, kg/s.
        p_pa : float
            Absolute pressure, Pa.
        s_m : float
            Muscle length, m.
        sdot_m_s : float
            Muscle length rate, m/s.
        """
        return gas.pressure_rate(p_pa, q_kg_s, self.volume_m3(s_m), self.dvolume_ds_m2(s_m), sdot_m_s,
                                 self.gas_constant_j_kg_k, self.temperature_k, self.gamma)

    # ------------------------------------------------------------------ eq. (38)
    def gravity_torque_nm(self, angle_rad):
        """Gravity torque ``-M g d cos(angle)`` in N m acting on the joint."""
        c = math.cos(angle_rad) if isinstance(angle_rad, (int, float)) else np.cos(angle_rad)
        return -self.mass_kg * self.gravity_m_s2 * self.com_distance_m * c
