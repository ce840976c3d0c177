"""The twin's physics object when the C kernel runs: the Python kernel's constants, the C kernel's hooks.

A native twin keeps a :class:`~pamtwin.twin.kernels.PamPhysics` (or
:class:`~pamtwin.twin.kernels.BenchPhysics`) for everything the twin reads
between control periods (pressures, lengths, forces, the checks), built by
the same law functions; its constants are packed once into the C parameters
(:func:`pamtwin.twin.native.pack`), and MuJoCo's hooks run the C kernel.
The prescribed pressures, which the Python kernel keeps in itself, go to
the MjData's ``userdata`` too, where the C kernel reads them.
"""
from __future__ import annotations

from typing import Sequence

import mujoco

from pamtwin.errors import ParameterError
from pamtwin.params import TestbedParams
from pamtwin.twin import native
from pamtwin.twin.kernels import physics_class


class _Commands(list):
    """The prescribed pressures (``None``: the valve), mirrored into the MjData's userdata:
    ``ud[udadr + k]`` is 1 where muscle ``k``'s pressure is prescribed, ``ud[udadr + n + k]`` its value."""

    def __init__(self, values, ud, udadr):
        super().__init__(values)
        self._ud, self._udadr = ud, udadr
        for k, v in enumerate(self):
            self._write(k, v)

    def __setitem__(self, k, v):
        super().__setitem__(k, v)
        self._write(k, v)

    def _write(self, k, v):
        self._ud[self._udadr + k] = 0.0 if v is None else 1.0
        self._ud[self._udadr + len(self) + k] = 0.0 if v is None else float(v)


class NativeMixin:
    """What a physics object needs on top of the Python kernel for the C kernel to run it."""
    native = True

    @property
    def p_cmd(self):
        return self._p_cmd

    @p_cmd.setter
    def p_cmd(self, values):
        ud = getattr(self, "_ud", None)
        self._p_cmd = _Commands(values, ud, self.udadr) if ud is not None else list(values)

    def bind_native(self, model: mujoco.MjModel, udadr: int) -> None:
        self.udadr = udadr
        self._ud = self.data.userdata
        self.native_params = native.pack(self, udadr, model.nu)
        self.p_cmd = list(self._p_cmd)


_CLASSES: dict[type, type] = {}


def make_native_physics(model: mujoco.MjModel, data: mujoco.MjData, params: TestbedParams,
                        actuator_names: Sequence[str], udadr: int):
    """The physics of a native twin: :func:`pamtwin.twin.kernels.physics_class`'s class with :class:`NativeMixin`."""
    base = physics_class(model, params)
    cls = _CLASSES.get(base)
    if cls is None:
        cls = _CLASSES[base] = type("Native" + base.__name__, (NativeMixin, base), {})
    ph = cls(model, data, params, actuator_names)
    try:
        ph.bind_native(model, udadr)
    except ValueError as exc:        # a size the C parameters do not hold
        raise ParameterError(f"sim.kernel = native: {exc}") from None
    return ph
