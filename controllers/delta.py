"""Control of the PAM Delta robot: the nominal lumped Delta model, computed torque, the per-axis cascade, a PID baseline.

No MuJoCo: the nominal model is the classical simplified Delta of Codourey
(1998) and Olsson (2009) (D1, D2 of the reference notes' section 4), written
with numpy on the kinematics of :mod:`pamtwin.robots.delta.kinematics`:

* upper arms rigid about their axes; each forearm pair's mass ``m_fb`` split,
  a share ``r`` (:attr:`DeltaModel.elbow_share`) at the elbow and ``1 - r``
  on the plate; the forearms' own rotational inertia neglected; the plate
  translates only;
* ``I_b = I_axis + L_A^2 (m_elbow + r m_fb)`` with ``I_axis`` the pulley and
  upper arm about the axis (``n^2 I_rotor + I_arm`` of D1 with n = 1: the
  pulley is the "rotor");
* ``m_nt = m_plate + m_payload + 3 (1 - r) m_fb``;
* inverse dynamics by virtual work:
  ``tau = I_b thetaddot + b thetadot + tau_g(theta) + J^T m_nt (xddot - g)``,
  ``xddot = J thetaddot + Jdot thetadot``, ``tau_g = -(m_a L_A/2 + (m_elbow
  + r m_fb) L_A) g cos theta`` (the joint angle is below the horizontal).

:class:`DeltaCascade` runs the paper's cascade on each axis (Fig. 6 of Chikh
et al. 2010): a GPC with preview per axis on the joint references from the
inverse kinematics (-> ``v``, rad/s^2), the computed torque of the coupled
model ``tau = M(theta) v + h(theta, thetadot)``, and each axis's torque loop
(allocation, two H-infinity pressure loops, feedback linearization: the
testbed's :class:`controllers.cascade.TorqueLoop` on that axis's pulley).
:class:`DeltaPIDCascade` is the baseline: an independent PID per joint
producing the torque, on the same torque loops, with no model.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from pamtwin.robots.delta.kinematics import DeltaGeometry, jacobian, kinematic_state, kinematic_state_floats

from .errors import config_error
from .hinf import HinfResult
from .joints import JointCascade, JointCascadeConfig, JointOutput, JointTorqueLoops
from .nominal import NominalPlant
from .pid import PID

__all__ = ["DeltaModel", "DeltaOutput", "DeltaCascade", "DeltaCascadeConfig", "DeltaPIDCascade",
           "DeltaPIDConfig"]


@dataclasses.dataclass(frozen=True)
class DeltaModel:
    """The lumped Delta of D1/D2 (SI).  ``elbow_share`` is ``r``; ``axis_inertia_kg_m2`` is the pulley and
    the upper arm about a motor axis (not the elbow lump, which ``r`` adds)."""
    geometry: DeltaGeometry
    axis_inertia_kg_m2: float
    upper_arm_kg: float
    elbow_kg: float
    forearm_pair_kg: float
    plate_kg: float
    payload_kg: float = 0.0
    elbow_share: float = 2.0 / 3.0
    viscous_nm_s_rad: float = 0.0
    gravity_m_s2: float = 9.81

    def __post_init__(self):
        if not 0.0 <= self.elbow_share <= 1.0:
            raise config_error("elbow_share", self.elbow_share, "a share r in [0, 1]")
        for name in ("axis_inertia_kg_m2", "upper_arm_kg", "plate_kg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise config_error(name, v, "a finite number > 0")

    @property
    def arm_inertia_kg_m2(self) -> float:
        """``I_b = I_axis + L_A^2 (m_elbow + r m_fb)``."""
        la = self.geometry.upper_arm_m
        return self.axis_inertia_kg_m2 + la * la * (self.elbow_kg + self.elbow_share * self.forearm_pair_kg)

    @property
    def plate_mass_kg(self) -> float:
        """``m_nt = m_plate + m_payload + 3 (1 - r) m_fb``."""
        return self.plate_kg + self.payload_kg + 3 * (1 - self.elbow_share) * self.forearm_pair_kg

    def with_payload(self, payload_kg: float) -> "DeltaModel":
        return dataclasses.replace(self, payload_kg=float(payload_kg))

    def gravity_torque_nm(self, theta) -> np.ndarray:
        """``tau_g(theta)``: the arms' share of the torque that holds them still, N m per axis."""
        la = self.geometry.upper_arm_m
        moment = self.upper_arm_kg * la / 2 + (self.elbow_kg + self.elbow_share * self.forearm_pair_kg) * la
        return -moment * self.gravity_m_s2 * np.cos(np.asarray(theta, float))

    def mass_matrix(self, theta, p=None) -> np.ndarray:
        """``M(theta) = I_b 1 + m_nt J^T J``."""
        j = jacobian(self.geometry, theta, p)
        return self.arm_inertia_kg_m2 * np.eye(3) + self.plate_mass_kg * j.T @ j

    def bias_torque_nm(self, theta, thetadot, p=None) -> np.ndarray:
        """``h(theta, thetadot) = b thetadot + tau_g + J^T m_nt (Jdot thetadot - g)``."""
        th, thd = np.asarray(theta, float), np.asarray(thetadot, float)
        _, j, jd = kinematic_state(self.geometry, th, thd, p)
        return self._bias(th, thd, j, jd)

    def _bias(self, th, thd, j, jd):
        g = np.array([0.0, 0.0, -self.gravity_m_s2])
        return self.viscous_nm_s_rad * thd + self.gravity_torque_nm(th) + j.T @ (self.plate_mass_kg * (jd @ thd - g))

    def inverse_dynamics(self, theta, thetadot, thetaddot) -> np.ndarray:
        """The axis torques (N m) of the motion ``theta, thetadot, thetaddot``: ``M thetaddot + h``.

        In plain floats (it runs every control period): ``M = I_b 1 + m_nt J^T J``,
        ``h = b thetadot + tau_g + J^T m_nt (Jdot thetadot - g)``; tests/test_delta.py checks it
        against :meth:`mass_matrix` and :meth:`bias_torque_nm`.
        """
        th = [float(x) for x in np.ravel(theta)]
        thd = [float(x) for x in np.ravel(thetadot)]
        thdd = [float(x) for x in np.ravel(thetaddot)]
        _, j, jd = kinematic_state_floats(self.geometry, th, thd)
        mnt, g = self.plate_mass_kg, self.gravity_m_s2
        # plate acceleration xddot - g (g = (0, 0, -g)), times m_nt
        f = [mnt * (j[a][0] * thdd[0] + j[a][1] * thdd[1] + j[a][2] * thdd[2]
                    + jd[a][0] * thd[0] + jd[a][1] * thd[1] + jd[a][2] * thd[2]) for a in range(3)]
        f[2] += mnt * g
        la = self.geometry.upper_arm_m
        moment = (self.upper_arm_kg * la / 2 + (self.elbow_kg + self.elbow_share * self.forearm_pair_kg) * la) * g
        ib, b = self.arm_inertia_kg_m2, self.viscous_nm_s_rad
        return np.array([ib * thdd[i] + b * thd[i] - moment * math.cos(th[i])
                         + j[0][i] * f[0] + j[1][i] * f[1] + j[2][i] * f[2] for i in range(3)])


#: One sample of a Delta controller: six valve voltages (axis order a, b), six pressure references (Pa),
#: three torque references (N m), three accelerations asked of the joints (rad/s^2; NaN for the PID).
DeltaOutput = JointOutput
#: Settings of :class:`DeltaCascade` (the testbed's :class:`controllers.CascadeConfig`, per axis).
DeltaCascadeConfig = JointCascadeConfig


@dataclasses.dataclass(frozen=True)
class DeltaPIDConfig:
    """Gains of the baseline's independent joint PIDs (torque out, N m per rad)."""
    sample_time_s: float = 1e-3
    pm_pa: float = 101325.0 + 2.5e5
    kp_nm_rad: float = 400.0
    ki_nm_rad_s: float = 4000.0
    kd_nm_s_rad: float = 6.0
    derivative_filter_s: float = 0.003
    tau_limit_nm: float = 40.0
    pressure_feedforward: bool = True
    rate_filter_hz: float = 50.0


class DeltaCascade(JointCascade):
    """GPC per axis -> computed torque of the Delta -> per-axis allocation and H-infinity pressure loops -> valves:
    :class:`controllers.joints.JointCascade` on the three axes with the lumped :class:`DeltaModel`."""

    def __init__(self, model: DeltaModel, axes: Sequence[NominalPlant], mid_angles_rad: Sequence[float],
                 hinf: HinfResult, config: JointCascadeConfig | None = None):
        if len(axes) != 3 or len(mid_angles_rad) != 3:
            raise config_error("axes", len(axes), "three axis plants and three mid angles")
        super().__init__(model, axes, mid_angles_rad, hinf, config)


class DeltaPIDCascade:
    """Independent joint PID cascades: a PID per joint -> torque -> the same per-axis torque loops (no model)."""

    def __init__(self, axes: Sequence[NominalPlant], mid_angles_rad: Sequence[float], hinf: HinfResult,
                 config: DeltaPIDConfig | None = None):
        c = self.config = config or DeltaPIDConfig()
        if not c.tau_limit_nm > 0:
            raise config_error("tau_limit_nm", c.tau_limit_nm, "a number > 0")
        self.axes = JointTorqueLoops(axes, mid_angles_rad, hinf, c.pm_pa, c.sample_time_s, c.pressure_feedforward,
                          c.rate_filter_hz)
        self.pid = [PID(c.kp_nm_rad, c.ki_nm_rad_s, c.kd_nm_s_rad, c.sample_time_s, c.derivative_filter_s,
                        -c.tau_limit_nm, c.tau_limit_nm) for _ in range(3)]
        self.horizon = 0

    def reset(self, theta, pressures_pa=None) -> None:
        for pid in self.pid:
            pid.reset()
        self.axes.reset(theta)

    def rest_pressures(self, theta) -> list[float]:
        """The allocation's pressures (Pa) for zero torque at ``theta`` (the PID has no model of gravity)."""
        return self.axes.rest_pressures(np.zeros(3), theta)

    def step(self, t_s: float, theta_ref, theta, pressures_pa, future_ref=None) -> DeltaOutput:
        omega = self.axes.rate(theta)
        tau = [self.pid[k].step(float(theta_ref[k]), float(theta[k])) for k in range(3)]
        u, pref = self.axes.valves(tau, theta, omega, pressures_pa)
        return DeltaOutput(u, pref, tuple(tau), (math.nan,) * 3, tuple(omega))
