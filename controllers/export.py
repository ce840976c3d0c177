"""Designed controllers as plain data: what ``pamtwin synth`` prints.

Everything here is JSON-ready (lists of floats), in the paper's
conventions: the H-infinity controller is ``u = K(s) y`` of Fig. 5 around
the plant of eq. (37); the GPC law is eq. (36) with the CARIMA model of
eq. (25).  Complex numbers are ``[re, im]`` pairs.
"""
from __future__ import annotations

import math

import numpy as np

from .gpc import GPCDesign, closed_loop_characteristic, design_gpc
from .hinf import HinfPlant, HinfResult, LMIRegion

__all__ = ["hinf_to_dict", "gpc_to_dict", "first_stable_horizon_bisect"]


def _mat(m) -> list:
    return np.atleast_2d(np.asarray(m, dtype=float)).tolist()


def _pairs(z) -> list[list[float]]:
    z = np.sort_complex(np.asarray(z, dtype=complex).ravel())
    return [[float(x.real), float(x.imag)] for x in z]


def region_to_dict(region: LMIRegion | None) -> dict | None:
    if region is None:
        return None
    return {"description": region.description, "alpha": _mat(region.alpha), "beta": _mat(region.beta)}


def hinf_to_dict(result: HinfResult, plant: HinfPlant) -> dict:
    """The synthesized pressure controller, its plant and its run-time (Tustin) form."""
    p = plant
    return {
        "A": _mat(result.AK), "B": _mat(result.BK), "C": _mat(result.CK), "D": _mat(result.DK),
        "gamma": float(result.gamma), "gamma_opt": float(result.gamma_opt),
        "closed_loop_poles": _pairs(result.closed_loop_poles),
        "region": region_to_dict(result.region),
        "plant": {"A": _mat(p.A), "B1": _mat(p.B1), "B2": _mat(p.B2), "C1": _mat(p.C1), "C2": _mat(p.C2),
                  "D11": _mat(p.D11), "D12": _mat(p.D12), "D21": _mat(p.D21),
                  "equation": "eq. (37): x' = u + b, e = (b - x, u), y = x + v, w = (b, v)"},
        "convention": "u = K(s) y (Fig. 5); x_K' = A x_K + B y, u = C x_K + D y",
        "Ts": float(result.sample_time_s),
        "Ad": _mat(result.AKd), "Bd": _mat(result.BKd), "Cd": _mat(result.CKd), "Dd": _mat(result.DKd),
        "discretization": "tustin",
        "discrete_closed_loop_poles": _pairs(result.discrete_closed_loop_poles),
        "discrete_poles_in_region": bool(result.discrete_poles_in_region),
        "solver": result.solver,
    }


def _stable(horizon: int, lam: float, error_units: str, a, b) -> bool:
    _, poles = closed_loop_characteristic(design_gpc(a, b, horizon, lam, error_units))
    return bool(np.max(np.abs(poles)) < 1.0)


def first_stable_horizon_bisect(lam: float, error_units: str, n_max: int, a=(1.0, -2.0, 1.0),
                                b=(5e-7, 5e-7)) -> int | None:
    """Smallest stable GPC horizon in ``1..n_max``, by bisection on the closed-loop poles.

    Bisection relies on the stable set being one interval ``[n1, ...)``,
    which :func:`controllers.gpc_stability.gpc_stability_map` shows for the
    paper's model (every horizon scanned); ``None`` where ``n_max`` is unstable.
    """
    if not _stable(n_max, lam, error_units, a, b):
        return None
    lo, hi = 1, n_max          # invariant: hi stable
    if _stable(lo, lam, error_units, a, b):
        return lo
    while hi - lo > 1:         # invariant: lo unstable
        mid = (lo + hi) // 2
        if _stable(mid, lam, error_units, a, b):
            hi = mid
        else:
            lo = mid
    return hi


def gpc_to_dict(design: GPCDesign, sample_time_s: float, error_units: str, preview: bool) -> dict:
    """The GPC gain row, its CARIMA model and its RST form."""
    r = design.rst()
    _, poles = closed_loop_characteristic(design)
    return {
        "horizon": int(design.K.size), "lambda": float(design.lam), "Ts": float(sample_time_s),
        "error_units": error_units, "preview": bool(preview),
        "K": design.K.tolist(),
        "K_meaning": "du(t) = K (w - f): row of eq. (36) over the predictions y(t+1)..y(t+N), control horizon N",
        "A": design.a.tolist(), "B": design.b.tolist(),
        "carima": "A(z^-1) y(t) = B(z^-1) v(t-1) + e(t)/Delta, ascending powers of z^-1, y in error_units",
        "R": r.R.tolist(), "S": r.S.tolist(), "T": r.T.tolist(),
        "rst": "S(z^-1) du(t) = -R(z^-1) y(t) + T . [w(t+1) .. w(t+N)], du = (1 - z^-1) v",
        "closed_loop_poles": _pairs(poles),
        "spectral_radius": float(np.max(np.abs(poles))),
        "closed_loop_decay_rad_s": float(-math.log(np.max(np.abs(poles))) / sample_time_s),
    }
