"""Run a scenario on the twin and stream it into a run log.

The loop, once per control period ``k`` (``t = k * dt``): read the twin,
let the driver (open-loop signals, or a controller) choose the valve
commands, write the sample of time ``t`` (state at ``t``, commands held
over ``[t, t + dt)``), then step the twin.  A failure or an interrupt
(Ctrl-C, SIGTERM) finalizes the log with a ``pamtwin.status`` record, so
what was recorded stays readable.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import pathlib
import signal
import time
from typing import Callable

from pamtwin.errors import ScenarioError, SimulationDiverged
from pamtwin.log.runlog import RunLogWriter
from pamtwin.params import TestbedParams, load_params, with_overrides
from pamtwin.progress import Progress
from pamtwin.run.scenario import Scenario, resolved
from pamtwin.run.signals import build_signal
from pamtwin.twin.core import Twin
from pamtwin.units import bar_gauge_to_pa_abs, deg_to_rad, pa_abs_to_bar_gauge, rad_to_deg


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
    if isinstance(exc, SimulationDiverged):
        return "diverged", str(exc)
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted", str(exc) or "interrupted"
    return "failed", f"{type(exc).__name__}: {exc}"


@contextlib.contextmanager
def _signals_raise():
    """Turn SIGTERM (and SIGINT) into ``Interrupted`` while a run is in progress."""
    def handler(signum, frame):
        raise Interrupted(signum)
    old = {}
    for s in (signal.SIGTERM, signal.SIGINT):
        try:
            old[s] = signal.signal(s, handler)
        except ValueError:  # not the main thread
            pass
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class OpenLoopDriver:
    """Valve voltages from the scenario's signals (V)."""

    def __init__(self, sc: Scenario, twin: Twin):
        base = pathlib.Path(sc.base_dir)
        if len(sc.valves) != twin.n_muscles:
            raise ScenarioError(f"valves: {len(sc.valves)} signal(s) for a model with {twin.n_muscles} PAM actuator(s)")
        self.sigs = [build_signal(v, f"valves[{i}]", base) for i, v in enumerate(sc.valves)]
        for i, s in enumerate(self.sigs):
            if isinstance(s, tuple) and (s[1] >= len(self.sigs) or isinstance(self.sigs[s[1]], tuple)):
                raise ScenarioError(f"valves[{i}].of = {s[1]}: must name a non-mirror valve")

    def reset(self, twin: Twin) -> None:
        pass

    def __call__(self, t: float, twin: Twin) -> dict:
        u = [0.0] * len(self.sigs)
        for i, s in enumerate(self.sigs):
            if not isinstance(s, tuple):
                u[i] = s(t)
        for i, s in enumerate(self.sigs):
            if isinstance(s, tuple):
                u[i] = 2 * s[2] - u[s[1]]
        return {"u_v": u}


def make_driver(sc: Scenario, twin: Twin, params: TestbedParams):
    if sc.kind == "open-loop":
        return OpenLoopDriver(sc, twin)
    from pamtwin.run.closed_loop import ClosedLoopDriver  # the cascade and its baselines
    return ClosedLoopDriver(sc, twin, params)


def scenario_params(sc: Scenario, params: TestbedParams | str | pathlib.Path | None = None) -> TestbedParams:
    if params is None or isinstance(params, (str, pathlib.Path)):
        path = params or (pathlib.Path(sc.base_dir) / sc.params_file if sc.params_file else None)
        return load_params(path, sc.params)
    return with_overrides(params, sc.params) if sc.params else params


def sample_of(twin: Twin, t: float, u: list[float], cmd: dict) -> dict:
    p, s, f = twin._read()   # the cached readout of this state; the lists are not kept
    angle = twin.data.qpos.item(0)
    out = {"t_s": t, "angle_rad": angle, "velocity_rad_s": twin.data.qvel.item(0),
           "angle_ref_rad": cmd.get("angle_ref_rad", angle),
           "p1_pa": p[0], "p2_pa": p[1] if len(p) > 1 else p[0]}
    pref = cmd.get("p_ref_pa")
    out["p1_ref_pa"] = pref[0] if pref else out["p1_pa"]
    out["p2_ref_pa"] = pref[1] if pref else out["p2_pa"]
    out["u1_v"] = u[0]
    out["u2_v"] = u[1] if len(u) > 1 else u[0]
    out["f1_n"] = f[0]
    out["f2_n"] = f[1] if len(f) > 1 else f[0]
    out["payload_kg"] = twin.payload_kg
    out["s1_m"] = s[0]
    out["s2_m"] = s[1] if len(s) > 1 else s[0]
    if "tau_ref_nm" in cmd:
        out["tau_ref_nm"] = cmd["tau_ref_nm"]
    return out


def control_period(driver, twin: Twin, t: float, writer: RunLogWriter | None) -> tuple[dict, dict]:
    """Read the twin, let the driver decide, log: the sample of time ``t`` and the command for ``[t, t + dt)``."""
    cmd = driver(t, twin)
    smp = sample_of(twin, t, cmd["u_v"], cmd)
    if writer is not None:
        writer.write_sample(smp)
    return smp, cmd


def apply_command(twin: Twin, cmd: dict) -> None:
    """Step the twin one control period with the driver's command (valve voltages or pressures)."""
    if "p_cmd_pa" in cmd:
        twin.step(pressures_pa=cmd["p_cmd_pa"])
    else:
        twin.step(cmd["u_v"])


def run_scenario(sc: Scenario, out: str | pathlib.Path | None, params: TestbedParams | str | pathlib.Path | None = None,
                 progress: bool | None = None, on_sample: Callable[[dict], None] | None = None) -> RunResult:
    """Run ``sc`` and log it to ``out`` (MCAP); returns a :class:`RunResult`.

    ``SimulationDiverged`` and interrupts propagate after the log is finalized.
    """
    p = scenario_params(sc, params)
    twin = Twin(p)
    try:
        return _run(sc, twin, p, out, progress, on_sample)
    finally:
        twin.close()


def prepare(sc: Scenario, twin: Twin, p: TestbedParams):
    """Put ``twin`` in the scenario's initial state and payload schedule; return its driver, reset."""
    atm = p.gas.atmospheric_pa
    pres = list(sc.initial.pressures_bar_gauge)
    if len(pres) != twin.n_muscles:
        raise ScenarioError(f"initial.pressures_bar_gauge = {pres}: needs {twin.n_muscles} values, one per muscle")
    payload0 = p.arm.payload_kg if sc.payload.mass_kg is None else sc.payload.mass_kg
    twin.reset(angle_rad=deg_to_rad(sc.initial.angle_deg), velocity_rad_s=deg_to_rad(sc.initial.velocity_deg_s),
               pressures_pa=[bar_gauge_to_pa_abs(x, atm) for x in pres], payload_kg=payload0)
    for c in sc.payload.changes:
        twin.schedule_payload(c.t_s, c.mass_kg)
    driver = make_driver(sc, twin, p)
    driver.reset(twin)
    return driver


def _run(sc, twin: Twin, p: TestbedParams, out, progress, on_sample) -> RunResult:
    atm = p.gas.atmospheric_pa
    driver = prepare(sc, twin, p)
    dt = p.sim.control_dt_s
    n = int(math.floor(sc.duration_s / dt + 1e-9))
    writer = RunLogWriter(out, resolved(sc), p.to_dict()) if out is not None else None
    status, reason, k, t = "complete", "", 0, 0.0
    wall0 = time.perf_counter()
    max_err = 0.0   # running max: memory stays flat however long the run
    bar = Progress(sc.duration_s, f"{sc.name}", enabled=progress if progress is not None else None)
    if n < 3000:
        bar.enabled = False if progress is None else bar.enabled
    try:
        with _signals_raise(), bar:
            for k in range(n):
                t = k * dt
                smp, cmd = control_period(driver, twin, t, writer)
                if on_sample is not None:
                    on_sample(smp)
                e = abs(smp["angle_ref_rad"] - smp["angle_rad"])
                if e > max_err:
                    max_err = e
                apply_command(twin, cmd)
                if k % 250 == 0:
                    bar.update(t)
            k = n
            t = n * dt
    except BaseException as exc:
        status, reason = exit_status(exc)
        raise
    finally:
        if writer is not None:
            writer.close(status=status, reason=reason, t_end_s=k * dt)
    wall = time.perf_counter() - wall0
    summary = {"scenario": sc.name, "samples": n, "duration_s": n * dt, "wall_s": wall,
               "real_time_factor": (n * dt / wall) if wall > 0 else math.inf,
               "final_angle_deg": rad_to_deg(twin.angle_rad),
               "final_pressures_bar_gauge": [pa_abs_to_bar_gauge(x, atm) for x in twin.pressures_pa()]}
    if sc.kind == "closed-loop" and n:
        summary["max_abs_error_deg"] = rad_to_deg(max_err)
        if getattr(driver, "ctrl_steps", 0):
            summary["controller_us_per_step"] = 1e6 * driver.ctrl_time_s / driver.ctrl_steps
    return RunResult(pathlib.Path(out) if out else None, status, n, n * dt, wall, reason, summary)
