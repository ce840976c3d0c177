"""Benchmark: the twin against bare MuJoCo stepping of the same model, in one run.

Prints, per physics step: bare ``mj_step`` of the compiled testbed model with
no Python physics; ``mj_step`` with the PAM callbacks and every sensor
(pressure sensors are a Python callback too); the twin's
open-loop ``Twin.step``; and full open-loop runs (``run_scenario``): with
no log, logged to MCAP (with its 3D topics), and logged with the live
server up and no client, with ratios to bare stepping, real-time factors and
the ratio of the logged run to the same run unlogged; and ``Twin.step`` of
the ideal profile on the Python and on the native kernel
(``sim.kernel``), each against bare stepping of its own model.  Then the
cascade: H-infinity and GPC synthesis times, the controller's cost per 1 kHz
step (measured around the controller's step inside the closed-loop run), and the closed-loop
``square-4bar`` run with its ratio to bare stepping, unlogged and logged, and the logged run on the
native kernel with the native cascade (``controller.runtime: native``), with the Python cascade and all in
Python, each against bare stepping of its own model.
Then the two parameter profiles (``ideal``, ``bench``) side by side, per
simulated second, with ``Twin.step`` on the native kernel too.  Last, the Gymnasium environment (``pamtwin.envs``): its
steps per second, alone and in a ``gymnasium.vector.AsyncVectorEnv`` of 2
workers, as a ratio to ``Twin.step`` alone, and the native vector environment (``PamArmVectorEnv``, 64
environments in one batch) against one environment (``env.ratio_native_vector_env_to_env``).  And the batch (:mod:`pamtwin.batch.bench`): 256
closed-loop twins on all cores against bare ``mj_step`` on one core (``batch.efficiency``).
"""
from __future__ import annotations

import json
import math
import os
import tempfile
import time

import mujoco

from pamtwin.extras import check

check("gymnasium", "gym", "bench")   # its environment measurement: the 'gym' extra, asked before any measurement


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
    kernels = measure_kernels(seconds)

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
        **kernels,
    }


def _native_or_none():
    """Whether the native kernel builds here: ``None``, or why not."""
    from pamtwin.twin import native
    return None if native.available() else native.why()


def measure_kernels(seconds: float) -> dict:
    """``Twin.step`` of the ideal profile on the Python and on the native kernel, each against bare
    ``mj_step`` of its own model (no physics hooks) in the same run, taking turns, best of 5 each."""
    import pamtwin.twin.callbacks as callbacks
    from pamtwin.params import PROFILES
    from pamtwin.twin.core import Twin

    why = _native_or_none()
    if why is not None:
        return {"native_kernel": False, "native_kernel_unavailable": why, "ratio_native_twin_step_to_bare": None}
    twins = {k: Twin(PROFILES["ideal"], overrides={"sim.kernel": k}) for k in ("python", "native")}
    tw0 = twins["python"]
    n_ctrl = int(round(seconds / tw0.control_dt_s))
    n_phys = n_ctrl * tw0.substeps

    def loop_twin(tw):
        tw.reset(pressures_pa=[3e5, 3e5])
        u = [5.2, 4.8]
        t0 = time.perf_counter()
        for _ in range(n_ctrl):
            tw.step(u)
        return (time.perf_counter() - t0) / n_phys

    def loop_bare(tw):
        m, d = tw.model, tw.data
        tw.reset(pressures_pa=[3e5, 3e5])
        d.ctrl[:] = 5.2
        with callbacks.hooks_removed():  # the same model, no hooks at all (the other twin's neither)
            t0 = time.perf_counter()
            for _ in range(n_phys):
                mujoco.mj_step(m, d)
            return (time.perf_counter() - t0) / n_phys
    rows = [[f(tw) for tw in twins.values() for f in (loop_twin, loop_bare)] for _ in range(5)]
    py_step, py_bare, nat_step, nat_bare = (min(x) for x in zip(*rows))
    for tw in twins.values():
        tw.close()
    return {"native_kernel": True, "ideal_bare_mj_step_us": py_bare * 1e6,
            "ideal_twin_step_us_per_physics_step": py_step * 1e6, "ratio_ideal_twin_step_to_bare": py_step / py_bare,
            "native_bare_mj_step_us": nat_bare * 1e6, "native_twin_step_us_per_physics_step": nat_step * 1e6,
            "ratio_native_twin_step_to_bare": nat_step / nat_bare}


def measure_controller(seconds: float = 8.4) -> dict:
    """Synthesis times, the Python cascade's cost per 1 kHz step, the closed-loop square-4bar run with it, and
    the logged closed loops of :func:`measure_native_closed_loop`."""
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
    # the Python cascade, as these keys always measured it (the native one: measure_native_closed_loop)
    sc = load_scenario("square-4bar", ["controller.runtime=python"], duration_s=seconds)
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
    tw.close()
    return {"hinf_synthesis_s": t_hinf, "gpc_synthesis_s": t_gpc, "controller_step_us": best * 1e6,
            "closed_loop_real_time_factor": res.summary["real_time_factor"],
            "closed_loop_logged_real_time_factor": logged.summary["real_time_factor"],
            "closed_loop_us_per_physics_step": per_phys * 1e6, "bare_mj_step_us": bare * 1e6,
            "ratio_closed_loop_to_bare": per_phys / bare, **measure_native_closed_loop(seconds)}


#: The closed loops of :func:`measure_native_closed_loop`: (name, --set strings of square-4bar).
CLOSED_LOOP_PATHS = (("native", ("params.sim.kernel=native", "controller.runtime=native")),
                     ("python_cascade", ("params.sim.kernel=native", "controller.runtime=python")),
                     ("python", ("params.sim.kernel=python", "controller.runtime=python")))


def measure_native_closed_loop(seconds: float = 8.4) -> dict:
    """Per simulated second, the logged closed loop of ``square-4bar`` on the native kernel with the native
    cascade (``controller.runtime: native``), with the Python cascade, and all in Python (the Python
    kernel too), each against bare ``mj_step`` of its own twin's model (no hooks), taking turns, best of 3."""
    import pamtwin.twin.callbacks as callbacks
    from pamtwin.run import native_cascade
    from pamtwin.run.loop import run_scenario, scenario_params
    from pamtwin.run.scenario import load_scenario
    from pamtwin.twin.core import Twin

    why = _native_or_none()
    if why is not None:
        return {"native_cascade": False, "native_cascade_unavailable": f"native kernel: {why}",
                "ratio_native_closed_loop_logged_to_bare": None}
    scs = {name: load_scenario("square-4bar", list(sets), duration_s=seconds) for name, sets in CLOSED_LOOP_PATHS}
    twins = {name: Twin(scenario_params(sc)) for name, sc in scs.items()}

    def bare(tw):
        m, d = tw.model, tw.data
        mujoco.mj_resetData(m, d)
        d.ctrl[:] = 5.0
        n = int(round(seconds / m.opt.timestep))
        with callbacks.hooks_removed():      # the same model, no hooks at all (the other twins' neither)
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, n)
            return (time.perf_counter() - t0) / (n * m.opt.timestep)

    with tempfile.TemporaryDirectory() as tmp:
        def logged(sc):
            res = run_scenario(sc, os.path.join(tmp, "n.mcap"), progress=False)
            return res.wall_s / res.t_end_s, res.summary.get("controller_us_per_step", math.nan)
        rows = []
        for _ in range(3):
            row = {}
            for name, sc in scs.items():
                row[name] = (*logged(sc), bare(twins[name]))
                if name == "native" and native_cascade.why() is not None:
                    for tw in twins.values():
                        tw.close()
                    return {"native_cascade": False, "native_cascade_unavailable": native_cascade.why(),
                            "ratio_native_closed_loop_logged_to_bare": None}
            rows.append(row)
    for tw in twins.values():
        tw.close()
    out: dict = {"native_cascade": True}
    for name, _ in CLOSED_LOOP_PATHS:
        run_s = min(r[name][0] for r in rows)
        bare_s = min(r[name][2] for r in rows)
        out[f"{name}_closed_loop_logged_s_per_sim_s"] = run_s
        out[f"{name}_bare_s_per_sim_s"] = bare_s
        out[f"{name}_controller_step_us"] = min(r[name][1] for r in rows)
        out[f"ratio_{name}_closed_loop_logged_to_bare"] = run_s / bare_s
    return out


def measure_profiles(seconds: float = 10.0) -> dict:
    """Per simulated second and per physics step: bare MuJoCo, ``Twin.step`` and the closed loop, per profile.

    The profiles differ in their physics step (the bench's is chosen by
    measurement, docs/experiments.md), so the fair figure between them is the
    cost per simulated second; each profile's ratio to bare stepping is taken
    against bare stepping of its own model at its own step.
    """
    import pamtwin.twin.callbacks as callbacks
    from pamtwin.params import PROFILES
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.scenario import load_scenario
    from pamtwin.twin.core import Twin

    out = {}
    twins = {name: Twin(path) for name, path in PROFILES.items()}
    native = _native_or_none() is None
    ntwins = {name: Twin(path, overrides={"sim.kernel": "native"}) for name, path in PROFILES.items()} if native else {}

    def loop_twin(tw):
        n_ctrl = int(round(seconds / tw.control_dt_s))
        tw.reset(pressures_pa=[3e5, 3e5])
        t0 = time.perf_counter()
        for k in range(n_ctrl):
            tw.step([5.2, 4.8] if (k // 250) % 2 else [4.8, 5.2])
        return (time.perf_counter() - t0) / seconds

    # the two profiles (and the two kernels) take turns, best of 5 each: they see the same machine load
    both = list(twins.items()) + [("native-" + k, tw) for k, tw in ntwins.items()]
    twin_s = {name: min(x) for name, x in zip([k for k, _ in both], zip(*[[loop_twin(tw) for _, tw in both]
                                                                          for _ in range(5)]))}
    for name, path in PROFILES.items():
        tw = twins[name]
        m, d = tw.model, tw.data
        n_ctrl = int(round(seconds / tw.control_dt_s))

        def loop_bare(m, d):
            mujoco.mj_resetData(m, d)
            d.ctrl[:] = 5.0
            # no hooks at all: with another twin still registered its dispatchers would stay installed
            # and be called (to return 0) for this model too
            with callbacks.hooks_removed():
                t0 = time.perf_counter()
                mujoco.mj_step(m, d, n_ctrl * tw.substeps)
                return (time.perf_counter() - t0) / seconds
        bare_s = min(loop_bare(m, d) for _ in range(3))
        tw.close()
        native_keys = {}
        if native:
            ntw = ntwins[name]           # bare mj_step of the native twin's own model
            nbare_s = min(loop_bare(ntw.model, ntw.data) for _ in range(3))
            ntw.close()
            native_keys = {"native_bare_s_per_sim_s": nbare_s, "native_twin_s_per_sim_s": twin_s["native-" + name],
                           "ratio_native_twin_to_bare": twin_s["native-" + name] / nbare_s}
        sc = load_scenario("square-4bar", duration_s=min(seconds, 8.4))
        res = min((run_scenario(sc, None, params=str(path), progress=False) for _ in range(3)), key=lambda r: r.wall_s)
        closed_s = res.wall_s / (res.samples * tw.control_dt_s)
        out[name] = {"physics_dt_s": float(m.opt.timestep), "bare_s_per_sim_s": bare_s, "twin_s_per_sim_s": twin_s[name],
                     "closed_loop_s_per_sim_s": closed_s, "ratio_twin_to_bare": twin_s[name] / bare_s,
                     "ratio_closed_loop_to_bare": closed_s / bare_s, **native_keys}
    b, i = out["bench"], out["ideal"]
    out["ratio_bench_to_ideal_twin"] = b["twin_s_per_sim_s"] / i["twin_s_per_sim_s"]
    out["ratio_bench_to_ideal_closed_loop"] = b["closed_loop_s_per_sim_s"] / i["closed_loop_s_per_sim_s"]
    return out


def report_profiles(pr: dict) -> str:
    lines = ["profiles (cost per simulated second; x bare = against bare mj_step of the same model at its own step):",
             f"  {'':8s} {'step':>8s} {'bare':>10s} {'Twin.step':>18s} {'closed loop square-4bar':>26s}"]
    for name in ("ideal", "bench"):
        r = pr[name]
        lines.append(f"  {name:8s} {r['physics_dt_s'] * 1e3:6.2f}ms {r['bare_s_per_sim_s'] * 1e3:8.2f}ms "
                     f"{r['twin_s_per_sim_s'] * 1e3:9.2f}ms {r['ratio_twin_to_bare']:5.2f}x "
                     f"{r['closed_loop_s_per_sim_s'] * 1e3:13.2f}ms {r['ratio_closed_loop_to_bare']:5.2f}x "
                     f"({1.0 / r['closed_loop_s_per_sim_s']:.1f}x real time)")
    lines.append(f"  bench / ideal: Twin.step {pr['ratio_bench_to_ideal_twin']:.2f}x, closed loop "
                 f"{pr['ratio_bench_to_ideal_closed_loop']:.2f}x (target <= 1.5x)")
    if "ratio_native_twin_to_bare" in pr["bench"]:
        lines.append("  native kernel, Twin.step against bare mj_step of its own model: " + ", ".join(
            f"{name} {pr[name]['native_twin_s_per_sim_s'] * 1e3:.2f}ms {pr[name]['ratio_native_twin_to_bare']:.2f}x"
            for name in ("ideal", "bench")) + " (target: bench <= 1.8x)")
    return "\n".join(lines)


def report_controller(c: dict) -> str:
    return "\n".join([
        "cascade controller (square-4bar, GPC N = 300 with preview; the Python cascade unless said):",
        f"  synthesis: H-infinity {c['hinf_synthesis_s']:.2f} s, GPC {c['gpc_synthesis_s']:.2f} s, "
        f"together {c['hinf_synthesis_s'] + c['gpc_synthesis_s']:.2f} s",
        f"  controller cost per 1 kHz step: {c['controller_step_us']:.1f} us",
        f"  closed loop: {c['closed_loop_real_time_factor']:.1f}x real time, "
        f"{c['closed_loop_us_per_physics_step']:.2f} us per physics step = "
        f"{c['ratio_closed_loop_to_bare']:.2f}x bare mj_step ({c['bare_mj_step_us']:.2f} us), no log; "
        f"logged to MCAP {c['closed_loop_logged_real_time_factor']:.1f}x real time (target >= 40x)",
        report_native_closed_loop(c)])


def report_native_closed_loop(c: dict) -> str:
    if not c.get("native_cascade"):
        return f"  native cascade unavailable: {c.get('native_cascade_unavailable')}"
    names = {"native": "native kernel + native cascade", "python_cascade": "native kernel + Python cascade",
             "python": "Python kernel + Python cascade"}
    return "\n".join(["  logged closed loop per simulated second, against bare mj_step of its own model:"] + [
        f"    {label:32s} {c[f'{k}_closed_loop_logged_s_per_sim_s'] * 1e3:7.2f} ms = "
        f"{c[f'ratio_{k}_closed_loop_logged_to_bare']:5.2f}x ({1.0 / c[f'{k}_closed_loop_logged_s_per_sim_s']:.1f}x "
        f"real time), controller {c[f'{k}_controller_step_us']:.1f} us per step"
        + (" (target <= 3x)" if k == "native" else "") for k, label in names.items()])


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
    if r.get("native_kernel"):
        lines.append(f"  ideal profile, Twin.step against bare mj_step of its own model: Python kernel "
                     f"{r['ideal_twin_step_us_per_physics_step']:.2f} us = {r['ratio_ideal_twin_step_to_bare']:.2f}x, "
                     f"native kernel {r['native_twin_step_us_per_physics_step']:.2f} us = "
                     f"{r['ratio_native_twin_step_to_bare']:.2f}x (target <= 1.3x)")
    else:
        lines.append(f"  native kernel unavailable: {r.get('native_kernel_unavailable')}")
    return "\n".join(lines)


def measure_env(seconds: float = 5.0) -> dict:
    """Steps per second of ``Twin.step`` alone, of ``PamArmEnv.step`` and of an AsyncVectorEnv of 2 workers.

    The environment runs ``square-4bar`` in the pressure mode (the cascade's H-infinity loops inside),
    unlogged, with the valves' pressure references held at 4 bar gauge; an episode that ends is reset
    (the vector env does it by itself), and the resets count.  The vector env's rate is the steps of
    both workers together.
    """
    import functools

    import gymnasium
    import numpy as np

    from pamtwin.envs import PamArmEnv
    from pamtwin.twin.core import Twin

    tw = Twin()
    n = max(10, int(round(seconds / tw.control_dt_s)))

    def loop_twin():
        tw.reset(pressures_pa=[3e5, 3e5])
        t0 = time.perf_counter()
        for _ in range(n):
            tw.step([5.2, 4.8])
        return (time.perf_counter() - t0) / n
    twin_s = _best(loop_twin)
    tw.close()
    make = functools.partial(PamArmEnv, "square-4bar", "pressure")
    env = make()
    p_ref = env.twin.params.gas.atmospheric_pa + 4e5
    action = np.array([p_ref, p_ref])

    def loop_env():
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(n):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()
        return (time.perf_counter() - t0) / n
    env_s = _best(loop_env)
    env.close()
    venv = gymnasium.vector.AsyncVectorEnv([make, make])
    try:
        actions = np.tile(action, (2, 1))
        venv.reset(seed=0)
        for _ in range(10):       # the workers warm
            venv.step(actions)
        t0 = time.perf_counter()
        for _ in range(n):
            venv.step(actions)
        vec_s = (time.perf_counter() - t0) / (2 * n)
    finally:
        venv.close()
    return {"steps": n, "twin_step_per_s": 1.0 / twin_s, "env_step_per_s": 1.0 / env_s,
            "vector_env_step_per_s": 1.0 / vec_s, "ratio_env_to_twin_step": twin_s / env_s,
            "ratio_vector_env_to_twin_step": twin_s / vec_s, "cpu_count": os.cpu_count(),
            **measure_native_vector_env(n)}


#: Sub-environments of the native vector environment's measurement.
NATIVE_VECTOR_ENVS = 64


def measure_native_vector_env(steps: int, num_envs: int = NATIVE_VECTOR_ENVS) -> dict:
    """Steps per second of ``PamArmVectorEnv`` (``num_envs`` sub-environments, one batch; every sub-environment's
    step counted) against one ``PamArmEnv``, in the same run, both in the voltage mode (the valves at 5.1 and
    4.9 V), ``square-4bar``, unlogged; ended episodes reset (the vector env by itself) and counted.  The single
    env takes ``steps`` steps, best of 3; the vector env ``steps // 8`` (at least 10) on all CPUs, best of 2."""
    import numpy as np

    from pamtwin.envs import PamArmEnv
    from pamtwin.envs.vector import PamArmVectorEnv

    action = np.array([5.1, 4.9])
    env = PamArmEnv("square-4bar", "voltage")

    def loop_env():
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()
        return (time.perf_counter() - t0) / steps
    try:
        env_s = _best(loop_env)
    finally:
        env.close()
    venv = PamArmVectorEnv(num_envs, "square-4bar", "voltage")
    actions = np.tile(action, (num_envs, 1))
    m = max(10, steps // 8)

    def loop_vec():
        venv.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(m):
            venv.step(actions)
        return (time.perf_counter() - t0) / (m * num_envs)
    try:
        vec_s = _best(loop_vec, 2)
        nthread = venv.batch.nthread
    finally:
        venv.close()
    return {"native_vector_env_envs": num_envs, "native_vector_env_steps": m, "native_vector_env_nthread": nthread,
            "env_voltage_step_per_s": 1.0 / env_s, "native_vector_env_step_per_s": 1.0 / vec_s,
            "ratio_native_vector_env_to_env": env_s / vec_s}


def report_env(e: dict) -> str:
    return "\n".join([
        f"gymnasium environment (pamtwin/PamArm-v0, square-4bar, action=pressure, no log; {e['steps']} steps; "
        f"{e['cpu_count']} CPU(s)):",
        f"  {'':34s} {'steps/s':>9s} {'x Twin.step rate':>17s}",
        f"  {'Twin.step alone (one period)':34s} {e['twin_step_per_s']:9.0f} {1.0:17.2f}",
        f"  {'PamArmEnv.step':34s} {e['env_step_per_s']:9.0f} {e['ratio_env_to_twin_step']:17.2f}",
        f"  {'AsyncVectorEnv, 2 workers (both)':34s} {e['vector_env_step_per_s']:9.0f} "
        f"{e['ratio_vector_env_to_twin_step']:17.2f}",
        f"  native vector env, {e['native_vector_env_envs']} envs in one batch ({e['native_vector_env_nthread']} "
        f"thread(s), voltage mode): {e['native_vector_env_step_per_s']:.0f} env steps/s against "
        f"{e['env_voltage_step_per_s']:.0f} of one PamArmEnv = {e['ratio_native_vector_env_to_env']:.2f}x "
        f"(target >= 20x)"])


#: Simulated seconds a bench measurement may ask for: at least ten control periods, at most an hour
#: (minutes of wall time).
SECONDS_RANGE = (0.01, 3600.0)


def main(args) -> int:
    seconds = getattr(args, "seconds", 10.0)
    lo, hi = SECONDS_RANGE
    if not (math.isfinite(seconds) and lo <= seconds <= hi):
        from pamtwin.errors import ScenarioError
        raise ScenarioError(f"--seconds = {seconds!r}: must be simulated seconds in [{lo:g}, {hi:g}]")
    from pamtwin.robot.bench import measure_robot, report_robot
    r = measure(seconds)
    c = measure_controller()
    pr = measure_profiles(seconds)
    e = measure_env(seconds)
    dl = measure_robot("delta-pick-place", min(seconds, 2.0))
    a2 = measure_robot("arm2-square", min(seconds, 2.0))
    from pamtwin.batch.bench import measure_batch, report_batch
    bt = measure_batch(256, min(seconds, 0.5))
    if getattr(args, "json", False):
        print(json.dumps({"twin": r, "controller": c, "profiles": pr, "env": e, "delta": dl, "arm2": a2, "batch": bt}, indent=2))
    else:
        print(report(r))
        print(report_controller(c))
        print(report_profiles(pr))
        print(report_env(e))
        print(report_robot(dl))
        print(report_robot(a2))
        print(report_batch(bt))
    return 0
