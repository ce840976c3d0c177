"""Generic dynamic elements of the bench's non-idealities: lags, the spool filter, the play operator.

Each is the law in plain floats; the twin's kernels (:mod:`pamtwin.twin.kernels`)
evaluate the same expressions and ``tests/test_kernels.py`` pins them here.
"""
from __future__ import annotations

import math


def first_order_rate(y, x, tau_s: float):
    """A first-order lag ``tau dy/dt = x - y`` (e.g. a pressure sensor of time constant ``tau_s``), units/s."""
    return (x - y) / tau_s


def second_order_rates(x, xdot, x_cmd, omega_n_rad_s: float, zeta: float):
    """A unit-gain second-order filter ``x'' = wn^2 (x_cmd - x) - 2 zeta wn x'``: returns ``(x', x'')``.

    The spool of a proportional valve behind its position loop: Festo gives
    the MPYE's -3 dB corner (80 Hz for the G1/4 body), not its damping;
    with ``zeta = 1/sqrt(2)`` the corner is ``wn`` itself.
    """
    return xdot, omega_n_rad_s * omega_n_rad_s * (x_cmd - x) - 2.0 * zeta * omega_n_rad_s * xdot


def play(y, u, width):
    """The play (backlash) operator of total width ``width``: the output follows ``u`` only once
    ``u`` leaves the band ``[y - width/2, y + width/2]``; returns the new output.

    Rate-independent hysteresis of the valve's spool position against its
    set-point (Festo: at most 0.4 % of the stroke), applied once per control
    period to the commanded voltage.
    """
    h = 0.5 * width
    if u > y + h:
        return u - h
    if u < y - h:
        return u + h
    return y


def relaxation_rate(x, x_target, rate_1_s: float, h_s: float):
    """The mean rate that moves ``x`` exactly as ``dx/dt = rate (x_target - x)`` would over a step ``h_s``.

    ``(x_target - x) (1 - exp(-rate h)) / h``: with ``x_target`` and ``rate``
    frozen over the step, an explicit integrator that multiplies this by
    ``h`` lands on the exact solution, so the stiff relaxation of the
    friction models (Dahl, LuGre) never overshoots its target whatever the
    step; for ``rate h -> 0`` it tends to ``rate (x_target - x)``, the
    ODE's own right-hand side.
    """
    a = rate_1_s * h_s
    if a < 1e-9:
        return rate_1_s * (x_target - x)
    return (x_target - x) * (-math.expm1(-a)) / h_s
