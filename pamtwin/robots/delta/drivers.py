"""Drivers of the Delta twin for the one loop (:func:`pamtwin.run.loop.run_loop`).

:class:`DeltaClosedLoopDriver` tracks the scenario's plate path: the joint
references come from the inverse kinematics at every control period
(precomputed), the controller is the per-axis cascade or the PID baseline
of :mod:`controllers.delta`; it sees the encoder angles and the six
pressure sensors.  Open-loop Delta scenarios use
:class:`pamtwin.run.drivers.OpenLoopDriver` on their six valve signals.
"""
from __future__ import annotations

import math

import numpy as np

from pamtwin.robots.delta.nominal import axis_plants, delta_model
from pamtwin.robots.delta.scenario import DeltaScenario
from pamtwin.robots.delta.trajectory import PlatePath, adept_cycle, circle, hold
from pamtwin.errors import ScenarioError
from pamtwin.run.closed_loop import pressure_loop_synthesis
from pamtwin.robot.driver import JointReferenceDriver
from pamtwin.run.drivers import OpenLoopDriver, check_pm_bar
from pamtwin.run.prepare import steps_of
from pamtwin.units import bar_gauge_to_pa_abs


def plate_path(sc: DeltaScenario, dt: float) -> PlatePath:
    """The plate path of a scenario (positions, rates, the moves), without joint references."""
    tr = sc.trajectory
    try:
        if tr.type == "adept":
            return adept_cycle(dt, tr.cycle_time_s, tr.cycles, tr.centre_m, tr.across_m, tr.up_m, tr.direction_deg,
                               tr.dwell_s, tr.vertical_share, tr.settle_s)
        if tr.type == "circle":
            return circle(dt, tr.radius_m, tr.period_s, tr.turns, tr.centre_m, settle_s=tr.settle_s)
        return hold(dt, tr.hold_s, tr.centre_m)
    except ValueError as exc:
        raise ScenarioError(f"trajectory.{'cycle_time_s' if tr.type == 'adept' else 'turns'}: {exc}") from None


def scenario_path(sc: DeltaScenario, geometry, dt: float) -> PlatePath:
    """The plate path of a scenario with its joint references; a point out of reach is a ScenarioError."""
    from pamtwin.robots.delta.kinematics import KinematicsError
    path = plate_path(sc, dt)
    try:
        return path.joints(geometry)
    except KinematicsError as exc:
        raise ScenarioError(f"trajectory: {exc}") from None


def check_limits(path: PlatePath, limits: np.ndarray) -> None:
    lo, hi = path.theta_rad.min(0), path.theta_rad.max(0)
    for k in range(3):
        if lo[k] < limits[k, 0] or hi[k] > limits[k, 1]:
            raise ScenarioError(f"trajectory: axis_{k + 1} would need {math.degrees(lo[k]):.1f} to "
                                f"{math.degrees(hi[k]):.1f} deg; its stops are {math.degrees(limits[k, 0]):.1f} to "
                                f"{math.degrees(limits[k, 1]):.1f} deg")


def payload_schedule(sc: DeltaScenario, path: PlatePath, dt: float) -> list[tuple[int, float]]:
    """``(control step, mass)`` changes of a carried part (``carry: true``): none where it is held throughout.

    The part is let go at the end of the dwell after each place and picked up at the end of the dwell after
    each pick (the cycle starts holding it, at rest at the first pick)."""
    if not sc.carry or sc.trajectory.type != "adept":
        return []
    ends = [m.t_end_s + sc.trajectory.dwell_s for m in path.moves if m.kind in ("place", "pick")]
    kinds = [m.kind for m in path.moves if m.kind in ("place", "pick")]
    return [(int(round(t / dt)), 0.0 if kind == "place" else sc.payload_kg) for t, kind in zip(ends, kinds)]


class DeltaClosedLoopDriver(JointReferenceDriver):
    """The Delta's cascade (or PID baseline) on the twin's encoders and pressure sensors, on the joint
    references of the plate's path; a carried part is picked and placed at its steps."""

    def __init__(self, sc: DeltaScenario, twin, path: PlatePath):
        from controllers.delta import DeltaCascade, DeltaCascadeConfig, DeltaPIDCascade, DeltaPIDConfig
        cs = sc.controller
        s = twin.setup
        dt = twin.control_dt_s
        atm = s.params.gas.atmospheric_pa
        check_pm_bar(cs.pm_bar, s.params)
        pm = bar_gauge_to_pa_abs(cs.pm_bar, atm)
        hinf = pressure_loop_synthesis(cs.disk_center, cs.disk_radius, dt)
        plants = axis_plants(s)
        if cs.type == "cascade":
            payload = sc.payload_kg if cs.nominal_payload_kg is None else cs.nominal_payload_kg
            ctrl = DeltaCascade(delta_model(s, payload, cs.elbow_share), plants, twin.mid_angles, hinf,
                                DeltaCascadeConfig(sample_time_s=dt, pm_pa=pm, gpc_horizon=cs.gpc_horizon,
                                                   gpc_lambda=cs.gpc_lambda, gpc_preview=cs.preview,
                                                   v_limit_rad_s2=cs.v_limit_rad_s2, computed_torque=cs.computed_torque))
        else:
            ctrl = DeltaPIDCascade(plants, twin.mid_angles, hinf, DeltaPIDConfig(
                sample_time_s=dt, pm_pa=pm, kp_nm_rad=cs.kp, ki_nm_rad_s=cs.ki, kd_nm_s_rad=cs.kd))
        th = path.theta_rad
        horizon = ctrl.horizon if cs.preview else 0
        # references padded with the last one to the end of the preview
        super().__init__(ctrl, np.vstack([th, np.repeat(th[-1:], horizon + 2, axis=0)]), dt, len(th), cs.preview)
        self.path = path
        self.plate = np.vstack([path.x_m, np.repeat(path.x_m[-1:], 2, axis=0)])
        self.last_plate = None                # the period's plate reference, for the log
        # a carried part: the twin's payload changes at these steps, and the cascade's nominal one with it
        # (the controller knows when it picks and places) unless a nominal payload is given
        self.events = payload_schedule(sc, path, dt)
        self.follow = cs.type == "cascade" and cs.nominal_payload_kg is None
        self._next = 0

    def reset(self, twin) -> None:
        super().reset(twin)
        self.last_plate = None
        self._next = 0

    def period(self, k: int, twin) -> None:
        while self._next < len(self.events) and self.events[self._next][0] <= k:
            mass = self.events[self._next][1]
            twin.set_payload(mass)
            if self.follow:
                self.ctrl.model = self.ctrl.model.with_payload(mass)
            self._next += 1
        self.last_plate = self.plate[k]


def prepare_delta(sc: DeltaScenario, twin):
    """Put the twin at the start of the scenario's path (at rest, pressures at pm); return (driver, steps,
    ``{"path": the plate path}``) (the session's ``prepare``)."""
    dt = twin.control_dt_s
    path = scenario_path(sc, twin.geometry, dt)
    check_limits(path, twin.limits)
    atm = twin.setup.params.gas.atmospheric_pa
    twin.reset(theta=path.theta_rad[0], payload_kg=sc.payload_kg)
    # an open-loop scenario's six valve signals are read as the testbed's (its valves and base_dir)
    driver = OpenLoopDriver(sc, twin) if sc.kind == "open-loop" else DeltaClosedLoopDriver(sc, twin, path)
    if sc.initial.pressures_bar_gauge:
        pres = [bar_gauge_to_pa_abs(x, atm) for x in sc.initial.pressures_bar_gauge]
    elif isinstance(driver, DeltaClosedLoopDriver):
        pres = driver.ctrl.rest_pressures(path.theta_rad[0])    # the controller's own holding pressures
    else:
        pres = [bar_gauge_to_pa_abs(sc.controller.pm_bar, atm)] * 6
    twin.reset(theta=path.theta_rad[0], pressures_pa=pres, payload_kg=sc.payload_kg)
    duration = sc.duration_s if sc.duration_s is not None else len(path.t_s) * dt
    n = steps_of(duration, dt)
    if n < 1:
        raise ScenarioError(f"duration_s = {duration:g}: shorter than one control period")
    return driver, n, {"path": path}
