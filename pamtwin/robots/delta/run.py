"""Running a Delta scenario through the one loop, logged with the many-axes extension of the contract.

The loop is :func:`pamtwin.run.loop.run_loop`, unchanged: the Delta twin has
the attributes it reads, the driver is a :mod:`pamtwin.robots.delta.drivers` one,
the sinks are the MCAP log (``/pam/sample``), the extension's topics
(:class:`pamtwin.robots.delta.log.DeltaTopics`) and a recorder for the metrics.
"""
from __future__ import annotations

import pathlib
from typing import Callable

from pamtwin.robots.delta.drivers import DeltaClosedLoopDriver
from pamtwin.robots.delta.log import DeltaTopics
from pamtwin.robots.delta.metrics import DeltaRecorder, delta_metrics, joint_errors
from pamtwin.robots.delta.scenario import DeltaScenario, resolved
from pamtwin.robots.delta.twin import DeltaTwin
from pamtwin.errors import ScenarioError
from pamtwin.log.robot import RobotTopics
from pamtwin.log.scene import scene_for
from pamtwin.robot import load_robot
from pamtwin.outputs import check_log_output
from pamtwin.run.loop import CallbackSink, LogSink, RunResult, controller_time, timed_run


def run_delta_scenario(sc: DeltaScenario, out: str | pathlib.Path | None, params=None, progress: bool | None = None,
                       on_sample: Callable[[dict], None] | None = None, sinks_extra=(), live=None) -> RunResult:
    """Run a Delta scenario, logging to ``out`` (MCAP) if given; the summary holds the Delta metrics and, as a
    joint robot's does, each joint's errors (``summary["joints"]``).

    The log holds the run-log contract's topics for any robot (``/pam/sample``, the per-joint and
    per-muscle topics, ``/tf``, ``/scene``) and the Delta's own (``/pam/axis/*``, ``/pam/plate``);
    ``live`` also serves them over the Foxglove WebSocket protocol as they are written."""
    if out is not None:
        check_log_output(out, flag="output")
    elif live is not None:
        raise ScenarioError("--live: needs an output log (the live view streams what is written)")
    from pamtwin.run.session import session
    with session(sc, params) as s:
        twin, driver, n, setup, path = s.twin, s.driver, s.n_steps, s.extra["setup"], s.extra["path"]
        rec = DeltaRecorder(twin, driver)
        sinks: list = []
        if out is not None:
            sinks += delta_log_sinks(out, sc, setup, twin, driver, live)
        sinks.append(rec)
        if on_sample is not None:
            sinks.append(CallbackSink(on_sample))
        sinks += list(sinks_extra)
        summary = {"scenario": sc.name, **timed_run(twin, driver, n, sinks, sc.name, progress)}
        if isinstance(driver, DeltaClosedLoopDriver):
            summary.update(controller_time(driver))
        arrays = rec.arrays()
        summary.update(delta_metrics(arrays, path, setup.params.gas.atmospheric_pa).as_dict())
        summary["joints"] = joint_errors(arrays, twin.spec.joints)
        return RunResult(pathlib.Path(out) if out else None, "complete", n, summary["duration_s"], summary["wall_s"], "",
                         summary)


def delta_log_sinks(out, sc: DeltaScenario, setup, twin: DeltaTwin, driver, live=None) -> list:
    """The sinks of a Delta run's log: the MCAP log with its 3D view, the Delta's topics, the per-joint
    and per-muscle topics."""
    spec = twin.robot or load_robot("delta")     # a Delta model of the user's: named as the package's
    atm = setup.params.gas.atmospheric_pa
    scene = scene_for(twin, atm, setup.params.valve.supply_pa - atm)
    log = LogSink(out, dict(resolved(sc), robot="delta"), {**setup.params.to_dict(), "delta": _plain(setup.delta)},
                  scene=scene, live=live, robot=spec)
    return [log, DeltaTopics(log.writer, twin, driver),
            RobotTopics(log.writer.stream, spec, twin.core, _references(driver))]


def _references(driver):
    """The joint references of a Delta driver's last command (``driver.last``), for the per-joint topics."""
    def refs(smp):
        ref = getattr(driver, "last", None)
        if ref is None:
            return None, None
        return [float(x) for x in ref.theta_rad], None if ref.tau_nm is None else [float(x) for x in ref.tau_nm]
    return refs


def _plain(obj):
    from pamtwin.config import to_plain
    return to_plain(obj)
