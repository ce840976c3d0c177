"""Replay a recording on the twin: the same inputs, the twin's response, on the recording's time base.

Modes
    ``open``: the twin starts from the recording's first sample (angle,
    velocity, both pressures, payload) and is driven by the recorded valve
    voltages (held over each sample period, as the contract says).
    ``pressure``: the valves are bypassed; the muscles follow the recorded
    pressures (``Twin.step(pressures_pa=...)``, linearly interpolated) and a
    recorded external torque ``tau_ext_nm``, if any, is applied with
    ``Twin.set_external_torque``.  For recordings without a valve channel.
    ``closed``: the twin runs the controller of the recording's scenario
    metadata (when it is a closed-loop scenario; else the default cascade)
    on the recorded reference ``angle_ref_rad``.
    The fields each mode needs are :data:`NEEDS` (a recording of time and
    angle only fits none: it can be compared, not replayed).
Time base
    The twin steps at its own control period (``sim.control_dt_s``) from the
    recording's first time to its last; its samples are interpolated onto the
    recording's times (linearly for states, previous sample for commands),
    so the output has exactly the recording's times.
Parameters
    The base file (default ``models/testbed/params/bench.yaml``), then the parameter
    overrides of the recording's scenario metadata (``params``: the physical
    setup it ran, e.g. a payload), then the caller's overrides.
Initial state
    A twin recording starts from its first sample exactly.  A hardware one
    (``source = hardware``) starts from the intercepts of quadratics fitted
    to angle, velocity and pressures over its first 20 ms, so that sensor
    noise in one sample does not bias a replay (or a fit).  Where the
    recording has no velocity, it is the slope at 0 of the quadratic
    through the angle.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Any, Mapping

import numpy as np

from pamtwin.analysis.modes import COMPLETE_FIELDS, MODES, NEEDS, WORDS
from pamtwin.errors import LogError, PamtwinError, ReplayError, SimulationDiverged
from pamtwin.log import RunLog, finite_signal, read_log, resample_signals, write_log
from pamtwin.run.drivers import ClosedLoopDriver, Driver, ExternalTorque, RecordedInputs
from pamtwin.run.loop import ArrayCollector, run_loop
from pamtwin.run.scenario import scenario_from_dict
from pamtwin.twin.core import Twin

#: (The modes, the fields each needs and their one-line help live in :mod:`pamtwin.analysis.modes`.)
def missing_fields(sig, mode: str) -> list[str]:
    """The fields ``mode`` needs that the recording ``sig`` (a mapping of arrays) lacks."""
    return [f for f in NEEDS[mode] if finite_signal(sig, f, complete=f in COMPLETE_FIELDS) is None]


def mode_check(sig, mode: str, name: str, modes=MODES, error=None) -> None:
    """Raise one line naming what ``mode`` needs, what the recording lacks and the modes it does allow."""
    missing = missing_fields(sig, mode)
    if not missing:
        return
    fits = [m for m in modes if m != mode and not missing_fields(sig, m)]
    hint = (f"it has what --mode {' or '.join(fits)} needs" if fits else
            f"no {'/'.join(modes)} mode fits it (import those columns with --map, or compare it with pamtwin compare)")
    every = " in every sample" if any(f in COMPLETE_FIELDS for f in missing) else ""
    words = " and ".join(dict.fromkeys(WORDS[f] for f in missing))
    raise (error or ReplayError)(f"{name}: --mode {mode} needs {', '.join(NEEDS[mode])}; the recording lacks "
                                 f"{', '.join(missing)} ({words}){every}: {hint}")
#: replays of more simulated seconds than this show a progress bar on a terminal
LONG_REPLAY_S = 3.0
#: a hardware recording's initial state is the intercept of a quadratic through its first 20 ms (noise)
INITIAL_WINDOW_S = 0.02
_HOLD = ("u1_v", "u2_v", "angle_ref_rad", "p1_ref_pa", "p2_ref_pa", "tau_ref_nm", "payload_kg", "tau_ext_nm")


@dataclasses.dataclass
class ReplayInputs:
    """What a replay needs from a recording, precomputed once (fits replay many times)."""
    mode: str
    t_rec: np.ndarray
    t0: float
    n_steps: int
    dt: float
    angle0: float
    velocity0: float
    pressures0: list[float] | None
    payload_kg: float | None
    u: np.ndarray | None          # (n_steps, 2) held valve commands
    p: np.ndarray | None          # (n_steps, 2) prescribed pressures
    tau: np.ndarray | None        # (n_steps,) external torque
    ref: np.ndarray | None        # (n_steps,) reference
    scenario: dict | None
    name: str


def prepare(log: RunLog | dict, mode: str, control_dt_s: float = 1e-3, name: str = "recording",
            smooth_initial: bool | None = None) -> ReplayInputs:
    """Check the recording has what ``mode`` needs and put its inputs on the twin's grid."""
    if mode not in MODES:
        raise ReplayError(f"--mode {mode!r}: must be one of {', '.join(MODES)}")
    sig = log.signals if hasattr(log, "signals") else log
    scenario = log.json_meta("scenario") if hasattr(log, "json_meta") else None
    if hasattr(log, "path"):
        name = pathlib.Path(log.path).name
    t = np.asarray(sig["t_s"], float)
    if len(t) < 2:
        raise ReplayError(f"{name}: needs at least 2 samples to replay")
    if not np.isfinite(t).all():
        raise ReplayError(f"{name}: t_s holds a non-finite time at sample {int(np.argmin(np.isfinite(t)))}")
    back = np.nonzero(np.diff(t) <= 0)[0]
    if back.size:
        k = int(back[0]) + 1
        raise ReplayError(f"{name}: t_s must increase strictly; sample {k} (t = {t[k]:.9g} s) is not after sample "
                          f"{k - 1} (t = {t[k - 1]:.9g} s)")
    t0 = float(t[0])
    tr = t - t0
    dt = control_dt_s
    n = int(math.floor(tr[-1] / dt + 1e-9)) + 1
    grid = np.arange(n) * dt
    hold_idx = np.clip(np.searchsorted(tr, grid + 1e-9 * dt, side="right") - 1, 0, len(tr) - 1)
    mode_check(sig, mode, name)
    ang = finite_signal(sig, "angle_rad")
    if smooth_initial is None:
        smooth_initial = getattr(log, "source", "") == "hardware"
    k_init = int(np.searchsorted(tr, INITIAL_WINDOW_S, side="right"))
    smooth = smooth_initial and k_init >= 5

    def first(x):
        ok = np.isfinite(x[:k_init]) if smooth else None
        if smooth and ok.sum() >= 5:
            return float(np.polyfit(tr[:k_init][ok], x[:k_init][ok], 2)[-1])
        return float(x[np.isfinite(x)][0])
    angle0 = first(ang) if ang is not None else 0.0
    vel = finite_signal(sig, "velocity_rad_s")
    if vel is not None:
        v0 = first(vel)
    elif ang is not None:
        k = max(3, k_init)
        ok = np.isfinite(ang[:k])
        v0 = float(np.polyfit(tr[:k][ok], ang[:k][ok], 2)[-2]) if ok.sum() >= 3 else 0.0
    else:
        v0 = 0.0
    p1, p2 = finite_signal(sig, "p1_pa"), finite_signal(sig, "p2_pa")
    pres0 = None
    if p1 is not None and p2 is not None:
        pres0 = [first(p1), first(p2)]
    pay = finite_signal(sig, "payload_kg")
    payload = float(pay[np.isfinite(pay)][0]) if pay is not None else None
    u = p = tau = ref = None
    if mode == "open":
        u1, u2 = finite_signal(sig, "u1_v", complete=True), finite_signal(sig, "u2_v", complete=True)
        u = np.column_stack([u1[hold_idx], u2[hold_idx]])
    elif mode == "pressure":
        p = np.column_stack([_interp_finite(grid, tr, p1), _interp_finite(grid, tr, p2)])
        if np.any(p <= 0):
            raise ReplayError(f"{name}: recorded pressures must be absolute (> 0 Pa); min {p.min():.4g} Pa "
                              f"(was a gauge column imported without a gauge unit?)")
    else:
        ref = finite_signal(sig, "angle_ref_rad", complete=True)[hold_idx]
    te = finite_signal(sig, "tau_ext_nm")
    if te is not None:
        tau = _interp_finite(grid, tr, te)
    return ReplayInputs(mode, tr, t0, n, dt, angle0, v0, pres0, payload, u, p, tau, ref,
                        scenario if isinstance(scenario, dict) else None, name)


def _interp_finite(grid, t, x):
    ok = np.isfinite(x)
    return np.interp(grid, t[ok], x[ok])


#: The fields a replay keeps of each sample (plus ``tau_ext_nm`` where the recording has it).
SIGNALS = ("angle_rad", "velocity_rad_s", "p1_pa", "p2_pa", "u1_v", "u2_v", "f1_n", "f2_n", "s1_m", "s2_m",
           "angle_ref_rad", "p1_ref_pa", "p2_ref_pa", "payload_kg")


def simulate(inp: ReplayInputs, params, progress=None, rows: ArrayCollector | None = None) -> dict[str, np.ndarray]:
    """Run the twin on ``inp``; returns arrays on the twin's grid (``t_s`` from 0).

    ``progress``: a :class:`pamtwin.progress.Progress` over simulated seconds, or None.  ``rows``: the
    collector of the samples (:func:`collector`), so that a caller holds those made before a divergence.
    """
    from pamtwin.run.session import twin_session
    rows = rows if rows is not None else collector(inp)
    with twin_session(params, lambda tw: (prepare_replay(inp, tw, params), inp.n_steps)) as s:
        run_loop(s.twin, s.driver, s.n_steps, [rows], progress)
    return collected(rows, inp)


def collector(inp: ReplayInputs) -> ArrayCollector:
    """The collector of a replay's samples: :data:`SIGNALS` (and ``tau_ext_nm`` where recorded)."""
    return ArrayCollector(SIGNALS + (("tau_ext_nm",) if inp.tau is not None else ()))


def collected(rows: ArrayCollector, inp: ReplayInputs) -> dict[str, np.ndarray]:
    """The samples collected so far as arrays on the twin's grid (``t_s`` from 0)."""
    res = rows.arrays()
    res["t_s"] = np.arange(len(rows.rows)) * inp.dt
    return res


def prepare_replay(inp: ReplayInputs, tw: Twin, params) -> Driver:
    """Put ``tw`` in the recording's initial state; return the replay's driver."""
    if abs(tw.control_dt_s - inp.dt) > 1e-12:
        raise ReplayError(f"sim.control_dt_s = {tw.control_dt_s}: the replay inputs were prepared for {inp.dt} s")
    atm = params.gas.atmospheric_pa
    p0 = inp.pressures0 if inp.pressures0 is not None else (
        [float(inp.p[0, 0]), float(inp.p[0, 1])] if inp.p is not None else [atm, atm])
    tw.reset(angle_rad=inp.angle0, velocity_rad_s=inp.velocity0, pressures_pa=p0,
             payload_kg=inp.payload_kg if inp.payload_kg is not None else None)
    return replay_driver(inp, tw, params)


def replay_driver(inp: ReplayInputs, tw: Twin, params) -> Driver:
    """The driver of ``inp.mode``: recorded valve voltages, recorded pressures, or the recorded controller;
    with the recorded external torque, if any."""
    if inp.mode == "closed":
        driver: Driver = _closed_driver(inp, tw, params)
    elif inp.u is not None:
        driver = RecordedInputs(u_v=inp.u)
    else:
        driver = RecordedInputs(p_pa=inp.p)
    return ExternalTorque(driver, inp.tau) if inp.tau is not None else driver


def _closed_driver(inp: ReplayInputs, tw: Twin, params) -> ClosedLoopDriver:
    duration = max(inp.n_steps * inp.dt, inp.dt)
    sc_raw = None
    if inp.scenario and inp.scenario.get("kind") == "closed-loop":
        sc_raw = {k: v for k, v in inp.scenario.items() if k not in ("import",)}
        sc_raw["duration_s"] = duration
        sc_raw["params"] = {}
        sc_raw.pop("params_file", None)
        sc_raw["reference"] = {"type": "constant", "value": 0.0}   # validation only: the recorded one is used
    if sc_raw is None:
        sc_raw = {"name": "replay", "kind": "closed-loop", "duration_s": duration,
                  "reference": {"type": "constant", "value": 0.0}, "controller": {}}
    try:
        sc = scenario_from_dict(sc_raw)
    except PamtwinError as exc:
        raise ReplayError(f"{inp.name}: the scenario in the recording's metadata is not usable: {exc}") from None
    return ClosedLoopDriver(sc, tw, params, reference_rad=inp.ref)


def on_recording_times(sim: dict, t_rec: np.ndarray) -> dict[str, np.ndarray]:
    """Twin arrays (grid from 0) onto the recording's times (from 0): linear, or hold for commands."""
    return resample_signals(sim, t_rec, _HOLD)


def scenario_overrides(log) -> dict:
    """The parameter overrides of the recording's scenario (the physical setup it ran), if any."""
    sc = log.json_meta("scenario") if hasattr(log, "json_meta") else None
    ov = sc.get("params") if isinstance(sc, dict) else None
    return dict(ov) if isinstance(ov, dict) else {}


def replay_params(log, params=None, overrides: Mapping[str, Any] | None = None):
    """Base parameters (file or TestbedParams, default models/testbed/params/bench.yaml), then the recording's
    scenario overrides, then ``overrides``."""
    from pamtwin.params import TestbedParams, load_params, with_overrides
    ov = {**scenario_overrides(log), **(overrides or {})}
    if isinstance(params, TestbedParams):
        return with_overrides(params, ov) if ov else params
    return load_params(params, ov)


def replay(log: RunLog | str | pathlib.Path, mode: str, out=None, params=None,
           overrides: Mapping[str, Any] | None = None, progress: bool | None = None) -> dict:
    """Replay ``log`` on the twin in ``mode``; writes a twin run log to ``out`` (if given).

    A robot's log (its metadata names a robot other than the testbed) is replayed on that robot's twin
    by :func:`pamtwin.robot.replay.replay_robot` (``params``: that robot's parameter file).

    Returns ``{"signals": arrays on the recording's times (absolute, as the recording's t_s),
    "wall_s", "samples", "mode"}``.  ``progress``: a bar on stderr (None: on a terminal, for
    replays longer than a few seconds of simulated time).
    """
    import time

    from pamtwin.progress import Progress

    if not hasattr(log, "signals"):
        log = read_log(log)
    from pamtwin.robot.replay import is_robot_log, replay_robot
    if is_robot_log(log):      # the Delta's, a joint-space robot's: on that robot's twin, written as a robot log
        return replay_robot(log, mode, out, params, overrides, progress)
    p = replay_params(log, params, overrides)
    inp = prepare(log, mode, p.sim.control_dt_s)
    w0 = time.perf_counter()
    duration = inp.n_steps * inp.dt
    sc = {"name": f"replay:{inp.name}", "kind": "replay", "mode": mode, "recording": str(log.path),
          "recording_source": log.source}
    rows = collector(inp)
    try:
        with Progress(duration, f"replay {mode}", enabled=progress if progress is not None
                      else (None if duration > LONG_REPLAY_S else False)) as bar:
            sim = simulate(inp, p, bar, rows)
    except SimulationDiverged as exc:
        # as `pamtwin run` does: the log of what was simulated, finalized with status diverged, then the error
        if out is not None and rows.rows:
            part = collected(rows, inp)
            t_rec = inp.t_rec[inp.t_rec <= part["t_s"][-1] + 1e-9]
            if len(t_rec):
                sig = on_recording_times(part, t_rec)
                sig["t_s"] = sig["t_s"] + inp.t0
                write_log(out, sig, sc, p.to_dict(), source="twin", status="diverged", reason=str(exc))
        raise
    wall = time.perf_counter() - w0
    sig = on_recording_times(sim, inp.t_rec)
    sig["t_s"] = sig["t_s"] + inp.t0
    if out is not None:
        write_log(out, sig, sc, p.to_dict(), source="twin")
    return {"signals": sig, "wall_s": wall, "samples": len(inp.t_rec), "mode": mode,
            "simulated_s": inp.n_steps * inp.dt}


__all__ = ["replay", "prepare", "simulate", "on_recording_times", "MODES", "ReplayError", "LogError"]
