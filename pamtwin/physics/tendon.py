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

That ODE is stiff: linearized, ``s`` relaxes at the rate ``lambda = (k_t +
k_m) / (c_v + c_t)`` while taut (``k_m = dF_m/ds``, the muscle's own
stiffness) and ``k_m / c_v`` while slack; with a stiff cable and little
damping ``lambda h`` exceeds 2 for an explicit step ``h`` and the length
chatters (Euler at 0.5 ms: below ``c_v + c_t`` of about ``h k_t / 2``).
:func:`muscle_length_step_rate` gives the mean rate that lands an explicit
step on the exact solution of that linear relaxation towards an equilibrium
that moves with the path (``s_eq`` moves at ``r = Ldot k_t / (k_t + k_m)``
while taut, it stays while slack):

    s(h) - s(0) = h [phi sdot + (1 - phi) r],   phi = (1 - exp(-lambda h)) / (lambda h)

so the mode is integrated stably at any damping in its range, and for
``lambda h -> 0`` the rate is ``sdot`` itself.  (A frozen equilibrium, the
step of the friction states, would lag a moving path by half a step: with a
stiff cable that lag is a tension error.)
"""
from __future__ import annotations

import math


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


def length_mode_rate_1_s(taut: bool, stiffness_n_m: float, damping_n_s_m: float, muscle_damping_n_s_m: float,
                         muscle_stiffness_n_m: float) -> float:
    """The relaxation rate of the muscle length, 1/s: ``(k_t + k_m) / (c_v + c_t)`` taut, ``k_m / c_v`` slack."""
    km = muscle_stiffness_n_m if muscle_stiffness_n_m > 0.0 else 0.0
    if taut:
        return (stiffness_n_m + km) / (muscle_damping_n_s_m + damping_n_s_m)
    return km / muscle_damping_n_s_m


def muscle_length_step_rate(stretch_m, path_rate_m_s, muscle_force_n, muscle_stiffness_n_m: float,
                            stiffness_n_m: float, damping_n_s_m: float, muscle_damping_n_s_m: float, h_s: float):
    """The mean rate of ``s`` over a step ``h_s``, ``phi sdot + (1 - phi) r`` (module docstring), m/s.

    ``sdot`` is :func:`muscle_length_rate`; ``lambda`` is
    :func:`length_mode_rate_1_s` for the branch (taut or slack) ``sdot`` was
    taken on; ``r`` the equilibrium's rate on that branch.
    """
    sdot = muscle_length_rate(stretch_m, path_rate_m_s, muscle_force_n, stiffness_n_m, damping_n_s_m,
                              muscle_damping_n_s_m)
    taut_sdot = (stiffness_n_m * stretch_m + damping_n_s_m * path_rate_m_s - muscle_force_n) / (
        muscle_damping_n_s_m + damping_n_s_m)
    taut = stiffness_n_m * stretch_m + damping_n_s_m * (path_rate_m_s - taut_sdot) > 0.0   # muscle_length_rate's branch
    km = muscle_stiffness_n_m if muscle_stiffness_n_m > 0.0 else 0.0
    a = length_mode_rate_1_s(taut, stiffness_n_m, damping_n_s_m, muscle_damping_n_s_m, km) * h_s
    if a < 1e-9:
        return sdot
    phi = -math.expm1(-a) / a
    r = path_rate_m_s * stiffness_n_m / (stiffness_n_m + km) if taut else 0.0
    return phi * sdot + (1.0 - phi) * r
