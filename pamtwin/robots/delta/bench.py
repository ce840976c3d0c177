"""The Delta twin's cost: per physics step against bare MuJoCo stepping of the same model, and the closed loop's
real-time factor (the Delta rows of ``pamtwin bench``)."""
from __future__ import annotations

import os
import tempfile
import time

import mujoco


class _Hold:
    """A driver that holds the valves at ``u``."""

    def __init__(self, u):
        from pamtwin.run.drivers import Command
        self.cmd = Command(list(u))

    def reset(self, twin) -> None:
        pass

    def __call__(self, t, twin):
        return self.cmd


def measure_delta(seconds: float = 2.0) -> dict:
    import pamtwin.twin.callbacks as callbacks
    from pamtwin.robots.delta.run import run_delta_scenario
    from pamtwin.robots.delta.scenario import load_delta_scenario
    from pamtwin.robots.delta.twin import DeltaTwin
    from pamtwin.run.loop import run_loop

    tw = DeltaTwin()
    m, d = tw.model, tw.data
    dt = m.opt.timestep
    n_phys = max(int(round(seconds / dt)), 10)
    n_ctrl = max(int(round(seconds / tw.control_dt_s)), 5)
    sub = tw.core.substeps
    u = [5.3, 4.7, 5.0, 5.0, 4.7, 5.3]

    def loop_mj():
        tw.reset(pressures_pa=[3.5e5] * 6)
        d.ctrl[:] = u
        t0 = time.perf_counter()
        for _ in range(n_phys):
            mujoco.mj_step(m, d)
        return (time.perf_counter() - t0) / n_phys

    def loop_twin():   # open-loop valves through the one loop, no sink: the twin's cost per physics step
        tw.reset(pressures_pa=[3.5e5] * 6)
        t0 = time.perf_counter()
        run_loop(tw, _Hold(u), n_ctrl)
        return (time.perf_counter() - t0) / (n_ctrl * sub)

    best = lambda f: min(f() for _ in range(3))  # noqa: E731
    twin_mj = best(loop_mj)
    twin_step = best(loop_twin)
    callbacks.unregister(m)            # the same model, no Python physics
    bare = best(loop_mj)
    callbacks.register(m, tw.core.physics)
    tw.close()
    sc = load_delta_scenario("delta-pick-place")
    runs = [run_delta_scenario(sc, None, progress=False) for _ in range(2)]
    res = min(runs, key=lambda r: r.wall_s)
    with tempfile.TemporaryDirectory() as tmp:
        logged = run_delta_scenario(sc, os.path.join(tmp, "d.mcap"), progress=False)
    per_phys = res.wall_s / (res.samples * sub)
    return {"delta_bare_mj_step_us": bare * 1e6, "delta_twin_mj_step_us": twin_mj * 1e6,
            "delta_twin_step_us_per_physics_step": twin_step * 1e6,
            "delta_ratio_twin_mj_step_to_bare": twin_mj / bare, "delta_ratio_twin_step_to_bare": twin_step / bare,
            "delta_closed_loop_us_per_physics_step": per_phys * 1e6, "delta_ratio_closed_loop_to_bare": per_phys / bare,
            "delta_closed_loop_real_time_factor": res.summary["real_time_factor"],
            "delta_closed_loop_logged_real_time_factor": logged.summary["real_time_factor"],
            "delta_controller_us_per_step": res.summary["controller_us_per_step"]}


def report_delta(r: dict) -> str:
    return "\n".join([
        "Delta twin (models/delta/scene.xml: 21 dof, 6 muscles, 6 connect equalities):",
        f"  bare mj_step {r['delta_bare_mj_step_us']:.2f} us; with the PAM callbacks "
        f"{r['delta_twin_mj_step_us']:.2f} us ({r['delta_ratio_twin_mj_step_to_bare']:.2f}x); "
        f"open-loop run {r['delta_twin_step_us_per_physics_step']:.2f} us per physics step "
        f"({r['delta_ratio_twin_step_to_bare']:.2f}x bare)",
        f"  closed loop (delta-pick-place, cascade): {r['delta_closed_loop_us_per_physics_step']:.1f} us per physics "
        f"step = {r['delta_ratio_closed_loop_to_bare']:.1f}x bare, {r['delta_closed_loop_real_time_factor']:.2f}x real "
        f"time unlogged, {r['delta_closed_loop_logged_real_time_factor']:.2f}x logged; controller "
        f"{r['delta_controller_us_per_step']:.0f} us per 1 kHz step"])
