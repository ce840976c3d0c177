"""Fit the bench twin's muscle force law to the measured DMSP-20 force map (Martens & Boblan 2017, Table A1).

The MAS-20 and the DMSP-20 are the same Festo muscle (20 mm bore) with other
end fittings, so force against contraction and pressure carries over from
the 300 mm DMSP-20-300 to the 450 mm MAS-20-450N by the contraction
``kappa = 1 - s / L_rest``.  The law, richer than eq. (6) (which has no
force at zero gauge pressure and no pressure threshold)::

    F = p_g (a0 + a1 kappa + a2 kappa^2 + a3 kappa^3) + (b0 + b1 kappa + b2 kappa^2),   F >= 0

with ``p_g`` the gauge pressure.  The map's zeros are censored points (the
muscle would contract further: ``F <= 0``), so they enter the fit only when
the law predicts a tension there.  Prints the two polynomials in the MAS-20
length ``s`` (ascending powers, as ``params/bench.yaml`` holds them) and the fit's
residuals::

    python tools/force_map_fit.py [DATA_FOLDER]
"""
from __future__ import annotations

import csv
import pathlib
import sys

import numpy as np
from numpy.polynomial import polynomial as P
from scipy.optimize import least_squares

DATA = pathlib.Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "martens2017-festo-dmsp-forcemap"
DMSP_REST_M = 0.300        # DMSP-20-300 nominal length
MAS_REST_M = 0.45          # MAS-20-450N nominal length (params/bench.yaml muscle.rest_length_m)


def load(folder: pathlib.Path):
    with open(folder / "DMSP-20-300_tableA1_long.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    L = np.array([float(r["length_m"]) for r in rows])
    p = np.array([float(r["pressure_Pa"]) for r in rows])
    F = np.array([float(r["force_N"]) for r in rows])
    return 1.0 - L / DMSP_REST_M, p, F


def law(c, kappa, p_gauge):
    a, b = c[:4], c[4:]
    return p_gauge * P.polyval(kappa, a) + P.polyval(kappa, b)


def fit(kappa, p, F):
    nz = F > 0

    def res(c):
        m = law(c, kappa, p)
        return np.where(nz, m - F, np.maximum(m, 0.0))
    A = np.column_stack([p, p * kappa, p * kappa**2, p * kappa**3, np.ones_like(kappa), kappa, kappa**2])
    c0, *_ = np.linalg.lstsq(A[nz], F[nz], rcond=None)
    sol = least_squares(res, c0, x_scale=np.abs(c0) + 1e-12, method="lm", xtol=1e-14, ftol=1e-14)
    return sol.x


def in_length(c, rest_m: float = MAS_REST_M):
    """The kappa polynomials as polynomials in s, kappa = 1 - s / rest_m (ascending powers)."""
    k_of_s = np.array([1.0, -1.0 / rest_m])
    def compose(coef):
        out = np.zeros(1)
        for i, ci in enumerate(coef):
            out = P.polyadd(out, ci * P.polypow(k_of_s, i))
        return out
    return compose(c[:4]), compose(c[4:])


def main() -> None:
    folder = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else DATA
    kappa, p, F = load(folder)
    c = fit(kappa, p, F)
    m = law(c, kappa, p)
    nz = F > 0
    print(f"non-zero points: {nz.sum()}, RMS residual {np.sqrt(np.mean((m[nz] - F[nz])**2)):.1f} N, "
          f"max |residual| {np.max(np.abs(m[nz] - F[nz])):.1f} N; censored zeros predicted above 10 N: "
          f"{int(np.sum(m[~nz] > 10))} of {int((~nz).sum())}")
    g, h = in_length(c)
    print("pressure_coeffs (N/Pa, s in m):", [float(f"{x:.12g}") for x in g])
    print("offset_coeffs (N, s in m):", [float(f"{x:.12g}") for x in h])


if __name__ == "__main__":
    main()
