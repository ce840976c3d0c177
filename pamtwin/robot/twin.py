"""The twin of any robot of the package: :class:`pamtwin.twin.core.Twin` on the robot's scene, read by joint name."""
from __future__ import annotations

import math
from typing import Sequence

import mujoco
import numpy as np

from pamtwin.errors import ParameterError
from pamtwin.twin.core import Twin
from pamtwin.twin.model import payload_geoms, set_payload_mass

__all__ = ["RobotTwin"]


class RobotTwin:
    """The PAM physics of every muscle (the Twin's), read and set by the robot's joint names.

    It has what the one loop reads (``readout``, ``angle_rad`` and ``velocity_rad_s`` of the first
    joint, for ``/pam/sample``; ``payload_kg``, ``step``, ``control_dt_s``, ``n_muscles``) and
    ``angles_rad()``, ``velocities_rad_s()`` and ``sensor_pressures_pa()`` for a controller.
    """

    def __init__(self, setup, model=None):
        self.setup, self.spec = setup, setup.spec
        self.robot = setup.spec           # as every twin names its robot's description
        self.core = Twin(setup.params, model=model or setup.spec.scene_path)
        self.model, self.data, self.physics = self.core.model, self.core.data, self.core.physics
        ix = self.ix = setup.spec.indices(self.model)
        self.qadr, self.dadr = list(ix.qpos_adr), list(ix.dof_adr)
        self._payload_body = ix.payload_body
        self._payload_geoms = payload_geoms(self.model, ix.payload_body)
        self._scratch = mujoco.MjData(self.model)
        self.n_muscles, self.control_dt_s = self.core.n_muscles, self.core.control_dt_s
        self.payload_kg = 0.0
        self.bind(self.model)
        self.reset()

    def bind(self, model) -> None:
        """What a robot's own twin reads of the compiled model before the first reset (nothing here)."""

    def close(self) -> None:
        self.core.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def reset(self, theta: Sequence[float] | None = None, pressures_pa: Sequence[float] | None = None,
              payload_kg: float = 0.0) -> None:
        """At rest at joint angles ``theta`` (default 0), the muscles at ``pressures_pa`` (default atmospheric)."""
        n = len(self.qadr)
        th = np.zeros(n) if theta is None else np.asarray(theta, float).reshape(n)
        p = [self.setup.params.gas.atmospheric_pa] * self.n_muscles if pressures_pa is None else list(pressures_pa)
        self.core.reset(angle_rad=float(th[0]), pressures_pa=p)
        self.data.qpos[:] = self.pose_qpos(th)
        self.data.qvel[:] = 0.0
        self.set_payload(payload_kg)
        self.core.set_pressures(p)     # the gas contents at the muscle lengths of this pose

    def pose_qpos(self, theta) -> np.ndarray:
        """The full ``qpos`` at joint angles ``theta``: ``qpos0`` with the joints set (a closed chain says more)."""
        q = np.array(self.model.qpos0)
        q[self.qadr] = theta
        return q

    def set_payload(self, mass_kg: float) -> None:
        if self._payload_body >= 0:
            set_payload_mass(self.model, self._scratch, self._payload_body, self._payload_geoms, mass_kg,
                             self.spec.payload_shape, self.spec.payload_size_m)
        elif not (mass_kg >= 0 and math.isfinite(mass_kg)):
            raise ParameterError(f"payload_kg = {mass_kg!r}: must be >= 0")
        self.payload_kg = float(mass_kg)

    def set_external_torque(self, torque_nm) -> None:
        """External torques on the joints (N m; one value applies to the first joint, as the testbed's twin's)."""
        n = len(self.dadr)
        tau = np.broadcast_to(np.asarray(torque_nm, float), (n,)) if np.ndim(torque_nm) else [torque_nm] + [0.0] * (n - 1)
        for k in range(n):
            self.data.qfrc_applied[self.dadr[k]] = float(tau[k])

    def step(self, u_v=None, pressures_pa=None) -> None:
        self.core.step(u_v, pressures_pa)

    @property
    def time_s(self) -> float:
        return self.core.time_s

    @property
    def angle_rad(self) -> float:
        return float(self.data.qpos[self.qadr[0]])

    @property
    def velocity_rad_s(self) -> float:
        return float(self.data.qvel[self.dadr[0]])

    def angles_rad(self) -> np.ndarray:
        return self.data.qpos[self.qadr].copy()

    def velocities_rad_s(self) -> np.ndarray:
        return self.data.qvel[self.dadr].copy()

    def readout(self):
        return self.core.readout()

    def pressures_pa(self) -> list[float]:
        return self.core.pressures_pa()

    def sensor_pressures_pa(self) -> list[float]:
        return self.core.sensor_pressures_pa()

    def get_state(self):
        return self.core.get_state(), self.payload_kg

    def set_state(self, st) -> None:
        tw_state, payload = st
        self.set_payload(payload)
        self.core.set_state(tw_state)
