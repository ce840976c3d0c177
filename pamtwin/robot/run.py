"""Running a robot's scenario (any robot but the testbed) through the one loop.

The twin and the driver come from :func:`pamtwin.run.session.session` (the joint-space robots': the
testbed's cascade on each joint, :class:`controllers.joints.JointCascade`, with the robot's computed
torque, acting through the encoders and the pressure sensors); the log holds ``/pam/sample`` (the first
joint as "the arm"), the per-joint and per-muscle topics, ``/tf`` and ``/scene``; the summary each joint's
errors.  A robot's code may add its task (its ``run_task(session)``: the Delta's plate topic and metrics).
"""
from __future__ import annotations

import pathlib

import numpy as np

from pamtwin.errors import ScenarioError
from pamtwin.log.robot import RobotTopics
from pamtwin.log.scene import scene_for
from pamtwin.outputs import check_log_output
from pamtwin.robot.driver import own_stage
from pamtwin.run.loop import CallbackSink, LogSink, RunResult, controller_time, timed_run

__all__ = ["load_robot_scenario", "run_robot_scenario", "format_robot_summary", "robot_log_sinks",
           "resolved_robot_run", "metric_keys", "metrics_of_summary"]


class JointErrors:
    """Per joint: the largest and the rms |reference - angle| (a sink; memory stays flat); none without
    references (an open-loop run)."""

    def __init__(self, twin, driver, names):
        self.twin, self.driver, self.names = twin, driver, list(names)
        self.max = np.zeros(len(names))
        self.sq = np.zeros(len(names))
        self.n = 0

    def write(self, smp) -> None:
        last = getattr(self.driver, "last", None)
        if last is None:
            return
        e = np.abs(np.asarray(last[0]) - self.twin.angles_rad())
        np.maximum(self.max, e, out=self.max)
        self.sq += e * e
        self.n += 1

    def close(self, *a) -> None:
        pass

    def summary(self) -> dict:
        if not self.n:
            return {}
        rms = np.sqrt(self.sq / self.n)
        return {"joints": {n: {"max_abs_error_deg": float(np.degrees(m)), "rms_error_deg": float(np.degrees(r))}
                           for n, m, r in zip(self.names, self.max, rms)}}


def _references(driver):
    """The joint references and torques of the driver's last command (``driver.last``), for the log."""
    return lambda smp: getattr(driver, "last", None) or (None, None)


def robot_log_sinks(out, scenario: dict, setup, twin, references, live=None) -> list:
    """The sinks of a robot's run log: the MCAP log (the scenario and the parameters, its mechanics too, in
    its metadata; the 3D view) and the per-joint and per-muscle topics; ``references(sample)`` gives the
    period's joint references and torques."""
    from pamtwin.config import to_plain
    p = setup.params
    atm = p.gas.atmospheric_pa
    meta = {**p.to_dict(), "mechanics": to_plain(setup.mechanics)}
    log = LogSink(out, scenario, meta, scene=scene_for(twin, atm, p.valve.supply_pa - atm), live=live,
                  robot=twin.spec)
    return [log, RobotTopics(log.writer.stream, twin.spec, twin.core, references)]


def run_robot_scenario(sc, out, params=None, progress: bool | None = None, live=None, on_sample=None) -> RunResult:
    """Run a scenario of :func:`load_robot_scenario`, logging to ``out`` (MCAP) if given; ``live`` streams it
    too.  The summary holds each joint's errors and the final angles, and the robot's task metrics."""
    if out is not None:
        check_log_output(out, flag="output")
    elif live is not None:
        raise ScenarioError("--live: needs an output log (the live view streams what is written)")
    from pamtwin.run.session import session
    with session(sc, params) as s:
        twin, driver, n = s.twin, s.driver, s.n_steps
        spec = twin.spec
        task = own_stage(spec, "run_task")
        task = task(s) if task is not None else None
        errors = JointErrors(twin, driver, spec.joints)
        sinks: list = []
        if out is not None:
            sinks += robot_log_sinks(out, sc.resolved(), s.extra["setup"], twin, _references(driver), live)
        if task is not None:
            sinks += task.sinks(sinks[0].writer if out is not None else None)
        sinks.append(errors)
        if on_sample is not None:
            sinks.append(CallbackSink(on_sample))
        summary = {"scenario": sc.name, "robot": spec.name, **timed_run(twin, driver, n, sinks, sc.name, progress),
                   "final_angles_deg": {j: float(np.degrees(x)) for j, x in zip(spec.joints, twin.angles_rad())},
                   **errors.summary(), **controller_time(driver), **(task.summary() if task is not None else {})}
        return RunResult(pathlib.Path(out) if out else None, "complete", n, summary["duration_s"], summary["wall_s"], "",
                         summary)


def format_robot_summary(res: RunResult) -> str:
    """What ``pamtwin run`` prints of a robot's run: speed, each joint's errors, the robot's task metrics."""
    s = res.summary
    lines = [f"{s['scenario']} ({s['robot']}): {res.samples} samples, {s['duration_s']:.3f} s simulated in "
             f"{s['wall_s']:.2f} s ({s['real_time_factor']:.1f}x real time)"
             + (f"; controller {s['controller_us_per_step']:.1f} us per step" if "controller_us_per_step" in s else "")]
    for j, e in s.get("joints", {}).items():
        lines.append(f"  {j:12s} max |error| {e['max_abs_error_deg']:.3f} deg, rms {e['rms_error_deg']:.3f} deg, "
                     f"final {s['final_angles_deg'][j]:.3f} deg")
    from pamtwin.robot import load_robot
    fmt = own_stage(load_robot(s["robot"]), "format_summary")
    if fmt is not None:
        lines.append(fmt(s))
    return "\n".join(lines)


def load_robot_scenario(source, sets=(), duration_s: float | None = None):
    """A scenario of any robot but the testbed: by its robot's own loader (its code's ``load_scenario``: the
    Delta's) or as a joint-space robot's (:func:`pamtwin.robot.scenario.load_joint_scenario`)."""
    from pamtwin.robot.scenario import load_joint_scenario, scenario_robot
    spec = scenario_robot(source)
    own = own_stage(spec, "load_scenario") if spec is not None else None
    return own(source, sets, duration_s) if own is not None else load_joint_scenario(source, sets, duration_s)


def resolved_robot_run(sc) -> tuple[dict, dict]:
    """What a run of robot scenario ``sc`` depends on: (its resolved scenario, its resolved parameters: the
    twin's and the robot's ``mechanics``, as its log holds them); a sweep hashes them into its run id."""
    from pamtwin.config import to_plain
    from pamtwin.robot.driver import scenario_setup
    setup = scenario_setup(sc)
    nominal = own_stage(setup.spec, "nominal_model")
    if nominal is not None:      # the controller's model is built when the run starts: its values checked now
        nominal(setup.mechanics, setup.params.arm.gravity_m_s2, sc.payload_kg)
    return sc.resolved(), {**setup.params.to_dict(), "mechanics": to_plain(setup.mechanics)}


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
