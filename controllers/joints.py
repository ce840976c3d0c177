"""The paper's cascade on each joint of a many-joint PAM robot: a GPC per joint, the robot's computed torque,
and each joint's torque loop (allocation, two H-infinity pressure loops, feedback linearization).

No MuJoCo.  A robot's own mechanics come in as a ``model`` with
``inverse_dynamics(theta, thetadot, thetaddot) -> torques`` (and, for the
comparison without coupling, ``arm_inertia_kg_m2`` and
``gravity_torque_nm(theta)``); each joint's muscles, valves and pulley as a
:class:`~controllers.nominal.NominalPlant` (its inertia is not used: the
model holds the mechanics).  The Delta's controller
(:mod:`controllers.delta`) is this cascade on three joints with the lumped
Delta model; a 2-link arm's is this cascade on two.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple, Sequence

import numpy as np

from .cascade import AngleRateFilter, TorqueLoop
from .errors import config_error
from .gpc import GPC
from .hinf import HinfResult
from .nominal import NominalPlant

__all__ = ["JointCascade", "JointCascadeConfig", "JointOutput", "JointTorqueLoops"]


class JointOutput(NamedTuple):
    """One sample of a many-joint controller: valve voltages and pressure references (two per joint, muscle a
    then b), torque references (N m), accelerations asked of the joints (rad/s^2; NaN for a PID), rates."""
    u_v: tuple
    p_ref_pa: tuple
    tau_ref_nm: tuple
    v_rad_s2: tuple
    angle_rate_rad_s: tuple


@dataclasses.dataclass(frozen=True)
class JointCascadeConfig:
    """Settings of :class:`JointCascade` (the testbed's :class:`controllers.CascadeConfig`, per joint)."""
    sample_time_s: float = 1e-3
    pm_pa: float = 101325.0 + 2.5e5
    gpc_horizon: int = 100
    gpc_lambda: float = 1e-6
    gpc_error_units: str = "rad"
    gpc_preview: bool = True
    v_limit_rad_s2: float | None = None
    pressure_feedforward: bool = True
    rate_filter_hz: float = 50.0
    computed_torque: bool = True    # False: tau = I_b v + tau_g only (no coupling), for comparison


class JointTorqueLoops:
    """The per-joint torque loops and rate filters of a many-joint controller (the testbed's, on each joint)."""

    def __init__(self, axes: Sequence[NominalPlant], mid_angles_rad: Sequence[float], hinf: HinfResult, pm_pa: float,
                 dt: float, feedforward: bool, rate_hz: float):
        if len(axes) < 1 or len(mid_angles_rad) != len(axes):
            raise config_error("axes", len(axes), "one plant and one mid angle per joint")
        self.n = n = len(axes)
        self.mid = [float(x) for x in mid_angles_rad]
        self.loops = [TorqueLoop(a, hinf, pm_pa, dt, feedforward) for a in axes]
        self.rates = [AngleRateFilter(dt, rate_hz) for _ in range(n)]

    def reset(self, theta) -> None:
        for k in range(self.n):
            self.loops[k].reset()
            self.rates[k].reset(float(theta[k]))

    def rest_pressures(self, tau, theta) -> list[float]:
        """The allocation's pressures (Pa) for the torques ``tau`` at rest at ``theta``: two per joint, a then b."""
        out = []
        for k in range(self.n):
            loop = self.loops[k]
            s1, s2 = loop.nominal.muscle_lengths_m(float(theta[k]) - self.mid[k])
            alloc = loop.allocator.step(float(tau[k]), s1, s2)
            out += [alloc.p1_ref_pa, alloc.p2_ref_pa]
        return out

    def rate(self, theta) -> list[float]:
        return [self.rates[k].step(float(theta[k])) for k in range(self.n)]

    def pressure_valves(self, p_ref, theta, omega, p):
        """The valve voltages of the pressure loops alone, on pressure references ``p_ref`` (two per joint)."""
        u = []
        for k in range(self.n):
            loop = self.loops[k]
            s1, s2 = loop.nominal.muscle_lengths_m(float(theta[k]) - self.mid[k])
            u += loop.pressure_step(float(p_ref[2 * k]), float(p_ref[2 * k + 1]), omega[k], p[2 * k], p[2 * k + 1],
                                    s1, s2)[2:]
        return tuple(u)

    def valves(self, tau, theta, omega, p):
        u, pref = [], []
        for k in range(self.n):
            # the testbed's torque loop on this axis's pulley: its angle is the joint's less the mid angle
            alloc, _, _, u1, u2 = self.loops[k].step(float(tau[k]), float(theta[k]) - self.mid[k], omega[k],
                                                     p[2 * k], p[2 * k + 1])
            u += [u1, u2]
            pref += [alloc.p1_ref_pa, alloc.p2_ref_pa]
        return tuple(u), tuple(pref)


class JointCascade:
    """GPC per joint -> the robot's computed torque -> per-joint allocation and H-infinity pressure loops -> valves.

    ``model``: the robot's mechanics (module docstring); ``axes``: each joint's :class:`NominalPlant` (its
    muscles, valves and pulley; its inertia is not used); ``mid_angles_rad``: the joint angles at which each
    joint's muscles have ``length_at_zero_m``.
    """

    def __init__(self, model, axes: Sequence[NominalPlant], mid_angles_rad: Sequence[float],
                 hinf: HinfResult, config: JointCascadeConfig | None = None):
        c = self.config = config or JointCascadeConfig()
        self.model = model
        self.axes = JointTorqueLoops(axes, mid_angles_rad, hinf, c.pm_pa, c.sample_time_s, c.pressure_feedforward,
                          c.rate_filter_hz)
        self.gpc = [GPC(horizon=c.gpc_horizon, lam=c.gpc_lambda, error_units=c.gpc_error_units,
                        preview=c.gpc_preview, v_limit_rad_s2=c.v_limit_rad_s2) for _ in range(self.axes.n)]
        self.horizon = c.gpc_horizon

    def reset(self, theta, pressures_pa=None) -> None:
        for k in range(self.axes.n):
            self.gpc[k].reset(float(theta[k]), 0.0)
        self.axes.reset(theta)

    def rest_pressures(self, theta) -> list[float]:
        """The pressures (Pa) that hold the robot still at ``theta`` on the nominal model (a start without a kick)."""
        return self.axes.rest_pressures(self.model.inverse_dynamics(theta, np.zeros(self.axes.n), np.zeros(self.axes.n)), theta)

    def step(self, t_s: float, theta_ref, theta, pressures_pa, future_ref=None, tau_extra_nm=None) -> JointOutput:
        """``theta_ref`` (n,), ``theta`` (n,), ``pressures_pa`` (2n,), ``future_ref`` (h, n) or None;
        ``tau_extra_nm`` (n,) a torque added to the computed torque before the allocation (None: none)."""
        omega = self.axes.rate(theta)
        v = [self.gpc[k].step(float(theta_ref[k]), float(theta[k]),
                              None if future_ref is None else future_ref[:, k]) for k in range(self.axes.n)]
        if self.config.computed_torque:
            tau = self.model.inverse_dynamics(theta, omega, v)
        else:
            tau = self.model.arm_inertia_kg_m2 * np.asarray(v) + self.model.gravity_torque_nm(theta)
        if tau_extra_nm is not None:
            tau = [float(x) + float(e) for x, e in zip(tau, tau_extra_nm)]
        u, pref = self.axes.valves(tau, theta, omega, pressures_pa)
        return JointOutput(u, pref, tuple(float(x) for x in tau), tuple(v), tuple(omega))
