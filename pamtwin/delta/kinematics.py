"""Kinematics of the rotary Delta (Clavel) robot, numpy only (no MuJoCo).

Frame and conventions
---------------------
Base frame: origin at the centre of the base, ``z`` up.  Axis ``i`` sits at
azimuth ``phi_i`` (0, 120, 240 deg): radial unit vector ``u_i = (cos phi_i,
sin phi_i, 0)``, motor axis through ``A_i = R u_i`` along the tangent
``t_i = (-sin phi_i, cos phi_i, 0)``.  The joint angle ``theta_i`` is the
upper arm's angle *below* the horizontal (0 = pointing radially outward,
positive = down), so the elbow (centre of the parallelogram's upper bar) is
``B_i = A_i + L_A (cos theta_i u_i - sin theta_i z)``.  The plate translates
only (the parallelograms keep it parallel to the base); its centre ``P``
carries the attachment ``C_i = P + r u_i``.  The one constraint per leg is
``|C_i - B_i| = L_B`` (Clavel 1991; Codourey 1998, D1 in the reference
file's section 4).

Inverse kinematics is closed form per leg; forward kinematics intersects
the three spheres of radius ``L_B`` around ``B_i - r u_i``; the Jacobian
``xdot = J thetadot`` follows from differentiating the three constraints.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["DeltaGeometry", "KinematicsError", "inverse", "forward", "jacobian", "jacobian_dot", "kinematic_state",
           "elbows"]


class KinematicsError(ValueError):
    """A plate position outside the reach of the legs, or joint angles with no assembly."""


@dataclasses.dataclass(frozen=True)
class DeltaGeometry:
    """The dimensions that fix the kinematics (m, rad).

    ``base_radius_m`` R: centre of the base to a motor axis; ``plate_radius_m`` r:
    centre of the plate to a forearm's lower bar; ``upper_arm_m`` L_A: motor axis to
    elbow; ``forearm_m`` L_B: elbow to plate (the parallelogram's long side);
    ``azimuths_rad``: of the three axes.
    """
    base_radius_m: float
    plate_radius_m: float
    upper_arm_m: float
    forearm_m: float
    azimuths_rad: tuple[float, float, float] = (0.0, 2 * math.pi / 3, 4 * math.pi / 3)

    def __post_init__(self):
        # the axes' unit vectors, computed once: every kinematic function uses them
        a = np.asarray(self.azimuths_rad, float)
        object.__setattr__(self, "radial", np.stack([np.cos(a), np.sin(a), np.zeros(3)], axis=1))
        object.__setattr__(self, "tangent", np.stack([-np.sin(a), np.cos(a), np.zeros(3)], axis=1))

    #: Rows ``u_i``: the radial unit vector of each axis.
    radial: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    #: Rows ``t_i``: the direction of each motor axis.
    tangent: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)


_Z = np.array([0.0, 0.0, 1.0])


def _cross(a, b) -> np.ndarray:
    """``a x b`` of two 3-vectors (numpy's cross costs ~20 us on vectors this small)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def elbows(g: DeltaGeometry, theta: np.ndarray) -> np.ndarray:
    """Rows ``B_i``: elbow positions (centre of each upper bar) at joint angles ``theta`` (rad)."""
    th = np.asarray(theta, float).reshape(3)
    u = g.radial
    return g.base_radius_m * u + g.upper_arm_m * (np.cos(th)[:, None] * u - np.sin(th)[:, None] * _Z)


def inverse(g: DeltaGeometry, p: np.ndarray) -> np.ndarray:
    """Joint angles (rad) that put the plate centre at ``p`` (m, base frame); elbows out.

    Per leg, with ``D = p.u_i + r - R``, ``y = p.t_i``: ``(D - L_A cos th)^2 + y^2 +
    (z + L_A sin th)^2 = L_B^2``, i.e. ``a cos th + b sin th = K`` with ``a = 2 L_A D``,
    ``b = -2 L_A z``, ``K = D^2 + y^2 + z^2 + L_A^2 - L_B^2``; the root taken is the one
    whose elbow lies outside the line from the axis to the plate attachment.
    """
    p = np.asarray(p, float).reshape(3)
    la, lb = g.upper_arm_m, g.forearm_m
    out = np.empty(3)
    for i, (u, t) in enumerate(zip(g.radial, g.tangent)):
        d = p @ u + g.plate_radius_m - g.base_radius_m
        y = p @ t
        z = p[2]
        a, b = 2 * la * d, -2 * la * z
        k = d * d + y * y + z * z + la * la - lb * lb
        rho = math.hypot(a, b)
        if rho == 0 or abs(k) > rho:
            raise KinematicsError(f"plate position {p.tolist()} m: out of reach of leg {i + 1}")
        out[i] = math.atan2(b, a) - math.acos(k / rho)
    return _wrap(out)


def _wrap(th: np.ndarray) -> np.ndarray:
    return (th + math.pi) % (2 * math.pi) - math.pi


def forward(g: DeltaGeometry, theta: np.ndarray) -> np.ndarray:
    """Plate centre (m) at joint angles ``theta`` (rad): the lower intersection of three spheres."""
    c = elbows(g, theta) - g.plate_radius_m * g.radial     # sphere centres
    lb = g.forearm_m
    # subtract sphere 0 from 1 and 2: two planes n_k . p = h_k, whose line is p0 + s w
    n = 2 * (c[1:] - c[0])
    h = (c[1:] ** 2).sum(1) - (c[0] ** 2).sum()
    w = _cross(n[0], n[1])
    ww = float(w @ w)
    if ww < 1e-24:
        raise KinematicsError(f"joint angles {np.asarray(theta).tolist()} rad: sphere centres are collinear")
    p0 = (h[0] * _cross(n[1], w) + h[1] * _cross(w, n[0])) / ww
    # |p0 + s w - c0|^2 = lb^2
    q = p0 - c[0]
    bb, cc = 2 * float(q @ w), float(q @ q) - lb * lb
    disc = bb * bb - 4 * ww * cc
    if disc < 0:
        raise KinematicsError(f"joint angles {np.asarray(theta).tolist()} rad: the legs do not meet")
    s1, s2 = (-bb + math.sqrt(disc)) / (2 * ww), (-bb - math.sqrt(disc)) / (2 * ww)
    a, b = p0 + s1 * w, p0 + s2 * w
    return a if a[2] < b[2] else b


def _inv3(e: np.ndarray) -> np.ndarray:
    """Inverse of a 3x3 matrix by its cofactors (rows e_i): columns e1 x e2, e2 x e0, e0 x e1 over det."""
    c = np.stack([_cross(e[1], e[2]), _cross(e[2], e[0]), _cross(e[0], e[1])], axis=1)
    det = float(e[0] @ c[:, 0])
    if abs(det) < 1e-18:
        raise KinematicsError("singular pose: the forearms' directions are coplanar")
    return c / det


def _constraint_rows(g: DeltaGeometry, theta: np.ndarray, p: np.ndarray):
    th = np.asarray(theta, float).reshape(3)
    u = g.radial
    e = np.asarray(p, float).reshape(1, 3) + g.plate_radius_m * u - elbows(g, th)       # B_i -> C_i
    db = g.upper_arm_m * (-np.sin(th)[:, None] * u - np.cos(th)[:, None] * _Z)          # dB_i/dtheta_i
    return e, db


def jacobian(g: DeltaGeometry, theta: np.ndarray, p: np.ndarray | None = None) -> np.ndarray:
    """``J`` with ``pdot = J thetadot`` (m/rad), from ``e_i . pdot = e_i . dB_i/dtheta_i thetadot_i``."""
    p = forward(g, theta) if p is None else p
    e, db = _constraint_rows(g, theta, p)
    return _inv3(e) * (e * db).sum(1)[None, :]


def jacobian_dot(g: DeltaGeometry, theta: np.ndarray, thetadot: np.ndarray, p: np.ndarray | None = None,
                 pdot: np.ndarray | None = None) -> np.ndarray:
    """``dJ/dt``, so that ``pddot = J thetaddot + Jdot thetadot``.

    From ``E J = Dg`` (``E`` rows ``e_i``, ``Dg = diag(e_i . b_i)``, ``b_i = dB_i/dtheta_i``):
    ``Edot J + E Jdot = Dgdot`` with ``edot_i = pdot - b_i thetadot_i`` and
    ``d/dt (e_i . b_i) = edot_i . b_i + e_i . bdot_i``, ``bdot_i = -L_A thetadot_i (cos th u_i - sin th z)``.
    """
    return kinematic_state(g, theta, thetadot, p)[2]


def kinematic_state(g: DeltaGeometry, theta: np.ndarray, thetadot: np.ndarray, p: np.ndarray | None = None):
    """``(p, J, Jdot)`` at ``theta, thetadot`` in one pass (the computed torque's every-period need)."""
    th = np.asarray(theta, float).reshape(3)
    thd = np.asarray(thetadot, float).reshape(3)
    p = forward(g, th) if p is None else np.asarray(p, float)
    e, db = _constraint_rows(g, th, p)
    einv = _inv3(e)
    j = einv * (e * db).sum(1)[None, :]
    pdot = j @ thd
    u = g.radial
    ddb = -g.upper_arm_m * (np.cos(th)[:, None] * u - np.sin(th)[:, None] * _Z) * thd[:, None]
    edot = pdot[None, :] - db * thd[:, None]
    dg = (edot * db).sum(1) + (e * ddb).sum(1)
    jd = einv * dg[None, :] - einv @ (edot @ j)
    return p, j, jd
