"""A robot's model posed without its physics (log renders, ``play``, the 3D view)."""
from __future__ import annotations

import pathlib

import mujoco

from pamtwin.params import TestbedParams
from pamtwin.robot import robot_of_model
from pamtwin.twin import callbacks
from pamtwin.twin.core import DEFAULT_MODEL
from pamtwin.twin.model import payload_geoms, set_payload_mass, testbed_mechanics

__all__ = ["PosedModel"]


class PosedModel:
    """A robot's model compiled without its physics, to be posed (log renders, ``play``, the 3D view).

    The testbed's geometry and masses are written from ``params`` as the twin writes them; no callback is
    attached, so nothing is simulated: set ``data.qpos`` and call MuJoCo's kinematics.  ``set_payload`` shows
    the payload as the twin does.
    """

    def __init__(self, params: TestbedParams, model_path=None):
        path = pathlib.Path(model_path or DEFAULT_MODEL)
        spec = mujoco.MjSpec.from_file(str(path))
        self.robot = robot_of_model(path)
        self.params = params
        if self.robot is not None and self.robot.view == "hinge":
            testbed_mechanics(spec, params)
        self.model = callbacks.compile_spec(spec)
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY,
                                 self.robot.payload_body if self.robot and self.robot.payload_body else "payload")
        self._payload = (body, payload_geoms(self.model, body)) if body >= 0 else None
        self.payload_kg = 0.0
        self.set_payload(params.arm.payload_kg)
        mujoco.mj_kinematics(self.model, self.data)

    def set_payload(self, mass_kg: float) -> None:
        if self._payload is not None:
            set_payload_mass(self.model, self._scratch, *self._payload, mass_kg)
        self.payload_kg = float(mass_kg)

    def close(self) -> None:
        pass
