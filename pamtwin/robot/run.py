"""Running a joint-space robot's scenario (:mod:`pamtwin.robot.scenario`) through the one loop.

The twin is :class:`pamtwin.robot.twin.RobotTwin` on the robot's scene; the driver the testbed's cascade on
each joint (:class:`controllers.joints.JointCascade`) with the robot's computed torque (its code's
``nominal_model``), acting through the encoders and the pressure sensors; the log holds ``/pam/sample``
(the first joint as "the arm"), the per-joint and per-muscle topics, ``/tf`` and ``/scene``.
"""
from __future__ import annotations

import importlib
import math
import pathlib
import time

import numpy as np

from pamtwin.errors import ScenarioError
from pamtwin.log.robot import RobotTopics
from pamtwin.log.scene import scene_for
from pamtwin.outputs import check_log_output
from pamtwin.progress import Progress
from pamtwin.robot import load_robot
from pamtwin.robot.scenario import JointScenario, resolved
from pamtwin.robot.setup import load_setup
from pamtwin.robot.twin import RobotTwin
from pamtwin.run.drivers import Command
from pamtwin.run.loop import CallbackSink, LogSink, RunResult, run_loop, steps_of
from pamtwin.run.signals import build_signal
from pamtwin.units import bar_gauge_to_pa_abs, deg_to_rad

__all__ = ["JointCascadeDriver", "run_joint_scenario", "scenario_setup"]


def scenario_setup(sc: JointScenario, params=None):
    spec = load_robot(sc.robot)
    path = params or (pathlib.Path(sc.base_dir) / sc.params_file if sc.params_file else None)
    return load_setup(spec, path, sc.params)


def robot_code(spec):
    if not spec.code:
        raise ScenarioError(f"robot {spec.name}: its robot.yaml names no code (the controller's model of it)")
    return importlib.import_module(spec.code)


class JointCascadeDriver:
    """The cascade per joint on the twin's encoders and pressure sensors; ``last`` holds the period's references."""

    def __init__(self, sc: JointScenario, twin: RobotTwin, n_steps: int):
        from controllers.joints import JointCascade, JointCascadeConfig
        from pamtwin.run.closed_loop import nominal_plant, pressure_loop_synthesis
        setup, spec, cs = twin.setup, twin.spec, sc.controller
        self.dt = dt = twin.control_dt_s
        p = setup.params
        atm = p.gas.atmospheric_pa
        supply_bar = (p.valve.supply_pa - atm) / 1e5
        if not 0.2 <= cs.pm_bar <= supply_bar - 0.2:
            raise ScenarioError(f"controller.pm_bar = {cs.pm_bar}: must lie between 0.2 bar and the supply less "
                                f"0.2 bar ({supply_bar - 0.2:.2f} bar gauge)")
        code = robot_code(spec)
        payload = sc.payload_kg if cs.nominal_payload_kg is None else cs.nominal_payload_kg
        model = code.nominal_model(setup.mechanics, p.arm.gravity_m_s2, payload)
        hinf = pressure_loop_synthesis(-100.0, 15.0, dt)     # the paper's disk
        plants = [nominal_plant(p) for _ in spec.joints]
        self.ctrl = JointCascade(model, plants, [0.0] * len(spec.joints), hinf, JointCascadeConfig(
            sample_time_s=dt, pm_pa=bar_gauge_to_pa_abs(cs.pm_bar, atm), gpc_horizon=cs.gpc_horizon,
            gpc_lambda=cs.gpc_lambda, gpc_preview=cs.preview, computed_torque=cs.computed_torque,
            pressure_feedforward=False))
        self.horizon = self.ctrl.horizon if cs.preview else 0
        t = np.arange(n_steps + self.horizon + 2) * dt
        cols = []
        for j in spec.joints:
            f = build_signal(sc.references[j], f"references.{j}", pathlib.Path(sc.base_dir))
            if isinstance(f, tuple):
                raise ScenarioError(f"references.{j}: a mirror signal has nothing to mirror here")
            cols.append([deg_to_rad(f(x)) for x in t])
        self.refs = np.array(cols).T
        limit = p.arm.angle_limit_rad
        if np.any(np.abs(self.refs) > limit):
            raise ScenarioError(f"references: reach {np.degrees(np.abs(self.refs).max()):.1f} deg; the joints' "
                                f"stops are at +/-{np.degrees(limit):.1f} deg")
        self.n = n_steps
        self.last = None
        self.ctrl_time_s, self.ctrl_steps = 0.0, 0

    def rest_pressures(self, theta) -> list[float]:
        return self.ctrl.rest_pressures(theta)

    def reset(self, twin) -> None:
        self.ctrl.reset(twin.angles_rad(), twin.sensor_pressures_pa())
        self.last = None

    def __call__(self, t: float, twin) -> Command:
        k = min(int(round(t / self.dt)), self.n - 1)
        ref = self.refs[k]
        future = self.refs[k + 1:k + 1 + self.horizon] if self.horizon else None
        t0 = time.perf_counter()
        out = self.ctrl.step(t, ref, twin.angles_rad(), twin.sensor_pressures_pa(), future)
        self.ctrl_time_s += time.perf_counter() - t0
        self.ctrl_steps += 1
        self.last = ([float(x) for x in ref], [float(x) for x in out.tau_ref_nm])
        return Command(list(out.u_v), None, float(ref[0]), list(out.p_ref_pa), float(out.tau_ref_nm[0]))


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


def prepare_joints(sc: JointScenario, twin: RobotTwin):
    """Put ``twin`` at the scenario's start (at rest, the controller's holding pressures unless given); return
    (driver, control periods)."""
    n = steps_of(sc.duration_s, twin.control_dt_s)
    if n < 1:
        raise ScenarioError(f"duration_s = {sc.duration_s:g}: shorter than one control period")
    driver = JointCascadeDriver(sc, twin, n)
    atm = twin.setup.params.gas.atmospheric_pa
    th0 = [deg_to_rad(sc.initial.angles_deg[j]) if j in sc.initial.angles_deg else float(driver.refs[0, k])
           for k, j in enumerate(twin.spec.joints)]
    twin.reset(th0, payload_kg=sc.payload_kg)
    pres = ([bar_gauge_to_pa_abs(x, atm) for x in sc.initial.pressures_bar_gauge]
            if sc.initial.pressures_bar_gauge else driver.rest_pressures(th0))
    twin.reset(th0, pres, sc.payload_kg)
    return driver, n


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
        dt = twin.control_dt_s
        bar = Progress(n * dt, sc.name, enabled=progress if progress is not None else None)
        if n < 3000 and progress is None:
            bar.enabled = False
        wall0 = time.perf_counter()
        with bar:
            run_loop(twin, driver, n, sinks, bar)
        wall = time.perf_counter() - wall0
        summary = {"scenario": sc.name, "robot": spec.name, "samples": n, "duration_s": n * dt, "wall_s": wall,
                   "real_time_factor": (n * dt / wall) if wall > 0 else math.inf,
                   "final_angles_deg": {j: float(np.degrees(x)) for j, x in zip(spec.joints, twin.angles_rad())},
                   **errors.summary()}
        if driver.ctrl_steps:
            summary["controller_us_per_step"] = 1e6 * driver.ctrl_time_s / driver.ctrl_steps
        return RunResult(pathlib.Path(out) if out else None, "complete", n, n * dt, wall, "", summary)
