"""An LQR position loop on the twin's built-in torque loop (a controller plug-in).

The outer loop sees the arm as the nominal plant's rigid body,
``I alpha'' = tau - M g d cos(alpha)`` (eq. 38); with the gravity torque
fed forward it is a double integrator, and the gain comes from the
discrete Riccati equation on the states (integral of the error, error,
rate).  The torque goes to the built-in allocation and H-infinity
pressure loops (:class:`pamtwin.run.plugins.TorqueCommand`).  Only the
measured angle is used: the rate is a filtered backward difference.

Select it from a scenario (``lqr-square.yaml`` next to this file)::

    controller: {type: python, entry: "lqr_position:LQRPosition", settings: {q_angle: 100000.0}}
"""
import math

import numpy as np
from scipy.linalg import solve_discrete_are

from pamtwin.run.plugins import PluginContext, TorqueCommand


class LQRPosition:
    def __init__(self, ctx: PluginContext, q_integral: float = 1.0e6, q_angle: float = 1.0e5, q_rate: float = 300.0,
                 r: float = 1.0, rate_cutoff_hz: float = 30.0, tau_limit_nm: float = 40.0):
        dt = ctx.dt_s
        self.dt, self.nominal, self.tau_limit = dt, ctx.nominal, tau_limit_nm
        # x = [integral of e, e, rate], e = angle - reference; u = angular acceleration (rad/s^2)
        a = np.array([[1.0, dt, 0.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        b = np.array([[0.0], [0.5 * dt * dt], [dt]])
        q = np.diag([q_integral, q_angle, q_rate])
        p = solve_discrete_are(a, b, q, np.array([[r]]))
        self.k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)[0]   # u = -k x
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * rate_cutoff_hz * dt)

    def reset(self, angle_rad, p1_pa, p2_pa):
        self.last, self.rate, self.integral = angle_rad, 0.0, 0.0

    def step(self, t_s, angle_ref_rad, angle_rad, p1_pa, p2_pa, future_ref_rad=None):
        self.rate += self.alpha * ((angle_rad - self.last) / self.dt - self.rate)
        self.last = angle_rad
        e = angle_rad - angle_ref_rad
        accel = -(self.k[0] * self.integral + self.k[1] * e + self.k[2] * self.rate)
        tau = self.nominal.inertia_kg_m2 * accel - self.nominal.gravity_torque_nm(angle_rad)
        tau = max(-self.tau_limit, min(self.tau_limit, tau))
        if abs(tau) < self.tau_limit:        # no wind-up while the torque saturates
            self.integral += e * self.dt
        return TorqueCommand(tau)
