"""Many twins of one model in one process, stepped together on ``mujoco.batch.Batch``.

A :class:`Batch` holds N *members*, each a scenario with its own parameters,
stepped closed (or open) loop.  Per control period it reads every member's
sensors, steps every member's controller, writes every member's command
and runs one batch step of ``substeps`` physics steps on MuJoCo's thread
pool.  Two paths share the period:

- in C (:mod:`pamtwin.batch.cascade`): the closed-loop members whose
  driver runs the compiled cascade (``controller.runtime: native``, or its
  default where exact, as in their single run) and that have no sink but
  their error peak and an angle trace (:class:`~pamtwin.batch.cascade.AngleTrace`:
  a sweep's points; benchmarks) are read, controlled
  and commanded in one C call for all of them (``pam_batch_period``), each
  with its own cascade state, design, reference and noise stream;
- in Python: every other member (open loop, the PID or Python cascade, a
  log or a collector) is read by the twin's readout and driven by its
  Python driver (:class:`MemberDrivers`; any object with its two methods
  may replace it, and then drives every member).

Why the results equal single runs bit for bit
---------------------------------------------
MuJoCo's batch is bit-identical to a loop over one ``MjData`` per
simulation at any thread count; the PAM physics is the native kernel's C
callbacks (:mod:`pamtwin.twin.native`), which find their parameters by the
``mjModel`` address they are called with and keep their scratch in the
member's ``userdata`` (part of each simulation's state row).  Each member
starts from the state a :class:`~pamtwin.twin.core.Twin` of its parameters
reaches after :func:`pamtwin.run.loop.prepare` (captured with
``mj_getState``), runs on a copy of that twin's compiled model (payload
set as the twin sets it), and is read between periods from the batch's
rows: in Python by the twin's own readout code (:class:`Member` borrows
:class:`~pamtwin.twin.core.Twin`'s methods), in C by the same operations
in the same order on the same values (the driver's sensors, noise,
cascade library and saturation: see :mod:`pamtwin.batch.cascade`, whose
readout ``tests/test_batch.py`` pins to the twin's).  Where a Python
reader is in the batch, or a C member's sensors read a muscle's pressure
from its length, the batch step ends with MuJoCo's position stage, which
makes the muscle lengths current as ``Twin._sync`` does and leaves the
velocities of the last substep, as ``mj_step`` leaves them; otherwise the
lengths are not read between periods (a sensor lag, an elastic attachment
or the valve-end node give the sensors from states alone) and the stage
runs only for the members that end or fail a check, before they are read.
The stage computes outputs only: the next step starts from the state.
The commands are saturated (and passed through the valve's play) as
``Twin.step`` does it.  One difference in words only: a diverging member stops in the same period
with the same check as its twin, but the pressure the message quotes is at the muscle's current
length, where the twin quotes it at the length of the last substep's start.

What is per member and what is shared
-------------------------------------
Per member: every parameter of the parameter file and the scenario
(payload and its schedule, initial state, friction, tube length, gas and
valve constants, controller and its nominal model or mismatch, sensor
noise and its seed, reference, duration).  Each distinct parameter set
compiles one twin; a member runs on its own copy of that twin's model
(``Batch.set_models``), registered with the native kernel under the copy's
address, so the C parameters (tube volumes, line constants, valve, friction)
are per member too; members with equal parameters and payload share one
copy.  Shared: the model's *structure*, which ``set_models`` needs the same
for every simulation: the state layout (two-node line on or off, i.e. tube
length 0 against > 0 in the two-node model; the bench non-idealities; LuGre
against viscous joint friction), and the control and physics periods (one
batch step is the same number of substeps for all).  :func:`structure_key`
says which members may share a batch.  The native kernel is required, and
the lumped line's transport delay (which changes the commands between
substeps) is not supported.  The native kernel's registry holds 256 models a process, so a batch
holds at most about 250 distinct models (members of equal parameters and payload count once).
"""
from __future__ import annotations

import copy
import json
import pathlib
import sys
import time
from typing import Any, Callable, Sequence

import mujoco
import mujoco.batch
import numpy as np

from pamtwin.batch.cascade import MemberCascades, runs_in_c
from pamtwin.errors import ParameterError, ScenarioError, SimulationDiverged
from pamtwin.params import TestbedParams
from pamtwin.physics import elements
from pamtwin.run.drivers import ClosedLoopDriver, Command, Driver
from pamtwin.run.loop import (ErrorPeak, RunResult, Sink, close_all, exit_status, prepare, sample_builder,
                              scenario_params, steps_of)
from pamtwin.run.scenario import Scenario
from pamtwin.twin import callbacks
from pamtwin.run.session import open_twin
from pamtwin.twin.core import Twin
from pamtwin.units import pa_abs_to_bar_gauge, rad_to_deg

_STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
_STAGE_POS = int(mujoco.mjtStage.mjSTAGE_POS)
__all__ = ["Batch", "Member", "MemberDrivers", "log_sinks", "run_batch", "structure_key"]


class _Rows:
    """One member's rows of the batch's arrays, under the names of MjData's fields (what the twin reads)."""
    __slots__ = ("qpos", "qvel", "act", "ctrl", "qfrc_applied", "userdata", "actuator_length",
                 "actuator_velocity", "_time", "_i")

    def __init__(self, b: mujoco.batch.Batch, i: int):
        self._i = i
        self._time = b.bind("time")
        for name in ("qpos", "qvel", "act", "ctrl", "qfrc_applied", "userdata", "actuator_length",
                     "actuator_velocity"):
            setattr(self, name, b.bind(name)[i])

    @property
    def time(self) -> float:
        return float(self._time[self._i])


class Member:
    """One twin of a batch, read as a :class:`~pamtwin.twin.core.Twin` is (the drivers and sinks take it).

    The readout, the sensors, the payload and the checks are the twin's own methods, run on this
    member's rows of the batch (``data``) and its own model copy (``model``).
    """
    _joint = 0

    def __init__(self, index: int, scenario: Scenario, params: TestbedParams, twin: Twin, model: mujoco.MjModel,
                 n_steps: int):
        self.index, self.scenario, self.params, self.n_steps = index, scenario, params, n_steps
        self.model = model
        self.physics = twin.physics         # the constants of this member's parameters (read only here)
        # the twin's own attributes that its borrowed methods (set_payload, readout...) read
        self.robot, self.is_testbed = twin.robot, twin.is_testbed
        self.n_muscles, self.substeps, self.control_dt_s = twin.n_muscles, twin.substeps, twin.control_dt_s
        self._payload_body, self._payload_geom = twin._payload_body, twin._payload_geom
        self._payload_rgba = twin._payload_rgba
        self._closed, self._umax, self._play_width = twin._closed, twin._umax, twin._play_width
        self._limit, self._check_adrs = twin._limit, twin._check_adrs
        self._events = list(twin._events)
        self.payload_kg = twin.payload_kg
        self._scratch = None
        self._period = None          # the twin's readout in C reads an MjData: a member's rows take Python's
        self.data: _Rows | None = None
        self.step_count = 0
        self._cache, self._cache_key, self._dirty = None, -1, False
        self._sensed = None          # the sensors of the cached readout (Twin.sensor_pressures_pa keeps it)
        self._last_u = [self._closed] * self.n_muscles     # the held command (Twin.step's, saturated)
        self._play = [self._closed] * self.n_muscles
        self._p_cmd = False
        self.driver: Driver | None = None
        self.sinks: list[Sink] = []
        self.status, self.reason = "running", ""

    # the twin's readout and sensors, on this member's rows
    angle_rad = Twin.angle_rad
    velocity_rad_s = Twin.velocity_rad_s
    time_s = Twin.time_s
    readout = Twin.readout
    pressures_pa = Twin.pressures_pa
    lengths_m = Twin.lengths_m
    forces_n = Twin.forces_n
    valve_end_pressures_pa = Twin.valve_end_pressures_pa
    sensor_pressures_pa = Twin.sensor_pressures_pa
    _sensor_pressures = Twin._sensor_pressures
    _read = Twin._read
    _check = Twin._check
    _check_len = Twin._check_len
    set_external_torque = Twin.set_external_torque

    @property
    def payload_changes(self) -> tuple:
        """The payload changes still to come, ``(t_s, mass_kg)`` each (:meth:`Batch.apply_payload_changes`)."""
        return tuple(self._events)

    def _sync(self) -> None:
        """Nothing to do: the batch's step ends with the position stage (muscle lengths current)."""

    def set_payload(self, mass_kg: float) -> None:
        """:meth:`Twin.set_payload` on this member's own model copy (the batch is told by the caller)."""
        if self._scratch is None:
            self._scratch = mujoco.MjData(self.model)
        Twin.set_payload(self, mass_kg)

    def command(self, cmd: Command) -> None:
        """Write the command of the coming period into the rows, as :meth:`Twin.step` does on its MjData."""
        n, d = self.n_muscles, self.data
        ud, udadr, ids = d.userdata, self.physics.udadr, self.physics.ids
        if cmd.tau_ext_nm is not None:
            self.set_external_torque(cmd.tau_ext_nm)
        u_v = cmd.u_v
        if cmd.p_cmd_pa is not None:
            self._check_len(cmd.p_cmd_pa, "pressures_pa")
            for k, p in enumerate(cmd.p_cmd_pa):
                ud[udadr + k] = 1.0
                ud[udadr + n + k] = float(p)
            self._p_cmd = True
            u_v = [self._closed] * n
        elif self._p_cmd:
            ud[udadr:udadr + 2 * n] = 0.0
            self._p_cmd = False
        if u_v is None:
            u_v = self._last_u
        elif len(u_v) != n:
            self._check_len(u_v, "u_v")
        umax = self._umax
        # Twin.step's saturation (in C in pam_period: x > umax ? umax : !(x > 0) ? 0 : x)
        u = [umax if x > umax else (0.0 if not x > 0.0 else float(x)) for x in u_v]
        if self._play_width:
            self._last_u = u
            self._play = [elements.play(y, x, self._play_width) for y, x in zip(self._play, u)]
            u = [umax if x > umax else (0.0 if not x > 0.0 else float(x)) for x in self._play]
        else:
            self._last_u = u
        ctrl = d.ctrl
        for k, i in enumerate(ids):
            ctrl[i] = u[k]


class MemberDrivers:
    """The controllers of a batch: one Python driver per member (its own state and noise stream).

    The batch asks :meth:`reset` once before the first period (every member) and :meth:`commands` once
    per period (the members in Python: with these controllers, the batch runs the members that
    :func:`~pamtwin.batch.cascade.runs_in_c` accepts in C, with their drivers' cascades and noise);
    a replacement gives the same two methods, and is then asked for every member.
    """

    def reset(self, members: Sequence[Member]) -> None:
        for m in members:
            m.driver.reset(m)

    def commands(self, k: int, t: float, members: Sequence[Member]) -> list[Command]:
        return [m.driver(t, m) for m in members]


def structure_key(params: TestbedParams) -> tuple:
    """What members must share to run in one batch: the state layout and the periods (see the module)."""
    from pamtwin.twin.kernels import nonideal_flags
    ln = params.line
    lengths = [ln.tube_length_m if e.tube_length_m is None else e.tube_length_m for e in params.muscles.values()]
    two = tuple(ln.model == "two-node" and x > 0 for x in lengths)
    return (two, tuple(nonideal_flags(params)), params.arm.friction_model, params.sim.control_dt_s,
            params.sim.physics_dt_s, params.sim.integrator, tuple(params.muscles))


def _group_key(params: TestbedParams) -> str:
    d = params.to_dict()
    d.get("arm", {}).pop("payload_kg", None)     # every member sets its own payload on its model copy
    return json.dumps(d, sort_keys=True, default=str)


def _model_bytes(m: mujoco.MjModel) -> bytes:
    buf = np.zeros(mujoco.mj_sizeModel(m), np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return buf.tobytes()


class Batch:
    """N twins of the testbed model on one ``mujoco.batch.Batch``; see the module for what is per member.

    Parameters
    ----------
    scenarios : sequence of Scenario
        One per member.
    params : TestbedParams, path, or a sequence of them (one per member), optional
        As :func:`pamtwin.run.loop.run_scenario`'s ``params``; default: each scenario's own.
    nthread : int
        Threads of MuJoCo's pool (0: all CPUs).  Results are the same at any count.
    controllers : optional
        What steps the members' controllers (default :class:`MemberDrivers`).
    sinks : callable, optional
        ``sinks(member) -> list`` of the member's sinks (a :class:`~pamtwin.run.loop.LogSink` for a
        log, an :class:`~pamtwin.run.loop.ArrayCollector`...), closed with the member's exit status.
    resolved : sequence of TestbedParams, optional
        Each member's parameters already resolved (:func:`pamtwin.run.loop.scenario_params`): ``params``
        is then not used.
    """

    def __init__(self, scenarios: Sequence[Scenario], params: Any = None, nthread: int = 0,
                 controllers: Any = None, sinks: Callable[[Member], Sequence[Sink]] | None = None,
                 resolved: Sequence[TestbedParams] | None = None):
        scenarios = list(scenarios)
        if not scenarios:
            raise ScenarioError("a batch needs at least one scenario")
        if isinstance(params, (list, tuple)):
            if len(params) != len(scenarios):
                raise ScenarioError(f"{len(params)} parameter sets for {len(scenarios)} scenarios")
            plist = list(params)
        else:
            plist = [params] * len(scenarios)
        memo: dict[tuple, TestbedParams] = {}     # a parameter file is read once per distinct override set
        given, resolved = resolved, []
        if given is not None and len(given) != len(scenarios):
            raise ScenarioError(f"{len(given)} resolved parameter sets for {len(scenarios)} scenarios")
        for j, (sc, p) in enumerate(zip(scenarios, plist)):
            if given is not None:
                resolved.append(given[j])
                continue
            key = (p if p is None or isinstance(p, (str, pathlib.Path)) else id(p), sc.base_dir, sc.params_file,
                   json.dumps(sc.params, sort_keys=True, default=str))
            if key not in memo:
                memo[key] = scenario_params(sc, p)
            resolved.append(memo[key])
        keys = {structure_key(p) for p in resolved}
        if len(keys) > 1:
            raise ParameterError("a batch's members must share the model's structure (state layout and periods: "
                                 "see pamtwin.batch.structure_key); split them with structure_key")
        self.controllers = controllers if controllers is not None else MemberDrivers()
        self._twins: dict[str, Twin] = {}
        self._copies: list[mujoco.MjModel] = []
        self.members: list[Member] = []
        self._shared: dict[tuple, mujoco.MjModel] = {}
        shared = self._shared
        gkeys: dict[int, str] = {}
        try:
            for i, (sc, p) in enumerate(zip(scenarios, resolved)):
                n = steps_of(sc.duration_s, p.sim.control_dt_s)
                if n < 1:
                    raise ScenarioError(f"{sc.name}: duration_s = {sc.duration_s:g}: shorter than one control period")
                gk = gkeys.get(id(p))
                if gk is None:
                    gk = gkeys[id(p)] = _group_key(p)
                tw = self._twins.get(gk)
                if tw is None:
                    tw = self._twins[gk] = open_twin(p)
                    if tw.kernel != "native" or tw._period is None:
                        raise ParameterError("a batch runs the native kernel without the lumped line's delay "
                                             "(sim.kernel: native, line.model: two-node or no tube)")
                driver = prepare(sc, tw, p)       # the twin in the member's initial state, its payload set
                state = np.empty(mujoco.mj_stateSize(tw.model, _STATE_SPEC))
                mujoco.mj_getState(tw.model, tw.data, state, _STATE_SPEC)
                mk = (gk, tw.payload_kg)
                model = None if tw._events else shared.get(mk)
                if model is None:
                    model = copy.copy(tw.model)
                    self._attach(model, tw)
                    if not tw._events:
                        shared[mk] = model
                m = Member(i, sc, p, tw, model, n)
                m.driver, m._state0, m.group = driver, state, gk
                self.members.append(m)
            first = self.members[0]
            self.nsim = len(self.members)
            self.batch = mujoco.batch.Batch(first.model, self.nsim, nthread)
            self.nthread = self.batch.nthread
            self.batch.set_models([m.model for m in self.members])
            st = self.batch.state
            for m in self.members:
                st[m.index] = m._state0
                m.data = _Rows(self.batch, m.index)
                del m._state0
            with callbacks.LOCK:
                self.batch.forward()      # the outputs (lengths, velocities) at the initial states, as Twin.reset
            for m in self.members:
                m.sinks = list(sinks(m)) if sinks is not None else []
                if m.scenario.kind == "closed-loop":
                    m.peak = ErrorPeak()
                    m.sinks.append(m.peak)
                else:
                    m.peak = None
                m.peak_only = m.sinks == [m.peak]
        except BaseException:
            self.close()
            raise
        self.substeps = first.substeps
        self.control_dt_s = first.control_dt_s
        self._check_adrs = list(first._check_adrs)          # the same layout in every member
        self._limits = np.array([m._limit for m in self.members])
        self.wall_s = 0.0
        self.batch_step_s = 0.0        # wall time in the batch's physics step
        self.controller_s = 0.0        # wall time in the controllers (all members; the C period's included)
        self.in_c: list[int] = []      # the members whose last run stepped in C (pamtwin.batch.cascade)

    def _attach(self, model: mujoco.MjModel, tw: Twin) -> None:
        from pamtwin.twin import native
        try:
            native.attach(model._address, tw.physics.native_params)
        except RuntimeError as exc:
            raise ParameterError(f"a batch of {len(self._copies) + 1}+ distinct models: {exc}") from None
        self._copies.append(model)

    # ---- lifecycle ----------------------------------------------------------------
    def close(self) -> None:
        from pamtwin.twin import native
        for m in self._copies:
            native.detach(m._address)
        self._copies = []
        for tw in self._twins.values():
            tw.close()
        self._twins = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---- stepping --------------------------------------------------------------------
    def run(self) -> list[RunResult]:
        """Run every member to the end of its scenario; one :class:`RunResult` per member (no paths).

        With the default controllers, the members :func:`~pamtwin.batch.cascade.runs_in_c` accepts run their
        readout, controller and command in one C call for all of them a period
        (:class:`~pamtwin.batch.cascade.MemberCascades`); the others, and every member under other
        ``controllers``, run them in Python."""
        members = self.members
        active = list(members)
        wall0 = time.perf_counter()
        k = 0
        fast = stage = None
        try:
            self.controllers.reset(members)
            if type(self.controllers) is MemberDrivers:
                in_c = [m for m in members if runs_in_c(m)]
                if in_c:
                    fast = MemberCascades(self.batch, in_c)
                    fast.reset()
            c_index = {m.index: j for j, m in enumerate(fast.members)} if fast is not None else {}
            self.in_c = sorted(c_index)
            slow = [m for m in members if m.index not in c_index]
            c_events = [m for m in members if m.index in c_index and m._events]
            ends: dict[int, list[int]] = {}
            for m in members:
                ends.setdefault(m.n_steps, []).append(m.index)
            samples = {n: sample_builder(n) for n in {m.n_muscles for m in members}}
            dt = self.control_dt_s
            ids = None
            # the position stage after the step makes the muscle lengths current for a reader between periods
            # (Twin._sync); without one (the C members' sensors read states only) it runs where a member ends
            stage = _STAGE_POS if slow or (fast is not None and fast.needs_lengths) else 0
            while active:
                t = k * dt
                changed = False
                if slow:
                    readouts = [m.readout() for m in slow]
                    t0 = time.perf_counter()
                    cmds = self.controllers.commands(k, t, slow)
                    self.controller_s += time.perf_counter() - t0
                    for m, (p, s, f), cmd in zip(slow, readouts, cmds):
                        if m.peak_only:       # ErrorPeak.write without building the sample it would be given
                            angle = m.angle_rad
                            ref = cmd.angle_ref_rad
                            e = abs((angle if ref is None else ref) - angle)
                            if e > m.peak.max_abs_rad:
                                m.peak.max_abs_rad = e
                        elif m.sinks:
                            smp = samples[m.n_muscles](t, m.angle_rad, m.velocity_rad_s, p, s, f, m.payload_kg, cmd)
                            for sink in m.sinks:
                                sink.write(smp)
                        changed = self._payload_events(m) or changed
                        m.command(cmd)
                if fast is not None and fast.handle.nactive:
                    t0 = time.perf_counter()
                    fast.period(k, t)        # the readouts, controllers and commands of the members in C
                    spent = time.perf_counter() - t0
                    self.controller_s += spent
                    fast.time_s += spent
                    for m in c_events:
                        if m.status == "running":
                            m.step_count = k
                            changed = self._payload_events(m) or changed
                if changed:
                    self.batch.set_models([m.model for m in members])
                t0 = time.perf_counter()
                with callbacks.LOCK:    # no compile may unhook the callbacks mid-step (see callbacks.LOCK)
                    try:
                        self.batch.step(ids, nstep=self.substeps, stage=stage)
                        failed = ()
                    except mujoco.batch.SimulationError as exc:
                        failed = set(int(i) for i in exc.ids)
                self.batch_step_s += time.perf_counter() - t0
                k += 1
                for m in slow:
                    m.step_count = k
                    m._cache = None
                look = set(failed) | self._suspects(k, ids)
                suspect = look - set(failed)
                look.update(ends.get(k, ()))
                if not look:
                    continue
                if not stage:
                    self._position_stage(sorted(look - set(failed)))
                gone = set()
                for i in sorted(look):
                    m = members[i]
                    if m.status != "running":
                        continue
                    m.step_count = k
                    m._cache = None
                    if i in failed:
                        self._end(m, "failed", f"MuJoCo: {self.batch.error(i)}")
                        gone.add(i)
                        continue
                    try:
                        if i in suspect:
                            m._check(m.data)
                    except SimulationDiverged as exc:
                        self._end(m, *exit_status(exc))
                        gone.add(i)
                        continue
                    if k >= m.n_steps:
                        self._end(m, "complete", "")
                        gone.add(i)
                if gone:
                    active = [m for m in active if m.index not in gone]
                    slow = [m for m in slow if m.index not in gone]
                    if fast is not None:
                        fast.set_active(c_index[m.index] for m in active if m.index in c_index)
                    ids = None if len(active) == self.nsim else np.array([m.index for m in active], np.int32)
        except BaseException as exc:
            status, reason = exit_status(exc)
            if stage is not None and not stage:
                self._position_stage([m.index for m in active])
            for m in active:
                m.step_count = k
                m._cache = None
                self._end(m, status, reason)
            raise
        finally:
            if fast is not None:
                fast.finish()
            self.wall_s = time.perf_counter() - wall0
        return [self.result(m) for m in members]

    def _position_stage(self, ids: Sequence[int]) -> None:
        """MuJoCo's position stage at the current state of members ``ids`` (the muscle lengths current)."""
        if ids:
            with callbacks.LOCK:
                self.batch.forward(np.array(ids, np.int32), stage=_STAGE_POS)

    def _payload_events(self, m: Member) -> bool:
        """Apply member ``m``'s payload changes due by now to its model (True if any was)."""
        ev = m._events
        if not (ev and ev[0][0] <= m.time_s + 1e-12):
            return False
        while ev and ev[0][0] <= m.time_s + 1e-12:
            m.set_payload(ev.pop(0)[1])
        return True

    # ---- one period at a time (a vector environment's steps) ----------------------------
    def replace(self, index: int, scenario: Scenario, params: TestbedParams) -> Member:
        """Member ``index`` starts afresh as ``scenario`` with the resolved ``params``: a new member in the
        scenario's initial state, as :func:`pamtwin.run.loop.prepare` leaves a twin of ``params``, its
        driver (``Member.driver``) prepared and not reset, its sinks none.  Models and twins no member
        runs on any more are released.  Returns the new member."""
        old = self.members[index]
        gk = _group_key(params)
        tw = self._twins.get(gk)
        if tw is None:
            tw = open_twin(params)
            if tw.kernel != "native" or tw._period is None or structure_key(params) != structure_key(old.params):
                tw.close()
                raise ParameterError("a batch member must keep the batch's structure (pamtwin.batch.structure_key) "
                                     "on the native kernel without the lumped line's delay")
            self._twins[gk] = tw
        driver = prepare(scenario, tw, params)
        state = np.empty(mujoco.mj_stateSize(tw.model, _STATE_SPEC))
        mujoco.mj_getState(tw.model, tw.data, state, _STATE_SPEC)
        mk = (gk, tw.payload_kg)
        model = None if tw._events else self._shared.get(mk)
        if model is None:
            model = copy.copy(tw.model)
            self._attach(model, tw)
            if not tw._events:
                self._shared[mk] = model
        m = Member(index, scenario, params, tw, model, steps_of(scenario.duration_s, params.sim.control_dt_s))
        m.driver, m.group = driver, gk
        m.peak, m.peak_only = None, False
        m.data = old.data
        self.members[index] = m
        self._limits[index] = m._limit
        if model is not old.model:
            self.batch.set_models([x.model for x in self.members])
            self._release()
        self.batch.state[index] = state
        with callbacks.LOCK:
            self.batch.forward(np.array([index], np.int32))
        return m

    def apply_payload_changes(self, members: Sequence[Member]) -> None:
        """The payload changes due at each of ``members``' time (its scenario's ``payload.changes``), as
        :meth:`Twin.step` applies them at the start of a period; the batch is told of the changed models."""
        changed = False
        for m in members:
            changed = self._payload_events(m) or changed
        if changed:
            self.batch.set_models([x.model for x in self.members])

    def _release(self) -> None:
        from pamtwin.twin import native
        used = {id(m.model) for m in self.members}
        for x in [x for x in self._copies if id(x) not in used]:
            native.detach(x._address)
            self._copies.remove(x)
        self._shared = {k: x for k, x in self._shared.items() if id(x) in used}
        groups = {m.group for m in self.members}
        for gk in [g for g in self._twins if g not in groups]:
            self._twins.pop(gk).close()

    def step(self, ids: Sequence[int] | None = None) -> dict[int, SimulationDiverged]:
        """One control period of the members ``ids`` (default all), with the commands in their rows
        (:meth:`Member.command`, or ``ctrl`` written directly): one batch step of every physics substep,
        then the twin's checks.  Returns the members that diverged, by index, with what their twin
        would raise (a MuJoCo error of the member as a divergence); the others have advanced."""
        members = self.members
        sel = None if ids is None or len(ids) == self.nsim else np.asarray(ids, np.int32)
        with callbacks.LOCK:    # no compile may unhook the callbacks mid-step (see callbacks.LOCK)
            try:
                self.batch.step(sel, nstep=self.substeps, stage=_STAGE_POS)
                failed: set[int] = set()
            except mujoco.batch.SimulationError as exc:
                failed = set(int(i) for i in exc.ids)
        idx = np.arange(self.nsim) if sel is None else sel
        counts = np.empty(len(idx))
        for j, i in enumerate(idx.tolist()):
            m = members[i]
            m.step_count += 1
            m._cache = None
            counts[j] = m.step_count
        b = self.batch
        act = b.bind("act")[idx][:, self._check_adrs]
        ok = ((b.bind("time")[idx] >= 0.5 * counts * self.control_dt_s) & np.isfinite(b.bind("qpos")[idx, 0])
              & np.isfinite(b.bind("qvel")[idx, 0]) & ((0.0 < act) & (act < self._limits[idx][:, None])).all(axis=1))
        out: dict[int, SimulationDiverged] = {}
        for i in failed:
            out[i] = SimulationDiverged(members[i].time_s, f"MuJoCo: {b.error(i)}")
        if not ok.all():
            for i in idx[~ok].tolist():
                if i in out:
                    continue
                m = members[i]
                try:
                    m._check(m.data)
                except SimulationDiverged as exc:
                    out[i] = exc
        return out

    def _suspects(self, k: int, ids: np.ndarray | None) -> set[int]:
        """The members that fail a check of ``pam_period`` after period ``k`` (time advanced, joint finite,
        every content and valve-end pressure in range), for all members at once; ``Twin._check`` then
        says which and raises, or finds nothing (as after ``pam_period``'s return of 1)."""
        b = self.batch
        sel = np.arange(self.nsim) if ids is None else ids
        act = b.bind("act")[sel][:, self._check_adrs]
        lim = self._limits[sel][:, None]
        ok = ((b.bind("time")[sel] >= 0.5 * k * self.control_dt_s) & np.isfinite(b.bind("qpos")[sel, 0])
              & np.isfinite(b.bind("qvel")[sel, 0]) & ((0.0 < act) & (act < lim)).all(axis=1))
        return set(sel[~ok].tolist()) if not ok.all() else set()

    def _end(self, m: Member, status: str, reason: str) -> None:
        m.status, m.reason = status, reason
        try:
            close_all(m.sinks, status, reason, m.step_count * m.control_dt_s)
        except Exception as exc:  # noqa: BLE001 - one member's sink must not stop the others
            if m.status == "complete":
                m.status, m.reason = "failed", f"{type(exc).__name__}: {exc}"
            print(f"pamtwin: {m.scenario.name}: closing its sinks failed: {exc}", file=sys.stderr)

    def result(self, m: Member) -> RunResult:
        """The member's :class:`RunResult`, with :func:`run_scenario`'s summary keys (``wall_s``: the batch's)."""
        n, dt = m.step_count, m.control_dt_s
        atm = m.params.gas.atmospheric_pa
        summary = {"scenario": m.scenario.name, "samples": n, "duration_s": n * dt, "wall_s": self.wall_s,
                   "final_angle_deg": rad_to_deg(m.angle_rad),
                   "final_pressures_bar_gauge": [pa_abs_to_bar_gauge(x, atm) for x in m.pressures_pa()]}
        if m.peak is not None and n:
            summary["max_abs_error_deg"] = rad_to_deg(m.peak.max_abs_rad)
        if isinstance(m.driver, ClosedLoopDriver) and m.driver.ctrl_steps:
            summary["controller_us_per_step"] = 1e6 * m.driver.ctrl_time_s / m.driver.ctrl_steps
        return RunResult(None, m.status, n, n * dt, self.wall_s, m.reason, summary)

    def model_bytes(self) -> list[bytes]:
        """Every model the batch runs on, as ``mj_saveModel`` bytes (for the check that stepping writes none),
        but those of members with a payload schedule, whose payload change writes their own copy's masses."""
        private = {id(m.model) for m in self.members if m._events or m._scratch is not None}
        return [_model_bytes(x) for x in self._copies if id(x) not in private]


def log_sinks(paths: Sequence[str | pathlib.Path | None]) -> Callable[[Member], list[Sink]]:
    """``sinks`` for :class:`Batch`: member ``i`` logged to ``paths[i]`` (``None``: not logged) as
    :func:`pamtwin.run.loop.run_scenario` logs a run (its MCAP log with the 3D view and the robot topics)."""
    from pamtwin.log.robot import RobotTopics
    from pamtwin.log.scene import scene_for
    from pamtwin.outputs import check_log_output
    from pamtwin.run.loop import LogSink
    from pamtwin.run.scenario import resolved
    for path in paths:
        if path is not None:
            check_log_output(path, flag="output")

    def sinks(m: Member) -> list[Sink]:
        path = paths[m.index]
        if path is None:
            return []
        p = m.params
        atm = p.gas.atmospheric_pa
        log = LogSink(path, resolved(m.scenario), p.to_dict(), scene_for(m, atm, p.valve.supply_pa - atm), None,
                      robot=m.robot)
        out: list[Sink] = [log]
        if m.robot is not None:
            out.append(RobotTopics(log.writer.stream, m.robot, m))
        return out
    return sinks


def run_batch(scenarios: Sequence[Scenario], params: Any = None, nthread: int = 0,
              sinks: Callable[[Member], Sequence[Sink]] | None = None) -> list[RunResult]:
    """Run ``scenarios`` as one batch (see :class:`Batch`); one :class:`RunResult` per scenario."""
    with Batch(scenarios, params, nthread, sinks=sinks) as b:
        return b.run()
