"""``pamtwin bench``'s batch figures: a batch of closed-loop twins on all cores against bare ``mj_step``.

``efficiency`` = aggregate simulated seconds per wall second of the batch, divided by
(cores x simulated seconds per wall second of bare ``mj_step`` of the same model on one core, no
physics hooks): 1 would be every core doing nothing but bare MuJoCo steps.  Where the batch's wall
time goes is split into the members' controllers (here the C period of :mod:`pamtwin.batch.cascade`
for all members: their readouts, sensor noise, compiled cascades and commands), the batch's physics
step (MuJoCo's pool), and the rest of the loop in Python (the checks, the payload changes);
``physics_efficiency`` is the batch's physics step alone against the same ideal.

Measured on a 2-core machine shared with other work (two busy processes got 1.1 and 1.3 CPU seconds
in 2 s there, and one thread of the batch ran as fast as two; figures vary by up to 2x with the
load): 256 twins of ``square-4bar``, 0.3 s each.  With one Python driver per member (readout, driver
and command in Python, the cascade's C step called per member through ctypes) they ran at 17-33x
real time together against 141-188x for bare ``mj_step`` on one core, an efficiency of 0.05-0.10;
per member and control period the controllers took 7-15 us (24-27 %), the batch's step 7-14 us
(19-29 %), the rest of the loop in Python 14-30 us (46-54 %).  With the members in C (one call a
period) they ran at 70-135x real time against 138-184x, an efficiency of 0.20-0.41 (target 0.6;
0.41 in the quietest pair, against 0.10 before): per member and period the C period 0.3-0.9 us
(3-7 %), the batch's step 6.8-12.6 us (86-93 %), the rest of the loop in Python 0.3-0.9 us
(4-7 %).  The physics step alone reached 0.22-0.45 of the ideal, so it bounds the efficiency now;
on one thread the batch ran at 0.83 of bare ``mj_step`` on one core (137x against 164x), so the
shortfall is mostly the second core this machine does not give: the native kernel's callbacks
(the muscle laws at every evaluation) cost about 1.2x bare stepping, and the position stage after
the step, which the members' sensors no longer need (sensor lag, elastic attachment), is left out
(about a fifth of the step).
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
