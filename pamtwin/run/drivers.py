"""Drivers: what decides the twin's inputs, one control period at a time.

A driver is reset once on the twin's initial state, then called once per
control period ``t = k dt`` (after the twin was read, before it is
stepped) and returns the :class:`Command` held over ``[t, t + dt)``:

- :class:`OpenLoopDriver`: valve voltages from a scenario's signals;
- :class:`ClosedLoopDriver`: the cascade (or a baseline) on the twin's
  sensors, tracking an angle reference;
- :class:`RecordedInputs`: a recording's valve voltages or pressures
  replayed (``pamtwin replay --mode open|pressure``), with
  :class:`ExternalTorque` adding a recorded external torque to any driver.

:func:`pamtwin.run.loop.run_loop` is the one loop that calls them.
"""
from __future__ import annotations

import math
import pathlib
import time
from typing import Any, NamedTuple, Protocol, Sequence

import numpy as np

from pamtwin.config import build
from pamtwin.errors import ScenarioError
from pamtwin.params import TestbedParams, load_params, with_overrides
from pamtwin.run.closed_loop import ControllerSettings, make_controller, nominal_plant
from pamtwin.run.scenario import Scenario, flatten_overrides
from pamtwin.run.signals import build_signal
from pamtwin.twin.core import Twin
from pamtwin.units import bar_to_pa, deg_to_rad, pa_abs_to_bar_gauge


class Command(NamedTuple):
    """The twin's input over one control period, and what the driver aimed at (for the log).

    Exactly one of ``u_v`` (valve voltages, V) and ``p_cmd_pa`` (prescribed
    absolute pressures, Pa; the valves are bypassed) is set.  The references
    are logged where given; where absent the log contract's rule applies
    (reference = measured value).  ``tau_ext_nm`` is an external torque on
    the joint (N m) applied from this period on.
    """
    u_v: Sequence[float] | None = None
    p_cmd_pa: Sequence[float] | None = None
    angle_ref_rad: float | None = None
    p_ref_pa: Sequence[float] | None = None
    tau_ref_nm: float | None = None
    tau_ext_nm: float | None = None


class Driver(Protocol):
    def reset(self, twin: Twin) -> None:
        """Start from the twin's current (initial) state."""

    def __call__(self, t: float, twin: Twin) -> Command:
        """The command for ``[t, t + dt)``, from the twin's state at ``t``."""


class OpenLoopDriver:
    """Valve voltages from the scenario's signals (V)."""

    def __init__(self, sc: Scenario, twin: Twin):
        base = pathlib.Path(sc.base_dir)
        if len(sc.valves) != twin.n_muscles:
            raise ScenarioError(f"valves: {len(sc.valves)} signal(s) for a model with {twin.n_muscles} PAM actuator(s)")
        sigs = [build_signal(v, f"valves[{i}]", base) for i, v in enumerate(sc.valves)]
        for i, s in enumerate(sigs):
            if isinstance(s, tuple) and (s[1] >= len(sigs) or isinstance(sigs[s[1]], tuple)):
                raise ScenarioError(f"valves[{i}].of = {s[1]}: must name a non-mirror valve")
        self.n = len(sigs)
        self.signals = [(i, s) for i, s in enumerate(sigs) if not isinstance(s, tuple)]   # (valve, f(t))
        self.mirrors = [(i, s[1], s[2]) for i, s in enumerate(sigs) if isinstance(s, tuple)]   # (valve, of, about)

    def reset(self, twin: Twin) -> None:
        pass

    def __call__(self, t: float, twin: Twin) -> Command:
        u = [0.0] * self.n
        for i, f in self.signals:
            u[i] = f(t)
        for i, of, about in self.mirrors:
            u[i] = 2 * about - u[of]
        return Command(u)


#: The most control periods of a closed-loop run (an hour at 1 ms): its reference is precomputed, 40 bytes
#: and a microsecond or so a period, so 10 hours took minutes and gigabytes before the first sample.
MAX_CLOSED_LOOP_PERIODS = 3_600_000


def check_pm_bar(pm_bar: float, params) -> None:
    """The cascade's average pressure (bar gauge) leaves both muscles room to move around it on ``params``'s
    supply: between 0.2 bar and the supply less 0.2 bar (a one-line ``ScenarioError`` otherwise)."""
    supply_bar = pa_abs_to_bar_gauge(params.valve.supply_pa, params.gas.atmospheric_pa)
    if not 0.2 <= pm_bar <= supply_bar - 0.2:
        raise ScenarioError(f"controller.pm_bar = {pm_bar}: must lie between 0.2 bar and the supply less "
                            f"0.2 bar ({supply_bar - 0.2:.2f} bar gauge), so both muscles can move around it")


class ClosedLoopDriver:
    """Runs a controller from the twin's sensors (see :mod:`pamtwin.run.closed_loop`).

    ``reference_rad``: the angle reference per control period (a replay's
    recorded one), held at its last value to the end of the preview;
    default: the scenario's ``reference`` signal.
    """

    def __init__(self, sc: Scenario, twin: Twin, params: TestbedParams, reference_rad: Sequence[float] | None = None):
        if twin.n_muscles != 2:
            raise ScenarioError(f"controller: the cascade drives two antagonistic muscles; the model has {twin.n_muscles}")
        periods = sc.duration_s / params.sim.control_dt_s
        if periods > MAX_CLOSED_LOOP_PERIODS:   # the reference below is made whole before the first sample
            raise ScenarioError(
                f"duration_s = {sc.duration_s:g}: a closed-loop run precomputes its reference, {periods:.3g} control "
                f"periods here; at most {MAX_CLOSED_LOOP_PERIODS:.3g} "
                f"({MAX_CLOSED_LOOP_PERIODS * params.sim.control_dt_s:g} s at sim.control_dt_s = "
                f"{params.sim.control_dt_s:g} s): shorten duration_s (--duration) or split the run")
        self.cs = build(ControllerSettings, sc.controller, "controller", ScenarioError)
        base = pathlib.Path(sc.base_dir)
        overrides: dict[str, Any] = {}
        flatten_overrides(self.cs.nominal, "", overrides)   # nested mappings from --set become dotted keys
        if self.cs.nominal_params_file:
            nom_p = load_params(base / self.cs.nominal_params_file, overrides)
        else:
            nom_p = with_overrides(params, overrides) if overrides else params
        self.nominal = nominal_plant(nom_p, self.cs.nominal_payload_kg, self.cs.nominal_tube)
        self.dt = params.sim.control_dt_s
        check_pm_bar(self.cs.pm_bar, params)
        from controllers import ControllerConfigError, SynthesisInfeasible  # cvxpy and scipy: not for open-loop runs
        try:
            self.ctrl = make_controller(self.cs, self.nominal, self.dt, params.gas.atmospheric_pa, str(base))
        except (ControllerConfigError, SynthesisInfeasible) as exc:
            raise ScenarioError(f"controller: {exc}") from None
        ref = build_signal(sc.reference, "reference", base)
        if isinstance(ref, tuple):
            raise ScenarioError("reference.type = 'mirror': not allowed for a reference")
        self.horizon = self.cs.gpc_horizon if (self.cs.type in ("cascade", "python") and self.cs.preview) else 0
        n = int(math.floor(sc.duration_s / self.dt + 1e-9)) + self.horizon + 2
        # the whole reference, precomputed: preview is a slice, not N function calls per step
        if reference_rad is None:
            self.ref_rad = np.array([deg_to_rad(ref(k * self.dt)) for k in range(n)])
        else:
            r = np.asarray(reference_rad, dtype=float)
            self.ref_rad = np.concatenate([r, np.full(max(0, n - len(r)), r[-1])])[:n]
        self.ref_list = self.ref_rad.tolist()   # floats for the per-step lookup, the array for preview slices
        self.native = None       # the cascade's C step (controller.runtime: native), else the Python step
        asked = "runtime" in sc.controller       # said in the scenario (or --set), not the default
        if self.cs.runtime == "native":
            if self.cs.type != "cascade" and asked:
                raise ScenarioError(f"controller.runtime = 'native': the C step is the GPC cascade's (type "
                                    f"'cascade'); type {self.cs.type!r} runs in Python (runtime: python)")
            if self.cs.type == "cascade":
                from pamtwin.run.native_cascade import native_cascade
                try:
                    self.native = native_cascade(self.ctrl, self.ref_rad, self.horizon)
                except ControllerConfigError as exc:
                    raise ScenarioError(f"controller: {exc}") from None
                if self.native is not None and not (asked or self.native.exact):
                    self.native = None   # the default promises the Python cascade's bits: here only to rounding
        nz = self.cs.noise
        self.rng = np.random.default_rng(nz.seed)
        self.angle_std = deg_to_rad(nz.angle_std_deg)
        self.p_std = bar_to_pa(nz.pressure_std_bar)
        self.quantum = 2 * math.pi / nz.encoder_counts_per_rev if nz.encoder_counts_per_rev else 0.0
        self.ctrl_time_s = 0.0   # wall time spent in the controller's step, for the run summary
        self.ctrl_steps = 0
        self.sensor_at_valve = params.line.pressure_sensor == "valve"

    def measure(self, twin: Twin) -> tuple[float, float, float]:
        angle = twin.angle_rad
        p1, p2 = twin.sensor_pressures_pa(self.sensor_at_valve)
        if self.angle_std:
            angle += self.angle_std * self.rng.standard_normal()
        if self.quantum:
            angle = self.quantum * math.floor(angle / self.quantum + 0.5)
        if self.p_std:
            p1 += self.p_std * self.rng.standard_normal()
            p2 += self.p_std * self.rng.standard_normal()
        return angle, p1, p2

    def reset(self, twin: Twin) -> None:
        if self.native is not None and self.ctrl.torque_loop.loop_break is not None:
            self.native = None       # a loop break set since (the margin analysis): only the Python cascade has it
        angle, p1, p2 = self.measure(twin)
        (self.ctrl if self.native is None else self.native).reset(angle, p1, p2)

    def __call__(self, t: float, twin: Twin) -> Command:
        k = int(round(t / self.dt))
        angle, p1, p2 = self.measure(twin)
        if self.native is not None:      # the C step: one call, the reference and its preview read in C
            t0 = time.perf_counter()
            u1, u2, p1_ref, p2_ref, tau_ref = self.native.period(k, t, angle, p1, p2)
            self.ctrl_time_s += time.perf_counter() - t0
            self.ctrl_steps += 1
            return Command([u1, u2], None, self.ref_list[k], [p1_ref, p2_ref] if math.isfinite(p1_ref) else None,
                           tau_ref if math.isfinite(tau_ref) else None)
        ref = self.ref_list[k]
        future = self.ref_rad[k + 1:k + 1 + self.horizon] if self.horizon else None
        t0 = time.perf_counter()
        out = self.ctrl.step(t, ref, angle, p1, p2, future)
        self.ctrl_time_s += time.perf_counter() - t0
        self.ctrl_steps += 1
        p_ref = [out.p1_ref_pa, out.p2_ref_pa] if math.isfinite(out.p1_ref_pa) else None
        tau_ref = out.tau_ref_nm if math.isfinite(out.tau_ref_nm) else None
        return Command([out.u1_v, out.u2_v], None, ref, p_ref, tau_ref)


class RecordedInputs:
    """Replays recorded inputs, one row per control period: valve voltages ``u_v`` or pressures ``p_pa``.

    Prescribed pressures are also the logged pressure references (the twin
    was told to follow them).
    """

    def __init__(self, u_v: np.ndarray | None = None, p_pa: np.ndarray | None = None):
        if (u_v is None) == (p_pa is None):
            raise ValueError("RecordedInputs: give either valve voltages or pressures")
        self.rows = (u_v if u_v is not None else p_pa).tolist()
        self.pressures = p_pa is not None
        self.k = 0   # the next row: the loop asks once per control period, in order

    def reset(self, twin: Twin) -> None:
        self.k = 0

    def __call__(self, t: float, twin: Twin) -> Command:
        row = self.rows[self.k]
        self.k += 1
        return Command(None, row, None, row) if self.pressures else Command(row)


class ExternalTorque:
    """Another driver's commands with a recorded external torque (N m, one value per control period)."""

    def __init__(self, driver: Driver, torque_nm: np.ndarray):
        self.driver = driver
        self.torque = np.asarray(torque_nm, dtype=float).tolist()
        self.k = 0

    def reset(self, twin: Twin) -> None:
        self.k = 0
        self.driver.reset(twin)

    def __call__(self, t: float, twin: Twin) -> Command:
        tau = self.torque[self.k]
        self.k += 1
        return self.driver(t, twin)._replace(tau_ext_nm=tau)


def make_driver(sc: Scenario, twin: Twin, params: TestbedParams) -> Driver:
    """The driver of a scenario: its valve signals (open loop) or its controller (closed loop)."""
    if sc.kind == "open-loop":
        return OpenLoopDriver(sc, twin)
    return ClosedLoopDriver(sc, twin, params)
