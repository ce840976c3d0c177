"""The run loop: a driver steps the twin, sinks take the samples.

:func:`run_loop` is the one loop of the project: runs (:func:`run_scenario`,
``pamtwin run``, sweep workers), renders and replays all step the twin
through it.  Once per control period ``k`` (``t = k dt``) it

1. reads the twin (state at ``t``),
2. lets the driver decide the command held over ``[t, t + dt)``,
3. builds the sample of time ``t`` (the run-log contract's record),
4. hands it to the sinks (the MCAP log, a frame grabber, a collector...),
5. steps the twin with the command.

When the loop ends, for whatever reason, every sink is closed with the
run's exit status: a failure or an interrupt (Ctrl-C, SIGTERM: caught by
:func:`catch_signals`, raised as :class:`Interrupted` between two control
periods) finalizes the log with a ``pamtwin.status`` record, so what was
recorded stays readable.

The loop's body is :func:`loop_steps`, a generator: :func:`run_loop` runs
it to its end, a Gymnasium environment (:mod:`pamtwin.envs`) pauses it
between two control periods to take its agent's action.
"""
from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import operator
import pathlib
import signal
import sys
import time
from typing import Any, Callable, Generator, Iterator, Mapping, Protocol, Sequence

import numpy as np

from pamtwin.errors import ScenarioError, SimulationDiverged
from pamtwin.log import RunLogWriter
from pamtwin.log.writer import RunStream, scenario_label
from pamtwin.log.live import LiveOptions, LiveServer
from pamtwin.log.robot import RobotTopics
from pamtwin.log.scene import TestbedScene, scene_for
from pamtwin.outputs import check_log_output
from pamtwin.params import TestbedParams
from pamtwin.progress import Progress
from pamtwin.run.drivers import ClosedLoopDriver, Command, Driver
# the scenario's set-up lives in pamtwin.run.prepare (pamtwin.run.session builds on it); these names stay here too
from pamtwin.run.prepare import prepare, scenario_params, steps_of
from pamtwin.run.scenario import Scenario, resolved
from pamtwin.twin.core import Twin
from pamtwin.units import pa_abs_to_bar_gauge, rad_to_deg

#: Steps between two progress-bar updates of :func:`run_loop`.
PROGRESS_EVERY = 250


class Interrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"interrupted by signal {signum}")


@dataclasses.dataclass
class RunResult:
    path: pathlib.Path | None
    status: str
    samples: int
    t_end_s: float
    wall_s: float
    reason: str = ""
    summary: dict = dataclasses.field(default_factory=dict)


def exit_status(exc: BaseException) -> tuple[str, str]:
    """The ``pamtwin.status`` of a log whose run ended with ``exc``: (status, reason)."""
    if isinstance(exc, StopLoop):
        return exc.status, exc.reason
    if isinstance(exc, GeneratorExit):
        return "interrupted", "the loop was closed before its end"
    if isinstance(exc, SimulationDiverged):
        return "diverged", str(exc)
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted", str(exc) or "interrupted"
    return "failed", f"{type(exc).__name__}: {exc}"


#: A second signal this long after the first raises at once (the loop checks between two control periods,
#: every few ms of wall time: one that has not stopped by then is stuck inside a step).  Sooner, it waits:
#: raised at once it could land inside the log's own file writes, called back from the SDK.
STUCK_AFTER_S = 1.0


class CaughtSignals:
    """The SIGTERM/SIGINT caught by :func:`catch_signals`; :meth:`check` raises :class:`Interrupted` for it."""

    def __init__(self):
        self.signum = 0
        self.at = 0.0             # when the first came (time.monotonic)
        self.finalizing = False   # set while the sinks are closed: a signal then only waits

    def check(self) -> None:
        if self.signum:
            self.finalizing = True    # the loop stops for this one: a second signal waits for the finalization
            raise Interrupted(self.signum)


@contextlib.contextmanager
def catch_signals() -> Iterator[CaughtSignals]:
    """Catch SIGTERM and SIGINT inside the block (main thread only); a loop calls ``check()`` between steps.

    The first signal is only recorded, so that it never lands in the middle
    of a sample being written (which would leave an MCAP chunk half
    indexed); ``check()``, or leaving the block, raises :class:`Interrupted`.
    A second signal raises at once, for a loop stuck inside one step, if it
    comes :data:`STUCK_AFTER_S` or more after the first and the loop is not
    finalizing its sinks (``caught.finalizing``); otherwise it waits.
    """
    caught = CaughtSignals()

    def handler(signum, frame):
        if caught.signum and not caught.finalizing and time.monotonic() - caught.at >= STUCK_AFTER_S:
            raise Interrupted(signum)
        if not caught.signum:
            caught.signum, caught.at = signum, time.monotonic()
    old = {}
    for s in (signal.SIGTERM, signal.SIGINT):
        try:
            old[s] = signal.signal(s, handler)
        except ValueError:  # not the main thread
            pass
    try:
        yield caught
        caught.check()
    finally:
        for s, h in old.items():
            signal.signal(s, h)


# ---- the sample -------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def sample_builder(n_muscles: int) -> Callable[..., dict]:
    """``sample(t, angle, velocity, pressures, lengths, forces, payload_kg, cmd) -> dict``, the log record.

    Muscle ``k`` (0-based) goes to the contract's fields ``p{k+1}_pa``,
    ``u{k+1}_v``, ``f{k+1}_n``, ``s{k+1}_m``; a one-muscle model fills the
    second muscle's fields with the first's.  References the command does
    not give are the measured values (the contract's rule); without valve
    voltages (prescribed pressures) ``u`` is NaN.  The function is generated
    once per muscle count: a dict display is about twice as fast as
    ``dict(zip(...))``, and it runs every control period.
    """
    if n_muscles < 1:
        raise ValueError(f"n_muscles = {n_muscles}: must be >= 1")
    slots = [(j + 1, min(j, n_muscles - 1)) for j in range(max(n_muscles, 2))]   # (field number, muscle)

    def group(fmt: str, src: str) -> str:
        return "".join(f'"{fmt.format(i)}": {src}[{k}], ' for i, k in slots)
    src = ("def sample(t, angle, velocity, p, s, f, payload_kg, cmd):\n"
           "    ref = cmd.angle_ref_rad\n"
           "    pref = cmd.p_ref_pa\n"
           "    if pref is None:\n"
           "        pref = p\n"
           "    u = cmd.u_v\n"
           "    if u is None:\n"
           "        u = NO_VALVES\n"
           '    out = {"t_s": t, "angle_rad": angle, "velocity_rad_s": velocity, '
           '"angle_ref_rad": angle if ref is None else ref, '
           + group("p{}_pa", "p") + group("p{}_ref_pa", "pref") + group("u{}_v", "u") + group("f{}_n", "f")
           + '"payload_kg": payload_kg, ' + group("s{}_m", "s") + "}\n"
           "    if cmd.tau_ref_nm is not None:\n"
           '        out["tau_ref_nm"] = cmd.tau_ref_nm\n'
           "    if cmd.tau_ext_nm is not None:\n"
           '        out["tau_ext_nm"] = cmd.tau_ext_nm\n'
           "    return out\n")
    namespace: dict[str, Any] = {"NO_VALVES": (math.nan,) * n_muscles}
    exec(compile(src, f"<pamtwin sample of {n_muscles} muscle(s)>", "exec"), namespace)
    return namespace["sample"]


# ---- sinks --------------------------------------------------------------------------
class Sink(Protocol):
    """Where the loop's samples go: ``write`` once per control period, ``close`` once at the end.

    A sink must not change the sample it is given: every sink gets the same dict, and the log
    holds on to it until its next burst to the writer (see :meth:`pamtwin.log.writer.RunStream.write_sample`).
    """

    def write(self, sample: dict) -> None: ...

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        """The loop ended with ``status`` (complete, failed, diverged, interrupted) after ``t_end_s``."""


class LogSink:
    """Streams the samples into an MCAP run log, finalized with the run's exit status.

    With a ``scene`` the log also holds the 3D view (``/tf``, ``/scene``); with
    ``live`` options the same messages are served over the Foxglove WebSocket
    protocol while the file is written, the loop paced by :meth:`LiveServer.check`.
    """

    def __init__(self, path: str | pathlib.Path, scenario: Mapping[str, Any], params: Mapping[str, Any],
                 scene: TestbedScene | None = None, live: LiveOptions | None = None, robot=None):
        self.live: LiveServer | None = None
        if live is None:
            self.writer = RunLogWriter(path, scenario, params, scene=scene, robot=robot)
            self.write = self.writer.write_sample   # bound once: no wrapper call per sample
            return
        # the server first, so that a port in use fails before the log file exists
        stream = RunStream(scene, label=scenario_label(scenario))
        try:
            self.live = LiveServer(stream.context, live)
        except BaseException:
            stream.close("failed", "the live server did not start")
            raise
        try:
            self.writer = RunLogWriter(path, scenario, params, stream=stream, robot=robot)
        except BaseException:
            self.live.close()
            raise
        write, check = self.writer.write_sample, self.live.check

        def write_live(smp: dict) -> None:
            write(smp)
            check(smp["t_s"])
        self.write = write_live

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        try:
            self.writer.close(status=status, reason=reason, t_end_s=t_end_s)
        finally:
            if self.live is not None:
                self.live.close()


class CallbackSink:
    """Calls ``fn(sample)`` for each sample."""

    def __init__(self, fn: Callable[[dict], None]):
        self.write = fn

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        pass


class ArrayCollector:
    """Collects the fields ``keys`` of every sample; :meth:`arrays` gives one array per field."""

    def __init__(self, keys: Sequence[str]):
        self.keys = tuple(keys)
        self.rows: list[tuple] = []
        get = operator.itemgetter(*self.keys)
        append = self.rows.append
        self.write = lambda smp: append(get(smp))

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        pass

    def arrays(self) -> dict[str, np.ndarray]:
        table = np.array(self.rows, dtype=float).reshape(len(self.rows), len(self.keys))
        return {k: table[:, i].copy() for i, k in enumerate(self.keys)}


class ErrorPeak:
    """The largest ``|angle_ref_rad - angle_rad|`` so far (memory stays flat however long the run)."""

    def __init__(self):
        self.max_abs_rad = 0.0

    def write(self, smp: dict) -> None:
        e = abs(smp["angle_ref_rad"] - smp["angle_rad"])
        if e > self.max_abs_rad:
            self.max_abs_rad = e

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        pass


def close_all(sinks: Sequence[Sink], status: str, reason: str, t_end_s: float) -> None:
    """Close every sink, even when one fails to; the first failure is raised after."""
    first = None
    for s in sinks:
        try:
            s.close(status, reason, t_end_s)
        except BaseException as exc:  # noqa: BLE001 - re-raised below, after the other sinks are closed
            first = first or exc
    if first is not None:
        raise first


# ---- the loop -------------------------------------------------------------------------
class StopLoop(Exception):
    """Thrown into a paused :func:`loop_steps` by its consumer: the loop ends, its sinks closed with ``status``.

    ``status`` is one of the log's exit statuses (``complete``, ``interrupted``...), ``reason`` says why.
    """

    def __init__(self, status: str, reason: str):
        super().__init__(reason)
        self.status = status
        self.reason = reason


def loop_steps(twin: Twin, driver: Driver, n_steps: int, sinks: Sequence[Sink] = (),
               progress: Progress | None = None, caught: CaughtSignals | None = None,
               pause: bool = False) -> Generator[int, None, int]:
    """The one loop, as a generator: ``n_steps`` control periods of ``twin`` with ``driver``'s commands.

    Without ``pause`` it runs to its end at the first ``next`` (that is :func:`run_loop`).  With
    ``pause`` it yields ``k`` before each control period ``k`` (the twin at ``t = k dt``, the driver
    reset before the first), so that its consumer acts between two periods: a Gymnasium environment
    (:mod:`pamtwin.envs`) reads the sensors and hands its driver the action there.  Throwing
    :class:`StopLoop` into a paused loop ends it with that status; closing it (``close()``, or the
    generator collected) ends it as ``interrupted``.  ``caught``: the signals of the enclosing
    :func:`catch_signals`, checked between two periods; none: no signal is caught (an interrupt
    raises where it lands).  Whatever ends the loop, the sinks are closed with its exit status
    and the time reached.  Returns (as ``StopIteration.value``) the number of samples written.
    """
    dt = twin.control_dt_s
    sample = sample_builder(twin.n_muscles)
    writes = [s.write for s in sinks]
    step = twin.step
    if caught is None:
        caught = CaughtSignals()      # no handler sets it: nothing to check
    status, reason, k = "complete", "", 0
    try:
        driver.reset(twin)
        for k in range(n_steps):
            if pause:
                yield k
            if caught.signum:                              # an interrupt: stop between two steps
                caught.check()
            t = k * dt
            p, s, f = twin.readout()                       # 1. the twin at t
            cmd: Command = driver(t, twin)                 # 2. the command over [t, t + dt)
            smp = sample(t, twin.angle_rad, twin.velocity_rad_s, p, s, f, twin.payload_kg, cmd)   # 3.
            for write in writes:                           # 4.
                write(smp)
            if cmd.tau_ext_nm is not None:                 # 5. step with the command
                twin.set_external_torque(cmd.tau_ext_nm)
            if cmd.p_cmd_pa is not None:
                step(pressures_pa=cmd.p_cmd_pa)
            else:
                step(cmd.u_v)
            if progress is not None and k % PROGRESS_EVERY == 0:
                progress.update(t)
        k = n_steps
    except BaseException as exc:
        status, reason = exit_status(exc)
        raise
    finally:
        caught.finalizing = True     # a signal from here on waits for the sinks to be closed
        escaping = sys.exc_info()[1]
        if status == "complete" and escaping is not None:   # raised before the except clause set it
            status, reason = exit_status(escaping)
        close_all(sinks, status, reason, k * dt)
    return k


def run_loop(twin: Twin, driver: Driver, n_steps: int, sinks: Sequence[Sink] = (),
             progress: Progress | None = None) -> int:
    """Step ``twin`` ``n_steps`` control periods with ``driver``'s commands; each sample to every sink.

    The driver is reset first on the twin's current state.  Returns the
    number of samples written.  Whatever ends the loop (completion, an
    exception from the twin, the driver or a sink, an interrupt), the sinks
    are closed with its exit status (:func:`exit_status`) and the time
    reached, then the exception propagates.  The loop itself is
    :func:`loop_steps`, here run to its end under :func:`catch_signals`.
    """
    with catch_signals() as caught:
        for _ in loop_steps(twin, driver, n_steps, sinks, progress, caught):
            pass                      # without pause it yields nothing: it runs to its end here
    return n_steps


def timed_run(twin, driver, n_steps: int, sinks: Sequence[Sink], label: str, progress: bool | None,
              total_s: float | None = None) -> dict:
    """:func:`run_loop` under a progress bar over simulated seconds (``total_s``, default the run's; off for
    runs under 3000 periods unless ``progress`` asks), timed; returns ``samples``, ``duration_s``, ``wall_s``
    and ``real_time_factor`` of the run's summary."""
    dt = twin.control_dt_s
    bar = Progress(n_steps * dt if total_s is None else total_s, label,
                   enabled=progress if progress is not None else None)
    if n_steps < 3000 and progress is None:
        bar.enabled = False
    wall0 = time.perf_counter()
    with bar:
        run_loop(twin, driver, n_steps, sinks, bar)
    wall = time.perf_counter() - wall0
    return {"samples": n_steps, "duration_s": n_steps * dt, "wall_s": wall,
            "real_time_factor": (n_steps * dt / wall) if wall > 0 else math.inf}


def controller_time(driver) -> dict:
    """``controller_us_per_step`` of a closed-loop driver that timed its controller ({} where none stepped)."""
    steps = getattr(driver, "ctrl_steps", 0)
    return {"controller_us_per_step": 1e6 * driver.ctrl_time_s / steps} if steps else {}


def run_scenario(sc: Scenario, out: str | pathlib.Path | None, params: TestbedParams | str | pathlib.Path | None = None,
                 progress: bool | None = None, on_sample: Callable[[dict], None] | None = None,
                 live: LiveOptions | None = None) -> RunResult:
    """Run ``sc`` and log it to ``out`` (MCAP, with its 3D view); returns a :class:`RunResult`.

    ``on_sample(sample)`` is called with every sample (it must not change it).  ``live`` also serves
    the log's topics over the Foxglove WebSocket protocol as they are written
    (needs ``out``).  ``SimulationDiverged`` and interrupts (Ctrl-C, the live
    client leaving: :class:`~pamtwin.log.live.ClientDisconnected`) propagate
    after the log is finalized.
    """
    if out is not None:
        check_log_output(out, flag="output")   # before any work: a bad output path costs nothing
    elif live is not None:
        raise ScenarioError("--live: needs an output log (the live view streams what is written)")
    from pamtwin.run.session import session
    with session(sc, params) as s:      # a bad scenario fails here, before any file exists
        twin, driver, n, p = s.twin, s.driver, s.n_steps, s.params
        dt = p.sim.control_dt_s
        sinks: list[Sink] = []
        if out is not None:
            atm = p.gas.atmospheric_pa
            robot = twin.robot
            log = LogSink(out, resolved(sc), p.to_dict(), scene_for(twin, atm, p.valve.supply_pa - atm), live,
                          robot=robot)
            sinks.append(log)
            if robot is not None:
                sinks.append(RobotTopics(log.writer.stream, robot, twin))
        if on_sample is not None:
            sinks.append(CallbackSink(on_sample))
        peak = ErrorPeak() if sc.kind == "closed-loop" else None
        if peak is not None:
            sinks.append(peak)
        timing = timed_run(twin, driver, n, sinks, f"{sc.name}", progress, sc.duration_s)
        wall = timing["wall_s"]
        atm = p.gas.atmospheric_pa
        summary = {"scenario": sc.name, **timing, "final_angle_deg": rad_to_deg(twin.angle_rad),
                   "final_pressures_bar_gauge": [pa_abs_to_bar_gauge(x, atm) for x in twin.pressures_pa()]}
        if peak is not None and n:
            summary["max_abs_error_deg"] = rad_to_deg(peak.max_abs_rad)
            if isinstance(driver, ClosedLoopDriver):
                summary.update(controller_time(driver))
        return RunResult(pathlib.Path(out) if out else None, "complete", n, n * dt, wall, "", summary)


__all__ = ["CallbackSink", "ArrayCollector", "LogSink", "RunResult", "Sink", "StopLoop", "Interrupted", "catch_signals",
           "exit_status", "loop_steps", "prepare", "run_loop", "run_scenario", "sample_builder", "scenario_params",
           "steps_of"]
