"""Benchmark: the twin against bare MuJoCo stepping of the same model, in one run.

Prints, per physics step: bare ``mj_step`` of the compiled testbed model with
no Python physics; ``mj_step`` with the PAM callbacks and every sensor
(pressure sensors are a Python callback too); the twin's
open-loop ``Twin.step``; and full open-loop runs (``run_scenario``): with
no log, logged to MCAP (with its 3D topics), and logged with the live
server up and no client, with ratios to bare stepping, real-time factors and
the ratio of the logged run to the same run unlogged.  Then the
cascade: H-infinity and GPC synthesis times, the controller's cost per 1 kHz
step (measured around the controller's step inside the closed-loop run), and the closed-loop
``square-4bar`` run with its ratio to bare stepping, unlogged and logged.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
import time

import mujoco


def _best(fn, repeats=3):
    return min(fn() for _ in range(repeats))


def measure(seconds: float = 10.0) -> dict:
    import pamtwin.twin.callbacks as callbacks
    from pamtwin.log.live import LiveOptions
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.scenario import load_scenario
    from pamtwin.twin.core import Twin

    tw = Twin()
    dt = tw.model.opt.timestep
    n_phys = int(round(seconds / dt))
    n_ctrl = int(round(seconds / tw.control_dt_s))
    m, d = tw.model, tw.data

    def loop_mj():
        tw.reset(pressures_pa=[3e5, 3e5])
        d.ctrl[:] = 5.2
        t0 = time.perf_counter()
        for _ in range(n_phys):
            mujoco.mj_step(m, d)
        return (time.perf_counter() - t0) / n_phys

    def loop_twin():
        tw.reset(pressures_pa=[3e5, 3e5])
        u = [5.2, 4.8]
        t0 = time.perf_counter()
        for k in range(n_ctrl):
            tw.step(u)
        return (time.perf_counter() - t0) / (n_ctrl * tw.substeps)

    twin_mj = _best(loop_mj)
    twin_step = _best(loop_twin)
    callbacks.unregister(m)          # same model, no Python physics
    bare = _best(loop_mj)
    callbacks.register(m, tw.physics)
    tw.close()

    sc = load_scenario("open-loop-chirp", duration_s=seconds)
    with tempfile.TemporaryDirectory() as tmp:
        def per_step(**kw):
            res = run_scenario(sc, **kw, progress=False)
            return res.wall_s / (res.samples * tw.substeps)
        # interleaved, best of 7 each: the three runs see the same machine load, and the ratio of
        # logged to unlogged (a few us in 15-30) needs more than 3 tries on a shared machine
        unlogged, logged, live = (min(x) for x in zip(*[
            (per_step(out=None), per_step(out=os.path.join(tmp, "b.mcap")),
             per_step(out=os.path.join(tmp, "l.mcap"), live=LiveOptions(port=0, pace=0.0))) for _ in range(7)]))
    return {
        "physics_dt_s": dt, "simulated_s": seconds, "mujoco_version": mujoco.__version__,
        "bare_mj_step_us": bare * 1e6, "twin_mj_step_us": twin_mj * 1e6, "twin_step_us_per_physics_step": twin_step * 1e6,
        "unlogged_run_us_per_physics_step": unlogged * 1e6, "logged_run_us_per_physics_step": logged * 1e6,
        "live_run_us_per_physics_step": live * 1e6, "ratio_logged_to_unlogged": logged / unlogged,
        "ratio_unlogged_run_to_bare": unlogged / bare, "ratio_live_run_to_bare": live / bare,
        "ratio_twin_mj_step_to_bare": twin_mj / bare, "ratio_twin_step_to_bare": twin_step / bare,
        "ratio_logged_run_to_bare": logged / bare,
        "real_time_factor_bare": dt / bare, "real_time_factor_twin": dt / twin_step,
        "real_time_factor_logged_run": dt / logged,
    }


def measure_controller(seconds: float = 8.4) -> dict:
    """Synthesis times, the cascade's cost per 1 kHz step, and the closed-loop square-4bar run."""
    from controllers import LMIRegion, synthesize_hinf
    from controllers.gpc import design_gpc

    import pamtwin.twin.callbacks as callbacks
    from pamtwin.run.closed_loop import ControllerSettings
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.scenario import load_scenario
    from pamtwin.twin.core import Twin

    cs = ControllerSettings()
    t0 = time.perf_counter()
    synthesize_hinf(region=LMIRegion.disk(cs.disk_center, cs.disk_radius), sample_time_s=1e-3)
    t_hinf = time.perf_counter() - t0
    t0 = time.perf_counter()
    design_gpc(horizon=cs.gpc_horizon, lam=cs.gpc_lambda, error_units=cs.gpc_error_units)
    t_gpc = time.perf_counter() - t0
    sc = load_scenario("square-4bar", duration_s=seconds)
    res = min((run_scenario(sc, None, progress=False) for _ in range(2)), key=lambda r: r.wall_s)
    with tempfile.TemporaryDirectory() as tmp:
        logged = min((run_scenario(sc, os.path.join(tmp, "c.mcap"), progress=False) for _ in range(2)),
                     key=lambda r: r.wall_s)
    best = res.summary["controller_us_per_step"] * 1e-6   # measured inside the closed loop itself
    tw = Twin()
    m, d = tw.model, tw.data
    callbacks.unregister(m)
    steps = int(round(seconds / m.opt.timestep))
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    bare = (time.perf_counter() - t0) / steps
    per_phys = res.wall_s / (res.samples * tw.substeps)
    return {"hinf_synthesis_s": t_hinf, "gpc_synthesis_s": t_gpc, "controller_step_us": best * 1e6,
            "closed_loop_real_time_factor": res.summary["real_time_factor"],
            "closed_loop_logged_real_time_factor": logged.summary["real_time_factor"],
            "closed_loop_us_per_physics_step": per_phys * 1e6, "bare_mj_step_us": bare * 1e6,
            "ratio_closed_loop_to_bare": per_phys / bare}


def report_controller(c: dict) -> str:
    return "\n".join([
        "cascade controller (square-4bar, GPC N = 300 with preview):",
        f"  synthesis: H-infinity {c['hinf_synthesis_s']:.2f} s, GPC {c['gpc_synthesis_s']:.2f} s, "
        f"together {c['hinf_synthesis_s'] + c['gpc_synthesis_s']:.2f} s",
        f"  controller cost per 1 kHz step: {c['controller_step_us']:.1f} us",
        f"  closed loop: {c['closed_loop_real_time_factor']:.1f}x real time, "
        f"{c['closed_loop_us_per_physics_step']:.2f} us per physics step = "
        f"{c['ratio_closed_loop_to_bare']:.2f}x bare mj_step ({c['bare_mj_step_us']:.2f} us), no log; "
        f"logged to MCAP {c['closed_loop_logged_real_time_factor']:.1f}x real time (target >= 40x)"])


def report(r: dict) -> str:
    lines = [f"pamtwin bench: {r['simulated_s']:.1f} s simulated at a {r['physics_dt_s'] * 1e3:.2f} ms physics step "
             f"(MuJoCo {r['mujoco_version']}, one core)",
             f"  {'':34s} {'us/step':>9s} {'x bare':>8s} {'x real time':>12s}",
             f"  {'bare mj_step (no Python physics)':34s} {r['bare_mj_step_us']:9.2f} {1.0:8.2f} {r['real_time_factor_bare']:12.1f}",
             f"  {'mj_step, PAM callbacks + sensors':34s} {r['twin_mj_step_us']:9.2f} {r['ratio_twin_mj_step_to_bare']:8.2f} "
             f"{r['physics_dt_s'] / r['twin_mj_step_us'] * 1e6:12.1f}",
             f"  {'Twin.step open loop':34s} {r['twin_step_us_per_physics_step']:9.2f} {r['ratio_twin_step_to_bare']:8.2f} "
             f"{r['real_time_factor_twin']:12.1f}",
             f"  {'open-loop run, no log':34s} {r['unlogged_run_us_per_physics_step']:9.2f} "
             f"{r['ratio_unlogged_run_to_bare']:8.2f} {r['physics_dt_s'] / r['unlogged_run_us_per_physics_step'] * 1e6:12.1f}",
             f"  {'open-loop run logged to MCAP':34s} {r['logged_run_us_per_physics_step']:9.2f} "
             f"{r['ratio_logged_run_to_bare']:8.2f} {r['real_time_factor_logged_run']:12.1f}",
             f"  {'logged + live server (no client)':34s} {r['live_run_us_per_physics_step']:9.2f} "
             f"{r['ratio_live_run_to_bare']:8.2f} {r['physics_dt_s'] / r['live_run_us_per_physics_step'] * 1e6:12.1f}",
             f"  logged run / the same run unlogged: {r['ratio_logged_to_unlogged']:.2f}x (target <= 1.3x)"]
    return "\n".join(lines)


#: Simulated seconds a bench measurement may ask for: at least ten control periods, at most an hour
#: (minutes of wall time).
SECONDS_RANGE = (0.01, 3600.0)


def main(args) -> int:
    seconds = getattr(args, "seconds", 10.0)
    lo, hi = SECONDS_RANGE
    if not (math.isfinite(seconds) and lo <= seconds <= hi):
        from pamtwin.errors import ScenarioError
        raise ScenarioError(f"--seconds = {seconds!r}: must be simulated seconds in [{lo:g}, {hi:g}]")
    from pamtwin.delta.bench import measure_delta, report_delta
    r = measure(seconds)
    c = measure_controller()
    dl = measure_delta(min(seconds, 2.0))
    if getattr(args, "json", False):
        print(json.dumps({"twin": r, "controller": c, "delta": dl}, indent=2))
    else:
        print(report(r))
        print(report_controller(c))
        print(report_delta(dl))
    return 0
