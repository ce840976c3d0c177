"""The Delta twin: :class:`pamtwin.twin.core.Twin` on ``models/delta/scene.xml``, read for three axes and a plate.

The PAM physics is the Twin's own (one per actuator of class ``pam``, six
here, with their valves); this wrapper adds what the Twin reads only for one
joint: the three axis angles, the plate, the closed chains, the payload at
the plate, and a reset to any assembled pose.  It has the attributes the one
loop reads (``readout``, ``angle_rad``, ``velocity_rad_s``, ``payload_kg``,
``step``, ``control_dt_s``, ``n_muscles``), where ``angle_rad`` is axis 1's,
so that :func:`pamtwin.run.loop.run_loop` steps it unchanged.
"""
from __future__ import annotations

import math
import pathlib
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

import pamtwin.twin.callbacks as callbacks
from pamtwin.robots.delta.kinematics import inverse
from pamtwin.robots.delta.params import DELTA_MODEL, DeltaSetup, load_delta
from pamtwin.robots.delta.pose import ClosedChains
from pamtwin.errors import ParameterError
from pamtwin.twin.core import Twin

__all__ = ["DeltaTwin"]


class DeltaTwin:
    """The Delta robot twin (SI; pressures absolute; plate positions in the base frame).

    Examples
    --------
    >>> tw = DeltaTwin()
    >>> tw.reset(plate_m=[0.1, 0.0, -0.36], pressures_pa=[4e5] * 6)
    >>> [round(float(x), 6) for x in tw.plate_m()]
    [0.1, 0.0, -0.36]
    >>> bool(tw.constraint_violation_m() < 1e-9)
    True
    """

    def __init__(self, setup: DeltaSetup | str | pathlib.Path | None = None,
                 overrides: Mapping[str, Any] | None = None, model: str | pathlib.Path | None = None):
        if setup is None or isinstance(setup, (str, pathlib.Path)):
            setup = load_delta(setup, overrides)
        elif overrides:
            raise ParameterError("overrides: give them to load_delta with the parameter file")
        self.setup = setup
        self.geometry = setup.delta.kinematics()
        self.model_path = pathlib.Path(model or DELTA_MODEL)
        self.core = Twin(setup.params, model=self.model_path)
        self.model, self.data = self.core.model, self.core.data
        self.robot = self.core.robot      # the Delta's description (models/delta/robot.yaml)
        m = self.model
        self.chains = ClosedChains(m, self.geometry)
        if self.chains.qadr[0] != 0:
            raise ParameterError("model: axis_1 must be the first joint (the Twin reads joint 0)")
        self.qadr, self.dadr = self.chains.qadr, self.chains.dadr
        self._plate_body, self._plate_qadr = self.chains.plate_body, self.chains.plate_qadr
        self._payload_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
        self._payload_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "payload")
        self._payload_rgba = m.geom_rgba[self._payload_geom].copy()
        self.base_pos = self.chains.base_pos
        self.mid_angles = np.array([setup.delta.axis(k).mid_angle_rad for k in range(3)])
        self.limits = np.array([[setup.delta.axis(k).mid_angle_rad - setup.delta.axis(k).angle_limit_rad,
                                 setup.delta.axis(k).mid_angle_rad + setup.delta.axis(k).angle_limit_rad]
                                for k in range(3)])
        self._scratch = mujoco.MjData(m)   # for mj_setConst only, which evaluates no actuation
        self.n_muscles = self.core.n_muscles
        self.control_dt_s = self.core.control_dt_s
        self.payload_kg = 0.0
        self._closure = None
        self.reset()

    # ---- lifecycle ----------------------------------------------------------------
    def close(self) -> None:
        self.core.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---- setup ----------------------------------------------------------------------
    def assembled_qpos(self, theta: Sequence[float]) -> np.ndarray:
        """The full ``qpos`` of the assembled robot at joint angles ``theta`` (rods and plate solved)."""
        return self.chains.qpos(theta)

    def reset(self, theta: Sequence[float] | None = None, plate_m: Sequence[float] | None = None,
              pressures_pa: Sequence[float] | None = None, payload_kg: float | None = None) -> None:
        """Reset at rest at joint angles ``theta`` (default the mid angles) or at a plate position."""
        if plate_m is not None:
            theta = inverse(self.geometry, np.asarray(plate_m, float))
        th = self.mid_angles if theta is None else np.asarray(theta, float)
        p = [self.setup.params.gas.atmospheric_pa] * self.n_muscles if pressures_pa is None else list(pressures_pa)
        self.core.reset(angle_rad=float(th[0]), pressures_pa=p)
        self.data.qpos[:] = self.assembled_qpos(th)
        self.data.qvel[:] = 0.0
        self.set_payload(self.setup.params.arm.payload_kg if payload_kg is None else payload_kg)
        self.core.set_pressures(p)    # the gas contents at the muscle lengths of this pose

    def set_payload(self, mass_kg: float) -> None:
        """The payload mass at the plate now (0 = none); ``mj_setConst`` on a scratch MjData."""
        if not (mass_kg >= 0 and math.isfinite(mass_kg)):
            raise ParameterError(f"payload_kg = {mass_kg!r}: must be >= 0")
        m = self.model
        mass = max(mass_kg, 1e-6)
        m.body_mass[self._payload_body] = mass
        m.body_inertia[self._payload_body] = [mass * (0.04 ** 2) / 6] * 3
        rgba = self._payload_rgba.copy()
        rgba[3] = rgba[3] if mass_kg > 0 else 0.0
        m.geom_rgba[self._payload_geom] = rgba
        self._scratch.qpos[:] = m.qpos0
        mujoco.mj_setConst(m, self._scratch)
        self.payload_kg = float(mass_kg)

    def set_external_torque(self, torque_nm) -> None:
        """External torques on the axes (N m; one value applies to axis 1, as the 1-DOF twin's)."""
        tau = np.broadcast_to(np.asarray(torque_nm, float), (3,)) if np.ndim(torque_nm) else [torque_nm, 0, 0]
        for k in range(3):
            self.data.qfrc_applied[self.dadr[k]] = float(tau[k])

    # ---- stepping -----------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self.core.time_s

    def step(self, u_v: Sequence[float] | None = None, pressures_pa: Sequence[float] | None = None) -> None:
        self.core.step(u_v, pressures_pa)

    # ---- reading -------------------------------------------------------------------
    @property
    def angle_rad(self) -> float:
        return float(self.data.qpos[0])

    @property
    def velocity_rad_s(self) -> float:
        return float(self.data.qvel[0])

    def angles_rad(self) -> np.ndarray:
        return self.data.qpos[self.qadr].copy()

    def velocities_rad_s(self) -> np.ndarray:
        return self.data.qvel[self.dadr].copy()

    def readout(self):
        return self.core.readout()

    def pressures_pa(self) -> list[float]:
        return self.core.pressures_pa()

    def sensor_pressures_pa(self) -> list[float]:
        """What the six pressure sensors read (the twin's sensor model: lag, offset), Pa absolute."""
        return self.core.sensor_pressures_pa()

    def plate_m(self) -> np.ndarray:
        """The plate centre in the base frame, m (the free body's position: exact after any step)."""
        a = self._plate_qadr
        return self.data.qpos[a:a + 3] - self.base_pos

    def plate_velocity_m_s(self) -> np.ndarray:
        a = int(self.model.jnt_dofadr[self.model.body_jntadr[self._plate_body]])
        return self.data.qvel[a:a + 3].copy()

    def plate_tilt_rad(self) -> float:
        """The angle between the plate's normal and the base's (0 = parallel), rad."""
        q = self.data.qpos[self._plate_qadr + 3:self._plate_qadr + 7]
        w = min(1.0, abs(float(q[0])) / float(np.linalg.norm(q)))
        return 2 * math.acos(w)

    def constraint_violation_m(self) -> float:
        """The largest distance between a rod's end and its anchor on the plate, m (at the current state)."""
        key = (self.core.step_count, self.data.qpos.tobytes())
        if self._closure is not None and self._closure[0] == key:   # the log and the metrics both ask each period
            return self._closure[1]
        self._closure = (key, self._closure_now())
        return self._closure[1]

    def _closure_now(self) -> float:
        m, d = self.model, self.data
        with callbacks.LOCK:
            mujoco.mj_kinematics(m, d)
        worst = 0.0
        for i in range(m.neq):
            b1, b2 = m.eq_obj1id[i], m.eq_obj2id[i]
            a1 = d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ m.eq_data[i, 0:3]
            a2 = d.xpos[b2] + d.xmat[b2].reshape(3, 3) @ m.eq_data[i, 3:6]
            worst = max(worst, float(np.linalg.norm(a1 - a2)))
        return worst

    def get_state(self):
        return self.core.get_state(), self.payload_kg

    def set_state(self, st) -> None:
        tw_state, payload = st
        self.set_payload(payload)
        self.core.set_state(tw_state)
