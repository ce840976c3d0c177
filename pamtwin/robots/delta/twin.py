"""The Delta twin: :class:`pamtwin.robot.twin.RobotTwin` on ``models/delta/scene.xml``, with its closed chains and plate.

The PAM physics is the Twin's own (one per actuator of class ``pam``, six
here, with their valves) and the joints are read as any robot's; this adds
what only a Delta has: a reset to any assembled pose (the rods and the plate
solved from the joint angles, :class:`pamtwin.robots.delta.pose.ClosedChains`)
or to a plate position, the plate's readings and the chains' closure (its
payload, a 4 cm cube, is the description's: ``models/delta/robot.yaml``).
"""
from __future__ import annotations

import math
import pathlib
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

import pamtwin.twin.callbacks as callbacks
from pamtwin.robot.twin import RobotTwin
from pamtwin.robots.delta.kinematics import inverse
from pamtwin.robots.delta.params import DELTA_MODEL, DeltaSetup, load_delta
from pamtwin.robots.delta.pose import ClosedChains
from pamtwin.errors import ParameterError

__all__ = ["DeltaTwin"]


class DeltaTwin(RobotTwin):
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
        self.geometry = setup.delta.kinematics()
        self.model_path = pathlib.Path(model or DELTA_MODEL)
        ax = [setup.delta.axis(k) for k in range(3)]
        self.mid_angles = np.array([a.mid_angle_rad for a in ax])
        self.limits = np.array([[a.mid_angle_rad - a.angle_limit_rad, a.mid_angle_rad + a.angle_limit_rad] for a in ax])
        self._closure = None
        super().__init__(setup, model=self.model_path)

    def bind(self, model) -> None:
        self.chains = ClosedChains(model, self.geometry)
        if self.chains.qadr[0] != 0:
            raise ParameterError("model: axis_1 must be the first joint (the Twin reads joint 0)")
        self._plate_body, self._plate_qadr = self.chains.plate_body, self.chains.plate_qadr
        self.base_pos = self.chains.base_pos

    # ---- setup ----------------------------------------------------------------------
    def assembled_qpos(self, theta: Sequence[float]) -> np.ndarray:
        """The full ``qpos`` of the assembled robot at joint angles ``theta`` (rods and plate solved)."""
        return self.chains.qpos(theta)

    pose_qpos = assembled_qpos

    def reset(self, theta: Sequence[float] | None = None, plate_m: Sequence[float] | None = None,
              pressures_pa: Sequence[float] | None = None, payload_kg: float | None = None) -> None:
        """Reset at rest at joint angles ``theta`` (default the mid angles) or at a plate position."""
        if plate_m is not None:
            theta = inverse(self.geometry, np.asarray(plate_m, float))
        th = self.mid_angles if theta is None else np.asarray(theta, float)
        super().reset(th, pressures_pa, self.setup.params.arm.payload_kg if payload_kg is None else payload_kg)

    # ---- reading -------------------------------------------------------------------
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
        # every connect equality at once: anchor = body position + body rotation @ anchor in the body
        b1, b2 = m.eq_obj1id, m.eq_obj2id
        a1 = d.xpos[b1] + (d.xmat[b1].reshape(-1, 3, 3) @ m.eq_data[:, 0:3, None])[:, :, 0]
        a2 = d.xpos[b2] + (d.xmat[b2].reshape(-1, 3, 3) @ m.eq_data[:, 3:6, None])[:, :, 0]
        return max(0.0, float(np.linalg.norm(a1 - a2, axis=1).max())) if m.neq else 0.0

