"""What a Dask worker runs for one sweep point: a scenario without a log (or with one), then its metrics.

Kept small and import-light so that a worker process imports only what a
run needs.  A worker process runs one twin at a time (``threads_per_worker=1``):
MuJoCo's callbacks are process-global (``pamtwin.twin.callbacks``).
"""
from __future__ import annotations

import math
import os
import time

from pamtwin.units import pa_abs_to_bar_gauge, rad_to_deg

#: Metric keys copied from ``pamtwin.analysis.metrics.compute`` into the table (empty when absent).
METRIC_KEYS = ("max_error_deg", "rms_error_deg", "rise_time_s", "settling_time_s", "steady_state_error_deg",
               "positive_overshoot_pct", "negative_overshoot_pct", "max_error_switching_deg",
               "max_error_tracking_deg")


def warm() -> str:
    """Import what a run needs and solve the default pressure-loop synthesis once (cached per process)."""
    import pamtwin.run.closed_loop as closed_loop
    import pamtwin.analysis.metrics as metrics
    import pamtwin.run.loop as runner
    import pamtwin.run.scenario as scenario  # noqa: F401
    try:
        closed_loop._hinf(-100.0, 15.0, 0.001)
    except Exception:  # noqa: BLE001 - warming is an optimisation only
        pass
    return f"pid {os.getpid()}"


def metrics_of(t, ref_rad, angle_rad, settings: dict | None = None) -> dict:
    """The table's metric columns from time and angle arrays (radians), as ``pamtwin.analysis.report.run_one`` computes them."""
    import numpy as np

    from pamtwin.analysis.metrics import MetricSettings, compute
    out = {k: None for k in METRIC_KEYS}
    out["n_steps"] = None
    if len(t) < 2:
        return out
    m = compute(np.asarray(t), rad_to_deg(np.asarray(ref_rad)), rad_to_deg(np.asarray(angle_rad)),
                MetricSettings(**(settings or {})))
    for k in METRIC_KEYS:
        if k in m:
            out[k] = float(m[k])
    out["n_steps"] = len(m.get("steps", []))
    return out


def run_point(task: dict) -> dict:
    """Run one resolved scenario; never raises for a run's own failure (the status says it)."""
    from pamtwin.errors import SimulationDiverged
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.scenario import scenario_from_dict

    t0 = time.perf_counter()
    t, r, y = [], [], []
    last: dict = {}
    peak = [0.0]

    def on_sample(s: dict) -> None:
        t.append(s["t_s"])
        r.append(s["angle_ref_rad"])
        y.append(s["angle_rad"])
        peak[0] = max(peak[0], abs(s["angle_rad"]))
        last.clear()
        last.update(s)

    status, error, sim_wall = "complete", "", math.nan
    try:
        sc = scenario_from_dict(task["raw"], task["base_dir"])
        log = task.get("log")
        if log:
            os.makedirs(os.path.dirname(log), exist_ok=True)
        res = run_scenario(sc, log, progress=False, on_sample=on_sample)
        sim_wall = res.wall_s
    except SimulationDiverged as exc:
        status, error = "diverged", str(exc)
    except Exception as exc:  # noqa: BLE001 - recorded in the table, the sweep goes on
        status, error = "failed", f"{type(exc).__name__}: {exc}".splitlines()[0]
    row = {"run_id": task["run_id"], "status": status, "error": error}
    try:
        row.update(metrics_of(t, r, y, task.get("metrics")))
    except Exception as exc:  # noqa: BLE001
        row.update({k: None for k in METRIC_KEYS})
        if status == "complete":
            row["status"], row["error"] = "failed", f"metrics: {type(exc).__name__}: {exc}"
    dt = (t[1] - t[0]) if len(t) > 1 else 0.0
    row["samples"] = len(t)
    row["t_end_s"] = (t[-1] + dt) if t else 0.0
    if last:
        atm = task.get("atmospheric_pa", 101325.0)
        row["final_angle_deg"] = rad_to_deg(last["angle_rad"])
        row["final_p1_bar_gauge"] = pa_abs_to_bar_gauge(last["p1_pa"], atm)
        row["final_p2_bar_gauge"] = pa_abs_to_bar_gauge(last["p2_pa"], atm)
    row["max_abs_angle_deg"] = rad_to_deg(peak[0]) if t else None
    lim = task.get("angle_limit_rad")
    row["hit_stop"] = (peak[0] >= 0.97 * lim) if (t and lim) else None
    row["sim_wall_s"] = sim_wall
    row["wall_s"] = time.perf_counter() - t0
    row["real_time_factor"] = row["t_end_s"] / row["wall_s"] if row["wall_s"] > 0 else None
    row["worker_pid"] = os.getpid()
    row["log"] = task.get("log") or ""
    return row
