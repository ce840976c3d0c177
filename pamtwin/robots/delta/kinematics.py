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
           "kinematic_state_floats", "elbows"]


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
        object.__setattr__(self, "_radial_floats", tuple(tuple(float(x) for x in row[:2]) for row in self.radial))

    #: Rows ``u_i``: the radial unit vector of each axis.
    radial: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    #: Rows ``t_i``: the direction of each motor axis.
    tangent: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    _radial_floats: tuple = dataclasses.field(init=False, repr=False, compare=False)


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
    """``(p, J, Jdot)`` at ``theta, thetadot`` in one pass (the computed torque's every-period need).

    ``p`` given: the plate position to use (default: the forward kinematics).
    """
    pp, j, jd = kinematic_state_floats(g, [float(x) for x in np.ravel(theta)], [float(x) for x in np.ravel(thetadot)],
                                       None if p is None else [float(x) for x in np.ravel(p)])
    return np.array(pp), np.array(j), np.array(jd)


def kinematic_state_floats(g: DeltaGeometry, th: list, thd: list, p: list | None = None):
    """:func:`kinematic_state` in plain floats (nested lists): the same algebra as :func:`forward`,
    :func:`jacobian` and :func:`jacobian_dot`, some ten times cheaper than numpy on 3-vectors, for the
    controller's every period.  ``tests/test_delta.py`` checks it against the numpy functions and
    against numerical derivatives."""
    la, r = g.upper_arm_m, g.plate_radius_m
    u = g._radial_floats
    cs = [math.cos(x) for x in th]
    sn = [math.sin(x) for x in th]
    # sphere centres c_i = B_i - r u_i
    c = []
    for i in range(3):
        rho = g.base_radius_m - r + la * cs[i]
        c.append((rho * u[i][0], rho * u[i][1], -la * sn[i]))
    if p is None:
        p = _spheres(c, g.forearm_m, th)
    px, py, pz = p
    e = [(px - ci[0], py - ci[1], pz - ci[2]) for ci in c]                  # B_i -> C_i
    db = [(-la * sn[i] * u[i][0], -la * sn[i] * u[i][1], -la * cs[i]) for i in range(3)]
    einv = _inv3_floats(e)
    dg = [e[i][0] * db[i][0] + e[i][1] * db[i][1] + e[i][2] * db[i][2] for i in range(3)]
    j = [[einv[a][i] * dg[i] for i in range(3)] for a in range(3)]
    pdot = [j[a][0] * thd[0] + j[a][1] * thd[1] + j[a][2] * thd[2] for a in range(3)]
    edot = [(pdot[0] - db[i][0] * thd[i], pdot[1] - db[i][1] * thd[i], pdot[2] - db[i][2] * thd[i]) for i in range(3)]
    ddb = [(-la * thd[i] * cs[i] * u[i][0], -la * thd[i] * cs[i] * u[i][1], la * thd[i] * sn[i]) for i in range(3)]
    dgd = [edot[i][0] * db[i][0] + edot[i][1] * db[i][1] + edot[i][2] * db[i][2]
           + e[i][0] * ddb[i][0] + e[i][1] * ddb[i][1] + e[i][2] * ddb[i][2] for i in range(3)]
    # Jdot = E^-1 (diag(dgd) - Edot J)
    ej = [[edot[i][0] * j[0][k] + edot[i][1] * j[1][k] + edot[i][2] * j[2][k] for k in range(3)] for i in range(3)]
    rhs = [[(dgd[i] if i == k else 0.0) - ej[i][k] for k in range(3)] for i in range(3)]
    jd = [[einv[a][0] * rhs[0][k] + einv[a][1] * rhs[1][k] + einv[a][2] * rhs[2][k] for k in range(3)]
          for a in range(3)]
    return [px, py, pz], j, jd


def _spheres(c, lb, th):
    """The lower intersection of the three spheres of radius ``lb`` about ``c`` (plain floats)."""
    (a0, a1, a2), (b0, b1, b2), (d0, d1, d2) = c
    n0 = (2 * (b0 - a0), 2 * (b1 - a1), 2 * (b2 - a2))
    n1 = (2 * (d0 - a0), 2 * (d1 - a1), 2 * (d2 - a2))
    ca = a0 * a0 + a1 * a1 + a2 * a2
    h0 = b0 * b0 + b1 * b1 + b2 * b2 - ca
    h1 = d0 * d0 + d1 * d1 + d2 * d2 - ca
    w = (n0[1] * n1[2] - n0[2] * n1[1], n0[2] * n1[0] - n0[0] * n1[2], n0[0] * n1[1] - n0[1] * n1[0])
    ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    if ww < 1e-24:
        raise KinematicsError(f"joint angles {list(th)} rad: sphere centres are collinear")
    x1 = (n1[1] * w[2] - n1[2] * w[1], n1[2] * w[0] - n1[0] * w[2], n1[0] * w[1] - n1[1] * w[0])
    x2 = (w[1] * n0[2] - w[2] * n0[1], w[2] * n0[0] - w[0] * n0[2], w[0] * n0[1] - w[1] * n0[0])
    p0 = [(h0 * x1[k] + h1 * x2[k]) / ww for k in range(3)]
    q = (p0[0] - a0, p0[1] - a1, p0[2] - a2)
    bb = 2 * (q[0] * w[0] + q[1] * w[1] + q[2] * w[2])
    cc = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] - lb * lb
    disc = bb * bb - 4 * ww * cc
    if disc < 0:
        raise KinematicsError(f"joint angles {list(th)} rad: the legs do not meet")
    sq = math.sqrt(disc)
    s1, s2 = (-bb + sq) / (2 * ww), (-bb - sq) / (2 * ww)
    z1, z2 = p0[2] + s1 * w[2], p0[2] + s2 * w[2]
    s = s1 if z1 < z2 else s2
    return [p0[0] + s * w[0], p0[1] + s * w[1], p0[2] + s * w[2]]


def _inv3_floats(e):
    """Inverse of the 3x3 matrix with rows ``e`` (plain floats), by cofactors."""
    (a, b, c), (d, f, h), (k, m, n) = e
    c00, c01, c02 = f * n - h * m, h * k - d * n, d * m - f * k
    det = a * c00 + b * c01 + c * c02
    if abs(det) < 1e-18:
        raise KinematicsError("singular pose: the forearms' directions are coplanar")
    return [[c00 / det, (c * m - b * n) / det, (b * h - c * f) / det],
            [c01 / det, (a * n - c * k) / det, (c * d - a * h) / det],
            [c02 / det, (b * k - a * m) / det, (a * f - b * d) / det]]
