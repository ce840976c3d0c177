"""Plate trajectories of the Delta (numpy): the Adept cycle with fifth-order profiles, and a circle.

A :class:`PlatePath` is sampled at the control period: plate position,
velocity and acceleration (base frame, m), and the joint references from the
inverse kinematics with their rates (``thetadot = J^-1 xdot``, ``thetaddot =
J^-1 (xddot - Jdot thetadot)``).  ``moves`` lists the rest-to-rest moves that
end at a pick or a place (the instants at which the metrics judge placement).

Adept cycle (D5, D6 of the reference notes' section 4): 25 mm up, 305 mm
across, 25 mm down, then back, with a dwell at each end (35 ms, the air
activation of D7).  Each of the three segments is a rest-to-rest
fifth-order profile ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero velocity
and acceleration at both ends); the vertical segments take ``vertical_share``
of a move's time each.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from pamtwin.robots.delta.kinematics import DeltaGeometry, inverse, jacobian, jacobian_dot

__all__ = ["PlatePath", "quintic", "adept_cycle", "circle", "hold"]


def quintic(tau):
    """``(s, ds/dtau, d2s/dtau2)`` of the rest-to-rest fifth-order profile on ``tau`` in [0, 1] (clipped)."""
    t = np.clip(np.asarray(tau, float), 0.0, 1.0)
    return (10 * t ** 3 - 15 * t ** 4 + 6 * t ** 5, 30 * t ** 2 - 60 * t ** 3 + 30 * t ** 4,
            60 * t - 180 * t ** 2 + 120 * t ** 3)


@dataclasses.dataclass(frozen=True)
class Move:
    t_start_s: float
    t_end_s: float
    target_m: tuple[float, float, float]
    kind: str          # "place", "pick" (the ends of a half-cycle) or "via"


@dataclasses.dataclass
class PlatePath:
    t_s: np.ndarray            # (n,)
    x_m: np.ndarray            # (n, 3)
    v_m_s: np.ndarray
    a_m_s2: np.ndarray
    moves: tuple[Move, ...] = ()
    cycle_time_s: float = math.nan
    theta_rad: np.ndarray | None = None
    thetadot_rad_s: np.ndarray | None = None
    thetaddot_rad_s2: np.ndarray | None = None

    def joints(self, g: DeltaGeometry) -> "PlatePath":
        """Fill the joint references (IK at every sample) and their rates; returns self."""
        n = len(self.t_s)
        th, thd, thdd = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        for i in range(n):
            th[i] = inverse(g, self.x_m[i])
            j = jacobian(g, th[i], self.x_m[i])
            thd[i] = np.linalg.solve(j, self.v_m_s[i])
            jd = jacobian_dot(g, th[i], thd[i], self.x_m[i], self.v_m_s[i])
            thdd[i] = np.linalg.solve(j, self.a_m_s2[i] - jd @ thd[i])
        self.theta_rad, self.thetadot_rad_s, self.thetaddot_rad_s2 = th, thd, thdd
        return self


def _segments(t: np.ndarray, pieces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Straight rest-to-rest pieces ``(t0, t1, x0, x1)`` (x held before the first and after each)."""
    x = np.empty((len(t), 3))
    v = np.zeros((len(t), 3))
    a = np.zeros((len(t), 3))
    x[:] = pieces[0][2]
    for t0, t1, x0, x1 in pieces:
        x0, x1 = np.asarray(x0, float), np.asarray(x1, float)
        after = t >= t0
        d = t1 - t0
        s, ds, dds = quintic((t[after] - t0) / d)
        x[after] = x0 + np.outer(s, x1 - x0)
        v[after] = np.outer(ds / d, x1 - x0)
        a[after] = np.outer(dds / (d * d), x1 - x0)
    return x, v, a


def adept_cycle(dt: float, cycle_time_s: float, cycles: int = 1, centre_m=(0.0, 0.0, -0.36), across_m: float = 0.305,
                up_m: float = 0.025, direction_deg: float = 0.0, dwell_s: float = 0.035,
                vertical_share: float = 0.25, settle_s: float = 0.2) -> PlatePath:
    """``cycles`` Adept cycles (there and back) of ``cycle_time_s`` each, starting at rest at the pick.

    The pick lies ``across_m / 2`` before ``centre_m`` along ``direction_deg`` (in the base's x-y plane),
    the place as far after it; ``settle_s`` of rest is added at the end.
    """
    half = cycle_time_s / 2
    move = half - dwell_s
    if not (move > 0 and 0 < vertical_share < 0.5):
        raise ValueError(f"cycle_time_s = {cycle_time_s}: must exceed twice the dwell ({2 * dwell_s} s)")
    c = np.asarray(centre_m, float)
    e = np.array([math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg)), 0.0])
    up = np.array([0.0, 0.0, up_m])
    ends = (c - e * across_m / 2, c + e * across_m / 2)
    tv, th = vertical_share * move, (1 - 2 * vertical_share) * move
    pieces, moves, t0 = [], [], 0.0
    for k in range(2 * cycles):
        a, b = ends[k % 2], ends[(k + 1) % 2]
        seq = [(a, a + up, tv), (a + up, b + up, th), (b + up, b, tv)]
        for i, (x0, x1, d) in enumerate(seq):
            pieces.append((t0, t0 + d, x0, x1))
            moves.append(Move(t0, t0 + d, tuple(x1), ("place" if k % 2 == 0 else "pick") if i == 2 else "via"))
            t0 += d
        t0 += dwell_s
    t = np.arange(int(math.floor((t0 + settle_s) / dt + 1e-9)) + 1) * dt
    x, v, a = _segments(t, pieces)
    return PlatePath(t, x, v, a, tuple(moves), cycle_time_s)


def circle(dt: float, radius_m: float, period_s: float, turns: int = 2, centre_m=(0.0, 0.0, -0.36),
           ramp_s: float | None = None, settle_s: float = 0.2) -> PlatePath:
    """A circle in the plate plane at constant speed after a smooth start: the angle follows a fifth-order
    profile up to speed over ``ramp_s`` (default one period), turns, and slows down the same way."""
    w = 2 * math.pi / period_s
    ramp = period_s if ramp_s is None else ramp_s
    # angle phi(t): ramp up (phi = w * ramp * integral of s), cruise, ramp down; total = turns * 2 pi
    cruise = turns * 2 * math.pi / w - ramp       # the two ramps together cover w * ramp of angle
    if cruise < 0:
        raise ValueError(f"turns = {turns}: too few for a ramp of {ramp} s at period {period_s} s")
    total = 2 * ramp + cruise
    t = np.arange(int(math.floor((total + settle_s) / dt + 1e-9)) + 1) * dt

    def speed(tt):   # phidot and phiddot
        s_up, ds_up, _ = quintic(tt / ramp)
        s_dn, ds_dn, _ = quintic((tt - ramp - cruise) / ramp)
        f = s_up - s_dn
        df = ds_up / ramp - ds_dn / ramp
        return w * f, w * df
    # phi by integrating the profile exactly: integral of s(tau) = 5/2 tau^4 - 3 tau^5 + tau^6
    def integ(tau):
        tau = np.clip(tau, 0, 1)
        return 2.5 * tau ** 4 - 3 * tau ** 5 + tau ** 6
    tu = t / ramp
    td = (t - ramp - cruise) / ramp
    phi = w * ramp * (integ(tu) + np.maximum(t / ramp - 1, 0)) - w * ramp * (integ(td) + np.maximum(td - 1, 0))
    phid, phidd = speed(t)
    c = np.asarray(centre_m, float)
    x = c + radius_m * np.stack([np.cos(phi) - 1, np.sin(phi), np.zeros_like(phi)], 1)
    v = radius_m * np.stack([-np.sin(phi) * phid, np.cos(phi) * phid, np.zeros_like(phi)], 1)
    a = radius_m * np.stack([-np.cos(phi) * phid ** 2 - np.sin(phi) * phidd,
                             -np.sin(phi) * phid ** 2 + np.cos(phi) * phidd, np.zeros_like(phi)], 1)
    end = Move(0.0, total, tuple(x[-1]), "place")
    return PlatePath(t, x, v, a, (end,), period_s)


def hold(dt: float, duration_s: float, x_m=(0.0, 0.0, -0.36)) -> PlatePath:
    """The plate held still at ``x_m``."""
    t = np.arange(int(math.floor(duration_s / dt + 1e-9)) + 1) * dt
    x = np.tile(np.asarray(x_m, float), (len(t), 1))
    return PlatePath(t, x, np.zeros_like(x), np.zeros_like(x), (Move(0.0, 0.0, tuple(x_m), "place"),), math.nan)
