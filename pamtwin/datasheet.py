"""From a muscle's and a valve's catalogue numbers to a parameter file, with the fit errors.

``pamtwin params from-datasheet DATASHEET.yaml -o my-params.yaml [--params BASE.yaml]``
(:mod:`pamtwin.cli.params`) runs :func:`from_datasheet` and writes its result.

The datasheet file (see ``docs/examples/mas20-mpye5-datasheet.yaml``; pressures in bar gauge,
contractions as fractions of the nominal length; every key and its range: :class:`Datasheet`) gives

``muscle``
    ``nominal_length_m`` and ``max_contraction`` -> ``muscle.rest_length_m``, ``min_length_m``;
    ``volume_points`` (two ``[length m, volume m^3]``) -> ``volume_coeffs``: the ideal braid
    ``V = s (b^2 - s^2) / (4 pi n^2)`` (eq. 4) through both points (thread length b, turns n);
    ``force_curves`` (``[contraction, force N]`` at each ``pressure_bar``) -> ``force_coeffs``:
    ``F = (p - p0) g(s)`` (eq. 6), ``g`` of degree 5 by least squares on every point, constrained
    to ``0 <= g(s) <= -dV/ds`` and ``g' >= 0`` over the muscle's range (the constraints of
    ``tools/derive_params.py``).  Eq. (6) is separable: every pressure's force vanishes at the
    same length, so catalogue curves whose zero moves with the pressure are met in the least-squares
    sense only -- the reported RMS says by how much.
``valve``
    ``sonic_conductance_l_s_bar`` and ``critical_pressure_ratio`` (ISO 6358 C, b), or
    ``nominal_flow_l_min`` (standard nominal flow, 6 -> 5 bar gauge) with ``critical_pressure_ratio``
    -> ``valve.sonic_conductance_m3_s_pa``, ``critical_pressure_ratio``, and the eq. (5) polynomials
    ``phi_coeffs``, ``psi_coeffs`` refitted to that ISO model; ``supply_bar`` -> ``supply_pa``.

Everything else is the base file's (default: the bench profile, ``models/testbed/params/bench.yaml``).  Each
written entry carries ``source: "datasheet ..."``.  The result loads as ``--params`` does.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import yaml

from pamtwin.config import build, field
from pamtwin.errors import ParameterError
from pamtwin.params import params_from_dict
from pamtwin.physics import RHO_ANR_KG_M3, iso6358_mass_flow, valve_flow_iso
from pamtwin.physics.muscle import force_n, volume_slope_m2

BAR = 1e5
L_S_BAR = 1e-3 / BAR        # l/(s bar) -> m^3/(s Pa)


class DatasheetError(ParameterError):
    """A datasheet file (or its numbers) that cannot give a parameter file."""


# ---- the datasheet file ----------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ForceCurve:
    """One catalogue force curve: the force at each contraction, at one gauge pressure."""
    pressure_bar: float = field("bar", lo=0, lo_open=True, hi=20, doc="gauge pressure of the curve")
    points: tuple[tuple[float, float], ...] = field(doc="[contraction (fraction of the nominal length), force N]")


@dataclasses.dataclass(frozen=True)
class MuscleSheet:
    nominal_length_m: float = field("m", lo=0, lo_open=True, hi=10, doc="nominal (rest) length")
    max_contraction: float = field("-", lo=0, lo_open=True, hi=0.9, doc="fraction of the nominal length")
    volume_points: tuple[tuple[float, float], tuple[float, float]] = field(
        doc="two [length m, volume m^3] points of the volume curve")
    force_curves: tuple[ForceCurve, ...] = field(doc="the catalogue's force curves")
    name: str = field(default="muscle", doc="names the muscle in the written sources")


@dataclasses.dataclass(frozen=True)
class ValveSheet:
    critical_pressure_ratio: float = field("-", lo=0, lo_open=True, hi=0.999, doc="ISO 6358 b")
    name: str = field(default="valve", doc="names the valve in the written sources")
    sonic_conductance_l_s_bar: float | None = field("l/(s bar)", lo=0, lo_open=True, hi=1e3, default=None,
                                                    doc="ISO 6358 C (or nominal_flow_l_min)")
    nominal_flow_l_min: float | None = field("l/min", lo=0, lo_open=True, hi=1e6, default=None,
                                             doc="standard nominal flow, 6 -> 5 bar gauge (or sonic_conductance_l_s_bar)")
    check_nominal_flow_l_min: float | None = field("l/min", lo=0, lo_open=True, hi=1e6, default=None,
                                                   doc="the catalogue's nominal flow, compared with the model's")
    supply_bar: float | None = field("bar", lo=0, lo_open=True, hi=20, default=None,
                                     doc="supply pressure, gauge (default: the base file's)")


@dataclasses.dataclass(frozen=True)
class Datasheet:
    muscle: MuscleSheet | None = field(default=None, doc="the muscle's numbers")
    valve: ValveSheet | None = field(default=None, doc="the valve's numbers")


def load_datasheet(raw: Any, where: str = "") -> Datasheet:
    """Validate a datasheet mapping; :class:`DatasheetError` with one line naming the key, the value and
    what is allowed."""
    pre = f"{where}: " if where else ""
    try:
        sheet = build(Datasheet, raw, "", DatasheetError)
    except DatasheetError as exc:
        raise DatasheetError(f"{pre}{exc}") from None
    if sheet.muscle is None and sheet.valve is None:
        raise DatasheetError(f"{pre}needs a muscle or a valve section (or both); allowed keys: muscle, valve")
    m = sheet.muscle
    if m is not None:
        for i, (s, v) in enumerate(m.volume_points):
            if not (s > 0 and v > 0):
                raise DatasheetError(f"{pre}muscle.volume_points[{i}] = {[s, v]}: must be [length m, volume m^3], "
                                     f"both > 0")
        if not m.force_curves:
            raise DatasheetError(f"{pre}muscle.force_curves = []: must hold at least one curve")
        for i, c in enumerate(m.force_curves):
            if not c.points:
                raise DatasheetError(f"{pre}muscle.force_curves[{i}].points = []: must hold at least one "
                                     f"[contraction, force N]")
            for j, (kappa, force) in enumerate(c.points):
                key = f"muscle.force_curves[{i}].points[{j}]"
                if not 0 <= kappa <= m.max_contraction:
                    raise DatasheetError(f"{pre}{key} = {[kappa, force]}: contraction {kappa:g} must be >= 0 and "
                                         f"<= max_contraction ({m.max_contraction:g})")
                if force < 0:
                    raise DatasheetError(f"{pre}{key} = {[kappa, force]}: force {force:g} N must be >= 0")
    v = sheet.valve
    if v is not None and (v.sonic_conductance_l_s_bar is None) == (v.nominal_flow_l_min is None):
        raise DatasheetError(f"{pre}valve: needs exactly one of sonic_conductance_l_s_bar (ISO 6358 C) or "
                             f"nominal_flow_l_min (6 -> 5 bar gauge)")
    return sheet


# ---- the laws ------------------------------------------------------------------------
def volume_from_points(points) -> tuple[tuple[float, ...], float, float]:
    """Braid volume coefficients through two (s, V) points; with the thread length b and turns n."""
    (s1, v1), (s2, v2) = points
    try:
        x = np.linalg.solve(np.array([[s1, -s1 ** 3], [s2, -s2 ** 3]], dtype=float), [v1, v2])   # [b^2/k, 1/k]
    except np.linalg.LinAlgError:
        x = np.array([math.nan, math.nan])
    if not x[1] > 0 or not x[0] > 0:
        raise DatasheetError(f"muscle.volume_points = {[list(p) for p in points]}: no ideal braid passes through "
                             f"both points (the volume must grow as the muscle shortens)")
    k = 1.0 / x[1]
    b2 = x[0] * k
    return (0.0, float(x[0]), 0.0, float(-x[1])), math.sqrt(b2), math.sqrt(k / (4 * math.pi))


def force_points(curves, rest_m: float, p0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(length m, absolute pressure Pa, force N) of every catalogue point (curves as mappings or ForceCurve)."""
    def get(c, k):
        return c[k] if isinstance(c, dict) else getattr(c, k)
    rows = [(rest_m * (1.0 - kappa), p0 + get(c, "pressure_bar") * BAR, force)
            for c in curves for kappa, force in get(c, "points")]
    a = np.array(rows, dtype=float)
    return a[:, 0], a[:, 1], a[:, 2]


def constrained_force_fit(s, pg, f, ideal_gain, s_range, sc: float, ss: float, maxiter: int = 500,
                          ftol: float = 1e-14):
    """Degree-5 ``g(s)`` of eq. (6) fitted to forces ``f`` at lengths ``s`` and gauge pressures ``pg``.

    Least squares under ``0 <= g <= ideal_gain(s)`` (``-dV/ds``, the ideal braid's bound) and
    ``g' >= 0`` on 200 lengths over ``s_range``; fitted in ``x = (s - sc)/ss`` for conditioning
    (the fit of ``tools/derive_params.py``).  Returns the coefficients in ascending powers of
    ``s`` (m) and the RMS error (N).
    """
    from scipy.optimize import minimize
    x = (s - sc) / ss
    A = pg[:, None] * x[:, None] ** np.arange(6)
    grid = (np.linspace(*s_range, 200) - sc) / ss
    G = grid[:, None] ** np.arange(6)
    ideal = ideal_gain(grid * ss + sc)
    D = np.zeros_like(G)
    D[:, 1:] = np.arange(1, 6) * grid[:, None] ** np.arange(5)
    w = 1.0 / 1e3
    res = minimize(lambda c: 0.5 * np.sum((w * (A @ c - f)) ** 2), np.zeros(6),
                   jac=lambda c: (w * w) * A.T @ (A @ c - f), method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda c: G @ c, "jac": lambda c: G},
                                {"type": "ineq", "fun": lambda c: ideal - G @ c, "jac": lambda c: -G},
                                {"type": "ineq", "fun": lambda c: D @ c, "jac": lambda c: D}],
                   options={"maxiter": maxiter, "ftol": ftol})
    cx = res.x
    # convert to ascending powers of s: sum cx_k ((s - sc)/ss)^k
    raw = np.polynomial.Polynomial(cx)(np.polynomial.Polynomial([-sc / ss, 1.0 / ss]))
    coeffs = tuple(float(c) for c in raw.coef) + (0.0,) * (6 - len(raw.coef))
    return coeffs[:6], float(np.sqrt(np.mean((A @ cx - f) ** 2)))


def force_from_curves(s, p, f, p0: float, vcoef, s_range) -> tuple[float, ...]:
    """``g(s)`` of eq. (6), degree 5, constrained least squares on the catalogue's points;
    coefficients in ascending powers of s (m)."""
    sc, ss = 0.5 * (s_range[0] + s_range[1]), 0.5 * (s_range[1] - s_range[0])   # fit in x = (s - sc)/ss
    coeffs, _rms = constrained_force_fit(s, p - p0, f, lambda sv: -np.asarray(volume_slope_m2(sv, vcoef)), s_range,
                                         sc=sc, ss=ss, maxiter=1000, ftol=1e-15)
    return coeffs


def nominal_flow_l_min(c_m3_s_pa: float, b: float, p0: float) -> float:
    """ISO 6358 flow at the standard nominal-flow condition (6 -> 5 bar gauge), l/min ANR."""
    q = float(iso6358_mass_flow(p0 + 6 * BAR, p0 + 5 * BAR, c_m3_s_pa, b))
    return q / RHO_ANR_KG_M3 * 60e3


def conductance_from_nominal_flow(qn_l_min: float, b: float, p0: float) -> float:
    return qn_l_min / nominal_flow_l_min(1.0, b, p0)


def valve_polynomials(c_m3_s_pa: float, b: float, supply_pa: float, p0: float):
    """eq. (5) ``phi(p) + psi(p) u`` refitted to the ISO 6358 valve (phi = -5 psi: closed at 5 V); rms kg/s."""
    p = np.linspace(p0, supply_pa, 60)
    u = np.linspace(0.0, 10.0, 41)
    P, U = np.meshgrid(p, u)
    q = np.vectorize(lambda uu, pp: valve_flow_iso(uu, pp, supply_pa, p0, c_m3_s_pa, b))(U, P)
    pn = (P - p0) / (supply_pa - p0)
    A = (U - 5.0).ravel()[:, None] * (pn.ravel()[:, None] ** np.arange(6))
    cn, *_ = np.linalg.lstsq(A, q.ravel(), rcond=None)
    psi = np.polynomial.Polynomial(cn)(np.polynomial.Polynomial([-p0 / (supply_pa - p0), 1.0 / (supply_pa - p0)])).coef
    psi = [float(v) for v in psi] + [0.0] * (6 - len(psi))
    rms = float(np.sqrt(np.mean((A @ cn - q.ravel()) ** 2)))
    return tuple(-5.0 * v for v in psi), tuple(psi), rms, float(np.abs(q).max())


def entry(value, unit: str, source: str) -> dict:
    return {"value": list(value) if isinstance(value, tuple) else value, "unit": unit, "source": source}


# ---- the parameter file ----------------------------------------------------------------
def from_datasheet(sheet: dict | Datasheet, base: dict) -> tuple[dict, list[str], dict]:
    """(the parameter file's mapping, the report lines, the fit numbers).

    ``sheet`` is a datasheet mapping (validated here) or a :class:`Datasheet`; ``base`` the base
    parameter file's mapping, whose entries are kept where the datasheet says nothing.
    """
    sd = sheet if isinstance(sheet, Datasheet) else load_datasheet(sheet)
    out = yaml.safe_load(yaml.safe_dump(base))
    base_params = params_from_dict(base)
    p0 = float(base_params.gas.atmospheric_pa)
    report, fit = [], {}
    m = sd.muscle
    if m is not None:
        name = m.name
        rest = float(m.nominal_length_m)
        smin = rest * (1.0 - float(m.max_contraction))
        vpts = [list(pt) for pt in m.volume_points]
        vcoef, b_thread, turns = volume_from_points(m.volume_points)
        s, p, f = force_points(m.force_curves, rest, p0)
        fcoef = force_from_curves(s, p, f, p0, vcoef, (smin, rest))
        model = np.asarray(force_n(p, s, p0, fcoef), float)
        err = model - f
        rms, worst = float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))
        fit.update(force_rms_n=rms, force_max_error_n=worst, force_points=(s, p, f))
        out["muscle"].update(
            rest_length_m=entry(rest, "m", f"datasheet {name}: nominal length"),
            min_length_m=entry(smin, "m", f"datasheet {name}: {100 * float(m.max_contraction):g} % contraction"),
            volume_coeffs=entry(vcoef, "m^3, s in m", f"datasheet {name}: ideal braid through {vpts} "
                                                       f"(b = {b_thread:.5f} m, n = {turns:.4f})"),
            force_coeffs=entry(fcoef, "N/Pa, s in m", f"datasheet {name}: eq. (6) least squares on {len(f)} "
                                                       f"catalogue points, rms {rms:.1f} N"))
        report.append(f"muscle {name}: rest {rest} m, min {smin:.4g} m; volume braid b = {b_thread:.5f} m, "
                      f"n = {turns:.4f} turns")
        report.append(f"  force fit: rms {rms:.1f} N, max |error| {worst:.1f} N over {len(f)} catalogue points")
        for c in m.force_curves:
            for kappa, force in c.points:
                mod = float(force_n(p0 + c.pressure_bar * BAR, rest * (1 - kappa), p0, fcoef))
                report.append(f"    {c.pressure_bar:g} bar, {100 * kappa:4.1f} %: catalogue {force:7.1f} N, "
                              f"eq. (6) {mod:7.1f} N")
    v = sd.valve
    if v is not None:
        name = v.name
        b = float(v.critical_pressure_ratio)
        if v.sonic_conductance_l_s_bar is not None:
            c = float(v.sonic_conductance_l_s_bar) * L_S_BAR
            how = f"datasheet {name}: C = {v.sonic_conductance_l_s_bar:g} l/(s bar)"
        else:
            c = conductance_from_nominal_flow(float(v.nominal_flow_l_min), b, p0)
            how = f"datasheet {name}: standard nominal flow {v.nominal_flow_l_min:g} l/min (6 -> 5 bar gauge), b = {b}"
        supply = p0 + float(v.supply_bar) * BAR if v.supply_bar is not None else base_params.valve.supply_pa
        phi, psi, prms, qmax = valve_polynomials(c, b, supply, p0)
        qn = nominal_flow_l_min(c, b, p0)
        fit.update(conductance_m3_s_pa=c, critical_pressure_ratio=b, nominal_flow_l_min=qn, poly_rms_kg_s=prms)
        out["valve"].update(
            model="iso6358",
            supply_pa=entry(supply, "Pa", f"datasheet {name}: supply {(supply - p0) / BAR:g} bar gauge"),
            sonic_conductance_m3_s_pa=entry(c, "m^3/(s Pa)", how),
            critical_pressure_ratio=entry(b, "-", f"datasheet {name}: b"),
            phi_coeffs=entry(phi, "kg/s, p in Pa", f"eq. (5) refitted to the ISO 6358 valve; rms {prms:.3g} kg/s"),
            psi_coeffs=entry(psi, "kg/(s V), p in Pa", f"eq. (5) refitted to the ISO 6358 valve; rms {prms:.3g} kg/s"))
        report.append(f"valve {name}: C = {c / L_S_BAR:.4g} l/(s bar) = {c:.6g} m^3/(s Pa), b = {b}; "
                      f"nominal flow (6 -> 5 bar gauge) {qn:.0f} l/min")
        if v.check_nominal_flow_l_min is not None:
            ref = float(v.check_nominal_flow_l_min)
            report.append(f"  datasheet nominal flow {ref:g} l/min: the ISO model gives {100 * (qn / ref - 1):+.1f} %")
        report.append(f"  eq. (5) polynomials: rms {prms:.3g} kg/s (max |q| {qmax:.3g} kg/s)")
    try:
        params_from_dict(out)    # what it writes loads as --params does
    except ParameterError as exc:
        raise DatasheetError(f"the parameter file these numbers give is invalid: {exc}") from None
    return out, report, fit


def params_yaml(out: dict, datasheet_name: str) -> str:
    """The parameter file's text: a header line, then the mapping."""
    return (f"# pamtwin parameters from {datasheet_name} (pamtwin params from-datasheet); SI, absolute pressures\n"
            + yaml.safe_dump(out, sort_keys=False, width=120))
