"""From a muscle's and a valve's catalogue numbers to a parameter file, with the fit errors printed.

Usage::

    python tools/from_datasheet.py DATASHEET.yaml -o my-params.yaml [--params BASE.yaml]

The datasheet file (see ``docs/examples/mas20-mpye5-datasheet.yaml``; pressures in bar gauge,
contractions as fractions of the nominal length) gives

``muscle``
    ``nominal_length_m`` and ``max_contraction`` -> ``muscle.rest_length_m``, ``min_length_m``;
    ``volume_points`` (two ``[length m, volume m^3]``) -> ``volume_coeffs``: the ideal braid
    ``V = s (b^2 - s^2) / (4 pi n^2)`` (eq. 4) through both points (thread length b, turns n);
    ``force_curves`` (``[contraction, force N]`` at each ``pressure_bar``) -> ``force_coeffs``:
    ``F = (p - p0) g(s)`` (eq. 6), ``g`` of degree 5 by least squares on every point, constrained
    to ``0 <= g(s) <= -dV/ds`` and ``g' >= 0`` over the muscle's range (the constraints of
    ``tools/derive_params.py``).  Eq. (6) is separable: every pressure's force vanishes at the
    same length, so catalogue curves whose zero moves with the pressure are met in the least-squares
    sense only -- the printed RMS says by how much.
``valve``
    ``sonic_conductance_l_s_bar`` and ``critical_pressure_ratio`` (ISO 6358 C, b), or
    ``nominal_flow_l_min`` (standard nominal flow, 6 -> 5 bar gauge) with ``critical_pressure_ratio``
    -> ``valve.sonic_conductance_m3_s_pa``, ``critical_pressure_ratio``, and the eq. (5) polynomials
    ``phi_coeffs``, ``psi_coeffs`` refitted to that ISO model; ``supply_bar`` -> ``supply_pa``.

Everything else is the base file's (default ``models/testbed.yaml``).  Each written entry
carries ``source: "datasheet: ..."``.  The result loads as ``--params`` does.
"""
from __future__ import annotations

import argparse
import math
import pathlib
import sys

import numpy as np
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

from pamtwin.config import load_yaml  # noqa: E402
from pamtwin.errors import ParameterError  # noqa: E402
from pamtwin.params import DEFAULT_PARAMS, params_from_dict  # noqa: E402
from pamtwin.physics import RHO_ANR_KG_M3, iso6358_mass_flow, valve_flow_iso  # noqa: E402
from pamtwin.physics.muscle import force_n, volume_slope_m2  # noqa: E402
from derive_params import constrained_force_fit  # noqa: E402

BAR = 1e5
L_S_BAR = 1e-3 / BAR        # l/(s bar) -> m^3/(s Pa)


def volume_from_points(points) -> tuple[tuple[float, ...], float, float]:
    """Braid volume coefficients through two (s, V) points; with the thread length b and turns n."""
    (s1, v1), (s2, v2) = points
    x = np.linalg.solve(np.array([[s1, -s1 ** 3], [s2, -s2 ** 3]]), [v1, v2])   # [b^2/k, 1/k]
    if not x[1] > 0 or not x[0] > 0:
        raise ParameterError(f"muscle.volume_points = {points}: no ideal braid passes through both points")
    k = 1.0 / x[1]
    b2 = x[0] * k
    return (0.0, float(x[0]), 0.0, float(-x[1])), math.sqrt(b2), math.sqrt(k / (4 * math.pi))


def force_points(curves, rest_m: float, p0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(length m, absolute pressure Pa, force N) of every catalogue point."""
    rows = [(rest_m * (1.0 - kappa), p0 + c["pressure_bar"] * BAR, force)
            for c in curves for kappa, force in c["points"]]
    a = np.array(rows, dtype=float)
    return a[:, 0], a[:, 1], a[:, 2]


def force_from_curves(s, p, f, p0: float, vcoef, s_range) -> tuple[float, ...]:
    """``g(s)`` of eq. (6), degree 5, constrained least squares (the fit of ``derive_params.py``, on the
    catalogue's points); coefficients in ascending powers of s (m)."""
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


def from_datasheet(sheet: dict, base: dict) -> tuple[dict, list[str], dict]:
    """(the parameter file's mapping, the report lines, the fit numbers)."""
    out = yaml.safe_load(yaml.safe_dump(base))
    p0 = float(params_from_dict(base).gas.atmospheric_pa)
    report, fit = [], {}
    m = sheet.get("muscle")
    if m:
        name = m.get("name", "muscle")
        rest = float(m["nominal_length_m"])
        smin = rest * (1.0 - float(m["max_contraction"]))
        vcoef, b_thread, turns = volume_from_points(m["volume_points"])
        s, p, f = force_points(m["force_curves"], rest, p0)
        fcoef = force_from_curves(s, p, f, p0, vcoef, (smin, rest))
        model = np.asarray(force_n(p, s, p0, fcoef), float)
        err = model - f
        rms, worst = float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))
        fit.update(force_rms_n=rms, force_max_error_n=worst, force_points=(s, p, f))
        out["muscle"].update(
            rest_length_m=entry(rest, "m", f"datasheet {name}: nominal length"),
            min_length_m=entry(smin, "m", f"datasheet {name}: {100 * float(m['max_contraction']):g} % contraction"),
            volume_coeffs=entry(vcoef, "m^3, s in m", f"datasheet {name}: ideal braid through {m['volume_points']} "
                                                       f"(b = {b_thread:.5f} m, n = {turns:.4f})"),
            force_coeffs=entry(fcoef, "N/Pa, s in m", f"datasheet {name}: eq. (6) least squares on {len(f)} "
                                                       f"catalogue points, rms {rms:.1f} N"))
        report.append(f"muscle {name}: rest {rest} m, min {smin:.4g} m; volume braid b = {b_thread:.5f} m, "
                      f"n = {turns:.4f} turns")
        report.append(f"  force fit: rms {rms:.1f} N, max |error| {worst:.1f} N over {len(f)} catalogue points")
        for c in m["force_curves"]:
            for kappa, force in c["points"]:
                mod = float(force_n(p0 + c["pressure_bar"] * BAR, rest * (1 - kappa), p0, fcoef))
                report.append(f"    {c['pressure_bar']:g} bar, {100 * kappa:4.1f} %: catalogue {force:7.1f} N, "
                              f"eq. (6) {mod:7.1f} N")
    v = sheet.get("valve")
    if v:
        name = v.get("name", "valve")
        b = float(v["critical_pressure_ratio"])
        if "sonic_conductance_l_s_bar" in v:
            c = float(v["sonic_conductance_l_s_bar"]) * L_S_BAR
            how = f"datasheet {name}: C = {v['sonic_conductance_l_s_bar']} l/(s bar)"
        elif "nominal_flow_l_min" in v:
            c = conductance_from_nominal_flow(float(v["nominal_flow_l_min"]), b, p0)
            how = f"datasheet {name}: standard nominal flow {v['nominal_flow_l_min']} l/min (6 -> 5 bar gauge), b = {b}"
        else:
            raise ParameterError("valve: needs sonic_conductance_l_s_bar or nominal_flow_l_min")
        supply = p0 + float(v["supply_bar"]) * BAR if "supply_bar" in v else params_from_dict(base).valve.supply_pa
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
        if "check_nominal_flow_l_min" in v:
            ref = float(v["check_nominal_flow_l_min"])
            report.append(f"  datasheet nominal flow {ref:g} l/min: the ISO model gives {100 * (qn / ref - 1):+.1f} %")
        report.append(f"  eq. (5) polynomials: rms {prms:.3g} kg/s (max |q| {qmax:.3g} kg/s)")
    params_from_dict(out)    # what it writes loads as --params does
    return out, report, fit


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="catalogue numbers -> a pamtwin parameter file")
    ap.add_argument("datasheet", help="datasheet YAML (see docs/examples/mas20-mpye5-datasheet.yaml)")
    ap.add_argument("-o", "--output", required=True, help="parameter file to write")
    ap.add_argument("--params", default=str(DEFAULT_PARAMS), help="base parameter file (default models/testbed.yaml)")
    a = ap.parse_args(argv)
    try:
        sheet = load_yaml(a.datasheet, ParameterError)
        out, report, _ = from_datasheet(sheet, load_yaml(a.params, ParameterError))
    except (ParameterError, KeyError, TypeError, ValueError) as exc:
        print(f"from_datasheet: error: {a.datasheet}: {exc}", file=sys.stderr)
        return 2
    pathlib.Path(a.output).write_text(f"# pamtwin parameters from {a.datasheet} (tools/from_datasheet.py); SI, "
                                      f"absolute pressures\n" + yaml.safe_dump(out, sort_keys=False, width=120))
    print("\n".join(report))
    print(f"parameters: {a.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
