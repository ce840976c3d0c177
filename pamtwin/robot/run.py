"""Running a joint-space robot's scenario (:mod:`pamtwin.robot.scenario`) through the one loop.

The twin is :class:`pamtwin.robot.twin.RobotTwin` on the robot's scene; the driver the testbed's cascade on
each joint (:class:`controllers.joints.JointCascade`) with the robot's computed torque (its code's
``nominal_model``), acting through the encoders and the pressure sensors; the log holds ``/pam/sample``
(the first joint as "the arm"), the per-joint and per-muscle topics, ``/tf`` and ``/scene``.
"""
from __future__ import annotations

import pathlib

import numpy as np

from pamtwin.errors import ScenarioError
from pamtwin.log.robot import RobotTopics
from pamtwin.log.scene import scene_for
from pamtwin.outputs import check_log_output
from pamtwin.robot.driver import own_stage
from pamtwin.robot.scenario import JointScenario, resolved
from pamtwin.run.loop import CallbackSink, LogSink, RunResult, controller_time, timed_run

__all__ = ["load_robot_scenario", "run_joint_scenario", "run_robot_scenario", "resolved_robot_run", "metric_keys",
           "metrics_of_summary"]


class JointErrors:
    """Per joint: the largest and the rms |reference - angle| (a sink; memory stays flat)."""

    def __init__(self, twin, driver, names):
        self.twin, self.driver, self.names = twin, driver, list(names)
        self.max = np.zeros(len(names))
        self.sq = np.zeros(len(names))
        self.n = 0

    def write(self, smp) -> None:
        if self.driver.last is None:
            return
        e = np.abs(np.asarray(self.driver.last[0]) - self.twin.angles_rad())
        np.maximum(self.max, e, out=self.max)
        self.sq += e * e
        self.n += 1

    def close(self, *a) -> None:
        pass

    def summary(self) -> dict:
        rms = np.sqrt(self.sq / max(self.n, 1))
        return {"joints": {n: {"max_abs_error_deg": float(np.degrees(m)), "rms_error_deg": float(np.degrees(r))}
                           for n, m, r in zip(self.names, self.max, rms)}}


def run_joint_scenario(sc: JointScenario, out, params=None, progress: bool | None = None, on_sample=None,
                       live=None) -> RunResult:
    """Run a joint-space robot's scenario, logging to ``out`` (MCAP) if given; ``live`` streams it too."""
    if out is not None:
        check_log_output(out, flag="output")
    elif live is not None:
        raise ScenarioError("--live: needs an output log (the live view streams what is written)")
    from pamtwin.run.session import session
    with session(sc, params) as s:
        twin, driver, n, p = s.twin, s.driver, s.n_steps, s.params
        spec = twin.spec
        atm = p.gas.atmospheric_pa
        errors = JointErrors(twin, driver, spec.joints)
        sinks: list = []
        if out is not None:
            scene = scene_for(twin, atm, p.valve.supply_pa - atm)
            log = LogSink(out, resolved(sc), p.to_dict(), scene=scene, live=live, robot=spec)
            refs = lambda smp: (None, None) if driver.last is None else driver.last   # noqa: E731
            sinks += [log, RobotTopics(log.writer.stream, spec, twin.core, refs)]
        sinks.append(errors)
        if on_sample is not None:
            sinks.append(CallbackSink(on_sample))
        summary = {"scenario": sc.name, "robot": spec.name, **timed_run(twin, driver, n, sinks, sc.name, progress),
                   "final_angles_deg": {j: float(np.degrees(x)) for j, x in zip(spec.joints, twin.angles_rad())},
                   **errors.summary(), **controller_time(driver)}
        return RunResult(pathlib.Path(out) if out else None, "complete", n, summary["duration_s"], summary["wall_s"], "",
                         summary)


def load_robot_scenario(source, sets=(), duration_s: float | None = None):
    """A scenario of any robot but the testbed: by its robot's own loader (its code's ``load_scenario``: the
    Delta's) or as a joint-space robot's (:func:`pamtwin.robot.scenario.load_joint_scenario`)."""
    from pamtwin.robot.scenario import load_joint_scenario, scenario_robot
    spec = scenario_robot(source)
    own = own_stage(spec, "load_scenario") if spec is not None else None
    return own(source, sets, duration_s) if own is not None else load_joint_scenario(source, sets, duration_s)


def run_robot_scenario(sc, out, params=None, progress: bool | None = None, live=None) -> RunResult:
    """Run a scenario of :func:`load_robot_scenario` by its robot's own runner (its code's ``run_scenario``) or
    :func:`run_joint_scenario`."""
    from pamtwin.robot import load_robot
    own = own_stage(load_robot(sc.robot), "run_scenario")
    return (own or run_joint_scenario)(sc, out, params=params, progress=progress, live=live)


def resolved_robot_run(sc) -> tuple[dict, dict]:
    """What a run of robot scenario ``sc`` depends on: (its resolved scenario, its resolved parameters), by its
    robot's code (``resolved_run``: the Delta's) or, for a joint-space robot, the scenario and the twin's
    parameters with the robot's ``mechanics`` section (a sweep hashes them into its run id)."""
    from pamtwin.config import to_plain
    from pamtwin.robot import load_robot
    from pamtwin.robot.driver import scenario_setup
    own = own_stage(load_robot(sc.robot), "resolved_run")
    if own is not None:
        return own(sc)
    setup = scenario_setup(sc)
    return resolved(sc), {**setup.params.to_dict(), "mechanics": to_plain(dict(setup.mechanics))}


def metric_keys(spec) -> list[str]:
    """The metrics of a run of robot ``spec`` (a :class:`pamtwin.robot.RobotSpec`), known before any run: per
    joint ``<joint>.max_abs_error_deg`` and ``<joint>.rms_error_deg``, then its code's task metrics
    (``task_metric_keys``: the Delta's), as :func:`metrics_of_summary` flattens a run's summary."""
    own = own_stage(spec, "task_metric_keys")
    return ([f"{j}.{m}" for j in spec.joints for m in ("max_abs_error_deg", "rms_error_deg")]
            + list(own() if own is not None else ()))


def metrics_of_summary(spec, summary: dict) -> dict:
    """:func:`metric_keys` -> value of a run's summary (``summary["joints"]`` flattened; None where absent)."""
    out = {}
    for key in metric_keys(spec):
        joint, _, m = key.partition(".")
        if m and joint in spec.joints:
            out[key] = summary.get("joints", {}).get(joint, {}).get(m)
        else:
            out[key] = summary.get(key)
    return out
