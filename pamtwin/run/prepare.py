"""A testbed scenario's parameters, its number of control periods, and its twin put at its start with its driver."""
from __future__ import annotations

import math
import pathlib

from pamtwin.errors import ScenarioError
from pamtwin.params import TestbedParams, load_params, with_overrides
from pamtwin.run.drivers import Driver, make_driver
from pamtwin.run.scenario import Scenario
from pamtwin.units import bar_gauge_to_pa_abs, deg_to_rad

__all__ = ["prepare", "scenario_params", "steps_of"]


def steps_of(duration_s: float, dt: float) -> int:
    """Control periods in a run of ``duration_s``."""
    return int(math.floor(duration_s / dt + 1e-9))


def scenario_params(sc: Scenario, params: TestbedParams | str | pathlib.Path | None = None) -> TestbedParams:
    if params is None or isinstance(params, (str, pathlib.Path)):
        path = params or (pathlib.Path(sc.base_dir) / sc.params_file if sc.params_file else None)
        return load_params(path, sc.params)
    return with_overrides(params, sc.params) if sc.params else params


def prepare(sc: Scenario, twin, p: TestbedParams) -> Driver:
    """Put ``twin`` in the scenario's initial state and payload schedule; return its driver."""
    atm = p.gas.atmospheric_pa
    pres = list(sc.initial.pressures_bar_gauge)
    if len(pres) != twin.n_muscles:
        raise ScenarioError(f"initial.pressures_bar_gauge = {pres}: needs {twin.n_muscles} values, one per muscle")
    payload0 = p.arm.payload_kg if sc.payload.mass_kg is None else sc.payload.mass_kg
    twin.reset(angle_rad=deg_to_rad(sc.initial.angle_deg), velocity_rad_s=deg_to_rad(sc.initial.velocity_deg_s),
               pressures_pa=[bar_gauge_to_pa_abs(x, atm) for x in pres], payload_kg=payload0)
    for c in sc.payload.changes:
        twin.schedule_payload(c.t_s, c.mass_kg)
    return make_driver(sc, twin, p)
