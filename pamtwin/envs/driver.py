"""The driver of an environment's episode: the one loop's commands from the agent's action.

:class:`ActionDriver` wraps the scenario's own closed-loop driver
(:class:`pamtwin.run.drivers.ClosedLoopDriver`: its sensors with their noise
and quantization, its reference, its controller) and replaces part of the
cascade by the action:

- ``voltage``: the two valve voltages (V) are the action; no controller;
- ``pressure``: the two absolute pressure references (Pa) go into the
  cascade's H-infinity pressure loops, whose feedback linearization gives
  the voltages (the GPC, the computed torque and the allocation are out);
- ``residual``: a torque (N m) is added to the computed torque of the
  cascade (eq. 39), before the allocation; action 0 is the cascade itself.

The environment pauses the loop (:func:`pamtwin.run.loop.loop_steps`)
before each control period, reads the sensors through :meth:`observe`
(once per period: the noise is drawn there, the angle-rate filter steps
there) and sets :attr:`action`; the loop then asks for the command.  The
order of the noise draws is a run's: one measurement at the reset, one
per period.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from pamtwin.errors import ScenarioError
from pamtwin.run.drivers import ClosedLoopDriver, Command
from pamtwin.twin.core import Twin

#: The action modes: what the agent's action is.
ACTIONS = ("voltage", "pressure", "residual")


#: The controller types (scenario ``controller.type``) each mode can use: the pressure mode needs the
#: H-infinity pressure loops, the residual mode the cascade's computed torque.
CONTROLLERS = {"voltage": None, "pressure": ("cascade", "pid-cascade"), "residual": ("cascade",)}


def check_mode(mode: str, controller_type: str) -> None:
    """The action ``mode`` exists and can use a controller of ``controller_type`` (one-line ``ScenarioError``)."""
    if mode not in ACTIONS:
        raise ScenarioError(f"action = {mode!r}: must be one of {', '.join(ACTIONS)}")
    allowed = CONTROLLERS[mode]
    if allowed is not None and controller_type not in allowed:
        what = "the H-infinity pressure loops" if mode == "pressure" else "the cascade's computed torque"
        raise ScenarioError(f"action = {mode!r}: needs {what} (controller.type {' or '.join(allowed)}); "
                            f"the scenario's controller.type is {controller_type!r}")


class ActionDriver:
    """The loop's driver of an episode (see the module docstring); ``preview`` extra periods of reference."""

    def __init__(self, inner: ClosedLoopDriver, mode: str, preview: int):
        from controllers.cascade import AngleRateFilter, TorqueLoopSettings
        from controllers.computed_torque import computed_torque_nm
        check_mode(mode, inner.cs.type)
        ctrl = inner.ctrl
        self.inner = inner
        self.mode = mode
        self.ctrl = ctrl
        self.dt = inner.dt
        own = getattr(ctrl, "rate_filter", None)
        # the cascade's own angle-rate filter where it has one (the pressure and residual modes need its state)
        self.rate = own if own is not None else AngleRateFilter(self.dt, TorqueLoopSettings.rate_filter_hz)
        self.own_rate = own is None
        r = inner.ref_rad
        #: the reference per control period, held at its last value past the end (for the preview)
        self.ref = np.concatenate([r, np.full(preview + 1, r[-1])])
        self.ref_list = self.ref.tolist()
        self.action: Sequence[float] = ()
        self.meas = (0.0, 0.0, 0.0, 0.0)
        self.last: Command = Command()
        self.computed_torque_nm = computed_torque_nm

    def reset(self, twin: Twin) -> None:
        """As the closed-loop driver's: one measurement, the controller reset on it."""
        angle, p1, p2 = self.inner.measure(twin)
        self.ctrl.reset(angle, p1, p2)
        if self.own_rate:
            self.rate.reset(angle)

    def observe(self, twin: Twin) -> tuple[float, float, float, float]:
        """The sensors of this period: measured angle (rad), its rate estimate (rad/s), both pressures (Pa)."""
        angle, p1, p2 = self.inner.measure(twin)
        self.meas = (angle, self.rate.step(angle), p1, p2)
        return self.meas

    def __call__(self, t: float, twin: Twin) -> Command:
        k = int(round(t / self.dt))
        ref = self.ref_list[k]
        a = self.action
        if self.mode == "voltage":
            cmd = Command(a, None, ref)
        elif self.mode == "pressure":
            angle, omega, p1, p2 = self.meas
            tl = self.ctrl.torque_loop
            _, _, u1, u2 = tl.pressure_step(a[0], a[1], omega, p1, p2, *tl.nominal.muscle_lengths_m(angle))
            cmd = Command([u1, u2], None, ref, a)
        else:
            cmd = self._residual(k, ref, a[0])
        self.last = cmd
        return cmd

    def _residual(self, k: int, ref: float, torque_nm: float) -> Command:
        """The cascade's step (CascadeController.step) with ``torque_nm`` added to its computed torque."""
        inner, ctrl = self.inner, self.ctrl
        angle, omega, p1, p2 = self.meas
        future = inner.ref_rad[k + 1:k + 1 + inner.horizon] if inner.horizon else None
        v = ctrl.gpc.step(ref, angle, future)
        tau = self.computed_torque_nm(ctrl.nominal, v, angle) + torque_nm
        alloc, v1, v2, u1, u2 = ctrl.torque_loop.step(tau, angle, omega, p1, p2)
        return Command([u1, u2], None, ref, [alloc.p1_ref_pa, alloc.p2_ref_pa], tau)
