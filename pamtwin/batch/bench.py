"""``pamtwin bench``'s batch figures: a batch of closed-loop twins on all cores against bare ``mj_step``.

``efficiency`` = aggregate simulated seconds per wall second of the batch, divided by
(cores x simulated seconds per wall second of bare ``mj_step`` of the same model on one core, no
physics hooks): 1 would be every core doing nothing but bare MuJoCo steps.  Where the batch's wall
time goes is split into the members' controllers (one Python cascade per member), the batch's
physics step (MuJoCo's pool), and the rest of the loop in Python (readouts, commands, samples,
checks); ``physics_efficiency`` is the batch's physics step alone against the same ideal.

Measured on a 2-core machine shared with other work (two busy processes got 1.1 and 1.3 CPU seconds
in 2 s there, so a second thread buys nothing): 256 twins of ``square-4bar``, 0.3 s each, ran at
26-29x real time together against 139-192x for bare ``mj_step`` on one core, an efficiency of 0.08-0.09
(target 0.6).  Per member and control period: the Python cascade 16-18 us (46 %), the batch's step
(2 substeps, native PAM kernel, the position stage) 8-9 us (23 %), the rest of the loop in Python
(readouts, commands, checks) 11-12 us (30 %).  The physics step alone reached 0.34-0.39 of the
ideal: the native kernel's callbacks and the readouts' position stage cost about 1.5x bare stepping.
With a compiled cascade in place of the Python one, the per-member Python would be the readout and
the command (about 11 us against 8 us of physics): the loop's next step is to do those for all
members at once.
"""
from __future__ import annotations

import os
import time

import mujoco


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:     # not on Linux
        return os.cpu_count() or 1


def bare_s_per_sim_s(model: mujoco.MjModel, seconds: float = 2.0, repeats: int = 3) -> float:
    """Wall seconds per simulated second of bare ``mj_step`` of ``model`` on one core, no hooks (best of ``repeats``)."""
    import pamtwin.twin.callbacks as callbacks
    d = mujoco.MjData(model)
    n = max(1, int(round(seconds / model.opt.timestep)))
    best = float("inf")
    with callbacks.hooks_removed():
        for _ in range(repeats):
            mujoco.mj_resetData(model, d)
            d.ctrl[:] = 5.0
            t0 = time.perf_counter()
            mujoco.mj_step(model, d, n)
            best = min(best, time.perf_counter() - t0)
    return best / (n * model.opt.timestep)


def measure_batch(n: int = 256, seconds: float = 0.5, scenario: str = "square-4bar", nthread: int = 0) -> dict:
    """A batch of ``n`` closed-loop twins of ``scenario`` (``seconds`` simulated each) on all cores."""
    from pamtwin.batch import Batch
    from pamtwin.run.scenario import load_scenario

    sc = load_scenario(scenario, duration_s=seconds)
    t0 = time.perf_counter()
    b = Batch([sc] * n, nthread=nthread)
    build = time.perf_counter() - t0
    try:
        bare = bare_s_per_sim_s(b.members[0].model)
        res = b.run()
    finally:
        b.close()
    ncores = cores()
    sim = sum(r.t_end_s for r in res)
    aggregate = sim / b.wall_s                      # simulated seconds per wall second, all members
    ideal = ncores / bare                           # every core stepping bare mj_step
    periods = sum(r.samples for r in res)
    rest = b.wall_s - b.controller_s - b.batch_step_s
    return {
        "members": n, "scenario": scenario, "simulated_s_per_member": seconds, "nthread": b.nthread, "cores": ncores,
        "statuses_complete": sum(r.status == "complete" for r in res),
        "build_s": build, "wall_s": b.wall_s, "aggregate_real_time_factor": aggregate,
        "bare_real_time_factor_one_core": 1.0 / bare, "efficiency": aggregate / ideal,
        "physics_efficiency": (sim / b.batch_step_s) / ideal,
        "controller_us_per_member_period": 1e6 * b.controller_s / periods,
        "batch_step_us_per_member_period": 1e6 * b.batch_step_s / periods,
        "python_loop_us_per_member_period": 1e6 * rest / periods,
        "share_controller": b.controller_s / b.wall_s, "share_batch_step": b.batch_step_s / b.wall_s,
        "share_python_loop": rest / b.wall_s,
    }


def report_batch(r: dict) -> str:
    return "\n".join([
        f"batch (pamtwin.batch): {r['members']} closed-loop twins of {r['scenario']}, {r['simulated_s_per_member']:g} s "
        f"each, {r['nthread']} thread(s) on {r['cores']} core(s); built in {r['build_s']:.1f} s",
        f"  aggregate {r['aggregate_real_time_factor']:.1f}x real time; bare mj_step on one core "
        f"{r['bare_real_time_factor_one_core']:.0f}x: efficiency {r['efficiency']:.3f} (target >= 0.6), "
        f"the batch's physics step alone {r['physics_efficiency']:.2f}",
        f"  per member and control period: controllers {r['controller_us_per_member_period']:.1f} us "
        f"({100 * r['share_controller']:.0f} %), batch step {r['batch_step_us_per_member_period']:.1f} us "
        f"({100 * r['share_batch_step']:.0f} %), the rest of the loop in Python "
        f"{r['python_loop_us_per_member_period']:.1f} us ({100 * r['share_python_loop']:.0f} %)"])
