"""Derive the testbed numbers the paper does not give, and print them as YAML.

Run ``python tools/derive_params.py`` to regenerate the fitted entries of
``models/testbed/params/bench.yaml``; ``tests/test_params_derivation.py`` checks that the
file still holds what this script derives.

1. Volume law V(s), eq. (4).  An ideal braided muscle of thread length ``b``
   and ``n`` turns has ``V(s) = s (b^2 - s^2) / (4 pi n^2)``: exactly cubic
   (b0 = b2 = 0).  ``b`` and ``n`` are solved from the two end points of the
   paper's Fig. 3: V(0.45 m) = 1.4e-4 m^3 (relaxed, 20 mm bore) and
   V(0.33 m) = 3.4e-4 m^3.  The ideal force is then ``-(p - p0) dV/ds``.
2. Force law, eq. (6).  The DMSP-20-300 map (Martens & Boblan 2017) is the
   same 20 mm braid; force at a given pressure depends on the contraction
   ``k = 1 - L/L0`` (braid angle), not on the length itself, so each point is
   moved to the MAS-20-450 at ``s = 0.45 (1 - k)`` with ``L0 = 0.300 m``
   (nominal length).  Censored zeros (no tension) are left out.  The 5th-order
   ``g(s)`` in ``F = (p - p0) g(s)`` is a least-squares fit with the
   constraints ``0 <= g(s) <= -dV/ds`` on a dense grid of [0.33, 0.45] m: no
   pushing force and never more than the ideal (virtual-work) force.
3. Valve, eq. (5).  ISO 6358 model of the MPYE-5-1/4-010-B: datasheet
   standard nominal flow 700 l/min (ANR) at p1 = 7 bar abs, p2 = 6 bar abs,
   with the usual critical ratio b = 0.30 for spool valves, gives the sonic
   conductance C.  The polynomial model ``q = phi(p) + psi(p) u`` is a least-
   squares fit of the ISO model over u in [0, 10] V and p in [p0, ps] with the
   constraint ``phi = -5 psi`` (no flow through a closed spool at 5 V).
"""
from __future__ import annotations

import csv
import math
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from pamtwin.datasheet import constrained_force_fit  # noqa: E402  (the one fit, shared with the package)
from pamtwin.physics import RHO_ANR_KG_M3, iso6358_mass_flow, valve_flow_iso  # noqa: E402

DATA = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "martens2017-festo-dmsp-forcemap"
P0 = 101325.0
PS = 7.0e5
REST_M = 0.45
DMSP_L0_M = 0.300
S_RANGE = (0.33, 0.45)


def volume_law():
    s1, v1, s2, v2 = 0.45, 1.4e-4, 0.33, 3.4e-4
    # v = s (b2 - s^2) / k  ->  two linear equations in (b2/k, 1/k)
    a = np.array([[s1, -s1**3], [s2, -s2**3]])
    x = np.linalg.solve(a, [v1, v2])          # x = [b2/k, 1/k]
    k = 1.0 / x[1]
    b2 = x[0] * k
    return (0.0, b2 / k, 0.0, -1.0 / k), math.sqrt(b2), math.sqrt(k / (4 * math.pi))


def load_forcemap(path=DATA / "DMSP-20-300_tableA1_long.csv"):
    rows = list(csv.DictReader(open(path)))
    # Non-zero points, plus the row at the largest contraction (0.222 m, 26 %),
    # where the muscle gives no tension at any pressure: its contraction limit.
    lmin = min(float(r["length_m"]) for r in rows)
    pts = [(float(r["length_m"]), float(r["pressure_Pa"]), float(r["force_N"])) for r in rows
           if r["force_is_zero"] == "0" or float(r["length_m"]) == lmin]
    arr = np.array(pts)
    s = REST_M * arr[:, 0] / DMSP_L0_M          # same contraction on the 450 mm muscle
    return s, arr[:, 1], arr[:, 2]              # pressure in the table is gauge


def force_law(vcoef):
    s, pg, f = load_forcemap()
    coeffs, rms = constrained_force_fit(s, pg, f, lambda sv: -(vcoef[1] + 3 * vcoef[3] * sv ** 2), S_RANGE,
                                        sc=0.39, ss=0.06)
    return coeffs, rms, len(f)


def valve_fit(c_m3_s_pa, b):
    p = np.linspace(P0, PS, 60)
    u = np.linspace(0.0, 10.0, 41)
    P, U = np.meshgrid(p, u)
    q = np.vectorize(lambda uu, pp: valve_flow_iso(uu, pp, PS, P0, c_m3_s_pa, b))(U, P)
    pn = (P - P0) / (PS - P0)
    A = ((U - 5.0).ravel()[:, None]) * (pn.ravel()[:, None] ** np.arange(6))
    cn, *_ = np.linalg.lstsq(A, q.ravel(), rcond=None)
    poly = np.polynomial.Polynomial(cn)(np.polynomial.Polynomial([-P0 / (PS - P0), 1.0 / (PS - P0)]))
    # rounded as printed, and phi = -5 psi exactly on those printed values
    psi = tuple(float(f"{v:.10g}") for v in poly.coef)
    phi = tuple(-5.0 * v for v in psi)
    rms = float(np.sqrt(np.mean((A @ cn - q.ravel()) ** 2)))
    return phi, psi, rms, float(np.abs(q).max())


def sonic_conductance(qn_l_min=700.0, b=0.30, p1=7.0e5, p2=6.0e5):
    q_m = qn_l_min / 60e3 * RHO_ANR_KG_M3
    return q_m / float(iso6358_mass_flow(p1, p2, 1.0, b))


def main():
    vcoef, b, n = volume_law()
    print(f"# volume: thread length b = {b:.5f} m, turns n = {n:.4f}")
    print(f"volume_coeffs: [{', '.join(f'{c:.10g}' for c in vcoef)}]")
    fcoef, rms, npts = force_law(vcoef)
    print(f"# force fit rms {rms:.1f} N over {npts} points")
    print(f"force_coeffs: [{', '.join(f'{c:.12g}' for c in fcoef)}]")
    c = sonic_conductance()
    print(f"sonic_conductance_m3_s_pa: {c:.6g}")
    phi, psi, rms, qmax = valve_fit(c, 0.30)
    print(f"# valve poly fit rms {rms:.3g} kg/s (max |q| {qmax:.3g})")
    print(f"phi_coeffs: [{', '.join(repr(v) for v in phi)}]")
    print(f"psi_coeffs: [{', '.join(f'{v:.10g}' for v in psi)}]")
    # the bench profile: the G1/4 body's data-sheet C = 6.25 l/(s bar), b = 0.23
    phi, psi, rms, qmax = valve_fit(6.25e-8, 0.23)
    print(f"# bench profile (G1/4): valve poly fit rms {rms:.3g} kg/s (max |q| {qmax:.3g})")
    print(f"phi_coeffs: [{', '.join(repr(v) for v in phi)}]")
    print(f"psi_coeffs: [{', '.join(f'{v:.10g}' for v in psi)}]")


if __name__ == "__main__":
    main()
