"""Friction with memory: the muscles' braid (Dahl) and the joint's bearing (LuGre).

Muscle braid friction and force hysteresis
------------------------------------------
Festo states the fluidic muscle has no sliding parts and no stick-slip, and
the PAM literature models its force-length loops as rate-independent
(Maxwell-slip, Prandtl-Ishlinskii, Duhem-type; ``shared reference`` section 2).
We take the Dahl model, the simplest Duhem-type operator: one state, the
friction force ``F_h`` (N), with

    dF_h/dt = k_h sdot (1 - F_h / F_c(p) sgn(sdot))            (Dahl 1968)

a force that rises with slope ``k_h`` after every reversal of the muscle's
length rate ``sdot`` and saturates at ``+/-F_c(p)``; it depends on the path
only, not on the speed.  Its limit grows with the pressure as the braid's
dry friction does in Tondu & Lopez (2000):
``F_c(p) = f_0 + f_1 (p - p0)^+``.  It adds to the tension while the muscle
is stretched and subtracts while it contracts (it opposes the motion), so a
quasi-static loop has the width ``2 F_c(p)``.  One Maxwell-slip element
would give the same loop with a kink; the Dahl form is smooth, so an
independent ODE integration can check it.

A viscous term ``c_v sdot`` (Reynolds et al. 2003's damper in the
three-element model) is the rate-dependent part.

Joint friction (LuGre)
----------------------
The bearing's dry friction, with stiction (breakaway above the running
torque, up to about 2x for rolling bearings), is the LuGre model
(Canudas de Wit et al., 1995), a bristle deflection ``z`` (rad):

    g(v)  = tau_c + (tau_s - tau_c) exp(-(v/v_s)^2)
    dz/dt = v - sigma0 |v| z / g(v)
    tau_f = -(sigma0 z + sigma1 dz/dt + sigma2 v)

Below the breakaway torque ``tau_s`` the joint sticks (the bristles deflect
elastically, ``|sigma0 z| <= tau_s``); sliding, the torque tends to
``g(v) + sigma2 |v|``, opposite ``v``.
"""
from __future__ import annotations

import math


def braid_friction_limit_n(p_pa, atmospheric_pa: float, f0_n: float, f1_n_pa: float):
    """The Dahl limit ``F_c(p) = f_0 + f_1 (p - p0)^+`` of the braid friction, N."""
    g = p_pa - atmospheric_pa
    return f0_n + f1_n_pa * (g if g > 0.0 else 0.0)


def dahl_rate(f_n, sdot_m_s, stiffness_n_m: float, limit_n):
    """The Dahl law ``dF/dt = k sdot (1 - F/F_c sgn(sdot))``, N/s (0 at ``sdot = 0``)."""
    if sdot_m_s == 0.0:
        return 0.0
    sgn = 1.0 if sdot_m_s > 0.0 else -1.0
    return stiffness_n_m * sdot_m_s * (1.0 - f_n / limit_n * sgn)


def dahl_target(sdot_m_s, stiffness_n_m: float, limit_n):
    """The Dahl law as a relaxation ``dF/dt = a (F_target - F)``: returns ``(F_target, a)``.

    ``a = k |sdot| / F_c`` and ``F_target = F_c sgn(sdot)``; see
    :func:`pamtwin.physics.elements.relaxation_rate` for the exact step.
    """
    if sdot_m_s == 0.0:
        return 0.0, 0.0
    return (limit_n if sdot_m_s > 0.0 else -limit_n), stiffness_n_m * abs(sdot_m_s) / limit_n


def lugre_g(v_rad_s, coulomb_nm: float, stiction_nm: float, stribeck_rad_s: float):
    """The LuGre steady friction level ``g(v) = tau_c + (tau_s - tau_c) exp(-(v/v_s)^2)``, N m."""
    r = v_rad_s / stribeck_rad_s
    return coulomb_nm + (stiction_nm - coulomb_nm) * math.exp(-r * r)


def lugre_z_rate(z_rad, v_rad_s, sigma0_nm_rad: float, g_nm):
    """The bristle law ``dz/dt = v - sigma0 |v| z / g(v)``, rad/s."""
    return v_rad_s - sigma0_nm_rad * abs(v_rad_s) * z_rad / g_nm


def lugre_target(v_rad_s, sigma0_nm_rad: float, g_nm):
    """The bristle law as a relaxation ``dz/dt = a (z_target - z)``: ``(g sgn(v) / sigma0, sigma0 |v| / g)``."""
    if v_rad_s == 0.0:
        return 0.0, 0.0
    return (g_nm if v_rad_s > 0.0 else -g_nm) / sigma0_nm_rad, sigma0_nm_rad * abs(v_rad_s) / g_nm


def lugre_torque_nm(z_rad, zdot_rad_s, v_rad_s, sigma0_nm_rad: float, sigma1_nm_s_rad: float, sigma2_nm_s_rad: float):
    """The LuGre friction torque on the joint, ``-(sigma0 z + sigma1 dz/dt + sigma2 v)``, N m."""
    return -(sigma0_nm_rad * z_rad + sigma1_nm_s_rad * zdot_rad_s + sigma2_nm_s_rad * v_rad_s)
