"""The muscle's attachment and cable: a spring-damper in series with the muscle.

The tendon path MuJoCo measures (anchor - pulley - rim) is the muscle plus
its cable and end fittings.  Rigid (stiffness 0), the muscle length is that
path less the fixed offset.  Elastic, the muscle length ``s`` is a state of
its own, and the series element of stretch ``e = L - s`` (``L`` the path
less the offset) carries the tension

    F_t = k_t e + c_t (Ldot - sdot)      (while taut, ``F_t > 0``; else 0)

The muscle is massless, so its own tension (eq. (6) plus the braid terms,
``F_m + c_v sdot``) equals ``F_t`` at every instant; solved for ``sdot``:

    sdot = (k_t e + c_t Ldot - F_m) / (c_v + c_t)            (taut)
    sdot = -F_m / c_v                                       (slack)

which is an ODE for ``s`` (it needs ``c_v > 0``: the parameter check).
"""
from __future__ import annotations


def muscle_length_rate(stretch_m, path_rate_m_s, muscle_force_n, stiffness_n_m: float, damping_n_s_m: float,
                       muscle_damping_n_s_m: float):
    """``sdot`` of a massless muscle in series with an elastic attachment, m/s (see the module docstring)."""
    taut = stiffness_n_m * stretch_m + damping_n_s_m * path_rate_m_s - muscle_force_n
    sdot = taut / (muscle_damping_n_s_m + damping_n_s_m)
    if stiffness_n_m * stretch_m + damping_n_s_m * (path_rate_m_s - sdot) > 0.0:
        return sdot
    return -muscle_force_n / muscle_damping_n_s_m


def cable_tension_n(stretch_m, path_rate_m_s, sdot_m_s, stiffness_n_m: float, damping_n_s_m: float):
    """Tension of the series element, ``max(0, k_t e + c_t (Ldot - sdot))``, N."""
    f = stiffness_n_m * stretch_m + damping_n_s_m * (path_rate_m_s - sdot_m_s)
    return f if f > 0.0 else 0.0
