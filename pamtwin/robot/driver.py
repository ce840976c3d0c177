"""A joint-space robot's scenario set up: its parameters, its twin at the start, the cascade per joint as driver."""
from __future__ import annotations

import importlib
import pathlib
import time

import numpy as np

from pamtwin.errors import ScenarioError
from pamtwin.robot import load_robot
from pamtwin.robot.scenario import JointScenario
from pamtwin.robot.setup import load_setup
from pamtwin.run.drivers import Command, check_pm_bar
from pamtwin.run.prepare import steps_of
from pamtwin.run.signals import build_signal
from pamtwin.units import bar_gauge_to_pa_abs, deg_to_rad

__all__ = ["JointCascadeDriver", "JointReferenceDriver", "own_stage", "prepare_joints", "scenario_setup"]


def scenario_setup(sc, params=None):
    """The parameters of a robot scenario's run: ``params`` (a file), else the scenario's ``params_file``, else
    the robot's default profile, with the scenario's overrides; read by the robot's code where its file has
    a layout of its own (its ``load_setup``: the Delta's), else by :func:`pamtwin.robot.setup.load_setup`."""
    spec = load_robot(sc.robot)
    path = params or (pathlib.Path(sc.base_dir) / sc.params_file if sc.params_file else None)
    own = own_stage(spec, "load_setup")
    return own(path, sc.params) if own is not None else load_setup(spec, path, sc.params)


def own_stage(spec, hook: str):
    """The robot's own answer to the generic stage's question ``hook`` (its ``robot.yaml``'s ``hooks``: a
    ``module:name``, imported when asked), or None where it has none."""
    target = spec.hooks.get(hook)
    if target is None:
        return None
    module, name = target.split(":")
    try:
        code = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is None or not module.startswith(exc.name):
            raise                      # a module the hook's own module imports: its own error
        raise ScenarioError(f"robot {spec.name}: hooks.{hook} = {target!r}: no module {module!r}") from None
    if not hasattr(code, name):
        raise ScenarioError(f"robot {spec.name}: hooks.{hook} = {target!r}: {module} has no {name!r}")
    return getattr(code, name)


class JointReferenceDriver:
    """A cascade on the joints (``ctrl``: :class:`controllers.joints.JointCascade` or a robot's own) tracking a
    reference per control period (``refs`` rows, at least ``n`` plus the preview), through the twin's encoders
    and pressure sensors; ``last`` holds the period's joint references and torques (for the log)."""

    def __init__(self, ctrl, refs: np.ndarray, dt: float, n: int, preview: bool):
        self.ctrl, self.refs, self.dt, self.n = ctrl, refs, dt, n
        self.horizon = ctrl.horizon if preview else 0
        self.last = None
        self.tau_extra_nm = None      # a torque per joint added to the computed torque (an agent's residual)
        self.ctrl_time_s, self.ctrl_steps = 0.0, 0

    def rest_pressures(self, theta) -> list[float]:
        return self.ctrl.rest_pressures(theta)

    def reset(self, twin) -> None:
        self.ctrl.reset(twin.angles_rad(), twin.sensor_pressures_pa())
        self.last = None

    def period(self, k: int, twin) -> None:
        """What a robot's driver does at control period ``k`` before its controller steps (nothing here)."""

    def __call__(self, t: float, twin) -> Command:
        k = min(int(round(t / self.dt)), self.n - 1)
        self.period(k, twin)
        ref = self.refs[k]
        future = self.refs[k + 1:k + 1 + self.horizon] if self.horizon else None
        t0 = time.perf_counter()
        if self.tau_extra_nm is None:
            out = self.ctrl.step(t, ref, twin.angles_rad(), twin.sensor_pressures_pa(), future)
        else:
            out = self.ctrl.step(t, ref, twin.angles_rad(), twin.sensor_pressures_pa(), future, self.tau_extra_nm)
        self.ctrl_time_s += time.perf_counter() - t0
        self.ctrl_steps += 1
        tau = out.tau_ref_nm
        self.last = ([float(x) for x in ref], None if tau is None else [float(x) for x in tau])
        return Command(list(out.u_v), None, float(ref[0]), list(out.p_ref_pa), float(tau[0]))


class JointCascadeDriver(JointReferenceDriver):
    """The testbed's cascade per joint with the robot's computed torque, on the scenario's joint references."""

    def __init__(self, sc: JointScenario, twin, n_steps: int):
        from controllers.joints import JointCascade, JointCascadeConfig
        from pamtwin.run.closed_loop import nominal_plant, pressure_loop_synthesis
        setup, spec, cs = twin.setup, twin.spec, sc.controller
        dt = twin.control_dt_s
        p = setup.params
        atm = p.gas.atmospheric_pa
        check_pm_bar(cs.pm_bar, p)
        nominal_model = own_stage(spec, "nominal_model")
        if nominal_model is None:
            raise ScenarioError(f"robot {spec.name}: its robot.yaml names no nominal_model (the controller's "
                                f"model of it, for the computed torque)")
        payload = sc.payload_kg if cs.nominal_payload_kg is None else cs.nominal_payload_kg
        model = nominal_model(setup.mechanics, p.arm.gravity_m_s2, payload)
        hinf = pressure_loop_synthesis(-100.0, 15.0, dt)     # the paper's disk
        plants = [nominal_plant(p) for _ in spec.joints]
        ctrl = JointCascade(model, plants, [0.0] * len(spec.joints), hinf, JointCascadeConfig(
            sample_time_s=dt, pm_pa=bar_gauge_to_pa_abs(cs.pm_bar, atm), gpc_horizon=cs.gpc_horizon,
            gpc_lambda=cs.gpc_lambda, gpc_preview=cs.preview, computed_torque=cs.computed_torque,
            pressure_feedforward=False))
        horizon = ctrl.horizon if cs.preview else 0
        t = np.arange(n_steps + horizon + 2) * dt
        cols = []
        for j in spec.joints:
            f = build_signal(sc.references[j], f"references.{j}", pathlib.Path(sc.base_dir))
            if isinstance(f, tuple):
                raise ScenarioError(f"references.{j}: a mirror signal has nothing to mirror here")
            cols.append([deg_to_rad(f(x)) for x in t])
        refs = np.array(cols).T
        limit = p.arm.angle_limit_rad
        if np.any(np.abs(refs) > limit):
            raise ScenarioError(f"references: reach {np.degrees(np.abs(refs).max()):.1f} deg; the joints' "
                                f"stops are at +/-{np.degrees(limit):.1f} deg")
        super().__init__(ctrl, refs, dt, n_steps, cs.preview)


def prepare_joints(sc: JointScenario, twin):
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
