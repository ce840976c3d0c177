"""A robot's cost in ``pamtwin bench``: its twin per physics step against bare MuJoCo stepping of the same model,
and its closed loop (a bundled scenario, unlogged and logged) per physics step and in real time.

Any robot of the package but the testbed (whose figures are the bench's main rows): the scenario is loaded
and run by the robot's own stage (:func:`pamtwin.robot.run.load_robot_scenario`,
:func:`~pamtwin.robot.run.run_robot_scenario`), its twin built by :func:`pamtwin.run.session.session`.  The
keys carry the robot's name (``delta_controller_us_per_step``) so that two robots' figures sit side by side.
"""
from __future__ import annotations

import os
import tempfile
import time

import mujoco

__all__ = ["measure_robot", "report_robot"]


class _Hold:
    """A driver that holds the valves at ``u``."""

    def __init__(self, u):
        from pamtwin.run.drivers import Command
        self.cmd = Command(list(u))

    def reset(self, twin) -> None:
        pass

    def __call__(self, t, twin):
        return self.cmd


def measure_robot(scenario: str, seconds: float = 2.0) -> dict:
    """The figures of the robot of bundled ``scenario`` (keys prefixed by the robot's name)."""
    import pamtwin.twin.callbacks as callbacks
    from pamtwin.robot.run import load_robot_scenario, run_robot_scenario
    from pamtwin.run.loop import run_loop
    from pamtwin.run.session import session

    sc = load_robot_scenario(scenario)
    name = sc.robot
    with session(sc) as s:
        tw = s.twin
        m, d = tw.model, tw.data
        state = tw.core.get_state()
        dt = m.opt.timestep
        n_phys = max(int(round(seconds / dt)), 10)
        n_ctrl = max(int(round(seconds / tw.control_dt_s)), 5)
        sub = tw.core.substeps
        u = [5.3 if k % 2 == 0 else 4.7 for k in range(tw.n_muscles)]     # a slow push on every pair

        def loop_mj():
            tw.core.set_state(state)
            d.ctrl[:] = u
            t0 = time.perf_counter()
            for _ in range(n_phys):
                mujoco.mj_step(m, d)
            return (time.perf_counter() - t0) / n_phys

        def loop_twin():   # open-loop valves through the one loop, no sink: the twin's cost per physics step
            tw.core.set_state(state)
            t0 = time.perf_counter()
            run_loop(tw, _Hold(u), n_ctrl)
            return (time.perf_counter() - t0) / (n_ctrl * sub)

        best = lambda f: min(f() for _ in range(3))  # noqa: E731
        twin_mj = best(loop_mj)
        twin_step = best(loop_twin)
        callbacks.unregister(m)            # the same model, no Python physics
        bare = best(loop_mj)
        callbacks.register(m, tw.core.physics)
    runs = [run_robot_scenario(sc, None, progress=False) for _ in range(2)]
    res = min(runs, key=lambda r: r.wall_s)
    with tempfile.TemporaryDirectory() as tmp:
        logged = run_robot_scenario(sc, os.path.join(tmp, "r.mcap"), progress=False)
    per_phys = res.wall_s / (res.samples * sub)
    per_logged = logged.wall_s / (logged.samples * sub)
    f = {"bare_mj_step_us": bare * 1e6, "twin_mj_step_us": twin_mj * 1e6,
         "twin_step_us_per_physics_step": twin_step * 1e6,
         "ratio_twin_mj_step_to_bare": twin_mj / bare, "ratio_twin_step_to_bare": twin_step / bare,
         "closed_loop_us_per_physics_step": per_phys * 1e6, "ratio_closed_loop_to_bare": per_phys / bare,
         "closed_loop_logged_us_per_physics_step": per_logged * 1e6,
         "ratio_closed_loop_logged_to_bare": per_logged / bare,
         "closed_loop_real_time_factor": res.summary["real_time_factor"],
         "closed_loop_logged_real_time_factor": logged.summary["real_time_factor"],
         "controller_us_per_step": res.summary.get("controller_us_per_step", float("nan"))}
    return {"robot": name, "scenario": scenario, "dof": int(m.nv), "muscles": int(tw.n_muscles),
            **{f"{name}_{k}": v for k, v in f.items()}}


def report_robot(r: dict) -> str:
    n = r["robot"]
    g = lambda k: r[f"{n}_{k}"]  # noqa: E731
    return "\n".join([
        f"{n} twin ({r['dof']} dof, {r['muscles']} muscles):",
        f"  bare mj_step {g('bare_mj_step_us'):.2f} us; with the PAM callbacks {g('twin_mj_step_us'):.2f} us "
        f"({g('ratio_twin_mj_step_to_bare'):.2f}x); open-loop run {g('twin_step_us_per_physics_step'):.2f} us per "
        f"physics step ({g('ratio_twin_step_to_bare'):.2f}x bare)",
        f"  closed loop ({r['scenario']}): {g('closed_loop_us_per_physics_step'):.1f} us per physics step = "
        f"{g('ratio_closed_loop_to_bare'):.1f}x bare, {g('closed_loop_real_time_factor'):.2f}x real time unlogged; "
        f"logged {g('ratio_closed_loop_logged_to_bare'):.1f}x bare, {g('closed_loop_logged_real_time_factor'):.2f}x "
        f"real time; controller {g('controller_us_per_step'):.0f} us per control period"])
