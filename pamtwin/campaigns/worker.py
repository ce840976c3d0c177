"""What a Dask worker runs for one sweep point: a scenario without a log (or with one), then its metrics.

Kept small and import-light so that a worker process imports only what a
run needs.  A worker process runs one twin at a time (``threads_per_worker=1``):
MuJoCo's callbacks are process-global (``pamtwin.twin.callbacks``).
"""
from __future__ import annotations

import dataclasses
import importlib
import math
import os
import time

import numpy as np

from pamtwin.analysis.metrics import MetricSettings, compute
from pamtwin.campaigns.plan import PointTask
from pamtwin.campaigns.spec import METRIC_KEYS
from pamtwin.errors import SimulationDiverged
from pamtwin.params import load_params
from pamtwin.run.scenario import scenario_from_dict
from pamtwin.units import pa_abs_to_bar_gauge, rad_to_deg


@dataclasses.dataclass(frozen=True)
class PointResult:
    """One run's outcome; ``None`` is an empty cell of the table (not applicable)."""
    run_id: str
    status: str                                   # complete, diverged or failed
    error: str = ""
    metrics: dict = dataclasses.field(default_factory=dict)   # METRIC_KEYS -> value or None
    n_steps: int | None = None
    samples: int | None = None
    t_end_s: float | None = None
    final_angle_deg: float | None = None
    final_p1_bar_gauge: float | None = None
    final_p2_bar_gauge: float | None = None
    max_abs_angle_deg: float | None = None
    hit_stop: bool | None = None
    sim_wall_s: float | None = None
    wall_s: float | None = None
    real_time_factor: float | None = None
    worker_pid: int | None = None
    log: str = ""
    robot_metrics: dict = dataclasses.field(default_factory=dict)   # a robot's run: its metric columns -> value

    def cells(self) -> dict:
        """The table's columns of this result (the metrics flattened)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
               if f.name not in ("metrics", "robot_metrics")}
        out.update({k: self.metrics.get(k) for k in METRIC_KEYS})
        out.update(self.robot_metrics)
        return out


def warm() -> str:
    """Import what a run needs and solve the default pressure-loop synthesis once (cached per process)."""
    try:
        # importing the run stage (MuJoCo) ahead of the first run is what warming is for (run_point imports it)
        importlib.import_module("pamtwin.run.loop")
        from pamtwin.run.closed_loop import ControllerSettings, pressure_loop_synthesis
        cs = ControllerSettings()
        pressure_loop_synthesis(cs.disk_center, cs.disk_radius, load_params().sim.control_dt_s)
    except Exception:  # noqa: BLE001 - warming is an optimisation only
        pass
    return f"pid {os.getpid()}"


def metrics_of(t, ref_rad, angle_rad, settings: dict | None = None) -> tuple[dict, int | None]:
    """The table's metrics (METRIC_KEYS -> value or None) and step count, as ``pamtwin.analysis.report.run_one`` computes them."""
    if len(t) < 2:
        return {k: None for k in METRIC_KEYS}, None
    m = compute(np.asarray(t), rad_to_deg(np.asarray(ref_rad)), rad_to_deg(np.asarray(angle_rad)),
                MetricSettings(**(settings or {})))
    return {k: float(m[k]) if k in m else None for k in METRIC_KEYS}, len(m.get("steps", []))


class _Trace:
    """What a point keeps of its samples: time, reference and angle for the metrics, the peak, the last one."""

    def __init__(self):
        self.t, self.r, self.y = [], [], []
        self.last: dict = {}
        self.peak = 0.0

    def __call__(self, s: dict) -> None:
        self.t.append(s["t_s"])
        self.r.append(s["angle_ref_rad"])
        self.y.append(s["angle_rad"])
        a = abs(s["angle_rad"])
        if a > self.peak:
            self.peak = a
        self.last = s

    @classmethod
    def of(cls, at) -> "_Trace":
        """The trace of a batch member's :class:`~pamtwin.batch.cascade.AngleTrace` (the same as from its samples)."""
        tr = cls()
        tr.t, tr.r, tr.y, tr.last = at.t, at.ref, at.angle, at.last
        for y in at.angle:
            a = abs(y)
            if a > tr.peak:
                tr.peak = a
        return tr


def _result(task: PointTask, tr: _Trace, status: str, error: str, sim_wall: float, wall: float) -> PointResult:
    """The point's row from its samples and its run's outcome."""
    t = tr.t
    try:
        metrics, n_steps = metrics_of(t, tr.r, tr.y, task.metrics)
    except Exception as exc:  # noqa: BLE001
        metrics, n_steps = {}, None
        if status == "complete":
            status, error = "failed", f"metrics: {type(exc).__name__}: {exc}"
    dt = (t[1] - t[0]) if len(t) > 1 else 0.0
    t_end = (t[-1] + dt) if t else 0.0
    final = {}
    last = tr.last
    if last:
        atm = task.atmospheric_pa
        final = {"final_angle_deg": rad_to_deg(last["angle_rad"]),
                 "final_p1_bar_gauge": pa_abs_to_bar_gauge(last["p1_pa"], atm),
                 "final_p2_bar_gauge": pa_abs_to_bar_gauge(last["p2_pa"], atm)}
    lim = task.angle_limit_rad
    return PointResult(
        run_id=task.run_id, status=status, error=error, metrics=metrics, n_steps=n_steps, samples=len(t),
        t_end_s=t_end, **final, max_abs_angle_deg=rad_to_deg(tr.peak) if t else None,
        hit_stop=(tr.peak >= 0.97 * lim) if (t and lim) else None, sim_wall_s=sim_wall, wall_s=wall,
        real_time_factor=t_end / wall if wall > 0 else None, worker_pid=os.getpid(), log=task.log or "")


def run_robot_point(task: PointTask) -> PointResult:
    """Run a robot base's point (:func:`pamtwin.robot.run.run_robot_scenario` of its base and ``--set`` strings);
    its metrics are its run summary's (:func:`pamtwin.robot.run.metrics_of_summary`), empty where it did not
    complete."""
    from pamtwin.robot import load_robot
    from pamtwin.robot.run import load_robot_scenario, metrics_of_summary, run_robot_scenario

    t0 = time.perf_counter()
    status, error, res = "complete", "", None
    try:
        sc = load_robot_scenario(task.base, task.sets, task.given_duration_s)
        if task.log:
            os.makedirs(os.path.dirname(task.log), exist_ok=True)
        res = run_robot_scenario(sc, task.log, progress=False)
    except SimulationDiverged as exc:
        status, error = "diverged", str(exc)
    except Exception as exc:  # noqa: BLE001 - recorded in the table, the sweep goes on
        status, error = "failed", f"{type(exc).__name__}: {exc}".splitlines()[0]
    wall = time.perf_counter() - t0
    if res is None:
        return PointResult(run_id=task.run_id, status=status, error=error, wall_s=wall, worker_pid=os.getpid(),
                           log=task.log or "")
    return PointResult(run_id=task.run_id, status=status, error=error, samples=res.samples, t_end_s=res.t_end_s,
                       sim_wall_s=res.wall_s, wall_s=wall, real_time_factor=res.t_end_s / wall if wall > 0 else None,
                       worker_pid=os.getpid(), log=task.log or "",
                       robot_metrics=metrics_of_summary(load_robot(task.robot), res.summary))


def run_point(task: PointTask) -> PointResult:
    """Run one resolved scenario; never raises for a run's own failure (the status says it)."""
    if task.robot is not None:
        return run_robot_point(task)
    # the run stage imports MuJoCo: in the worker, when it runs a point (warm imports it ahead)
    from pamtwin.run.loop import run_scenario

    t0 = time.perf_counter()
    tr = _Trace()
    status, error, sim_wall = "complete", "", math.nan
    try:
        sc = scenario_from_dict(task.raw, task.base_dir)
        if task.log:
            os.makedirs(os.path.dirname(task.log), exist_ok=True)
        res = run_scenario(sc, task.log, progress=False, on_sample=tr)
        sim_wall = res.wall_s
    except SimulationDiverged as exc:
        status, error = "diverged", str(exc)
    except Exception as exc:  # noqa: BLE001 - recorded in the table, the sweep goes on
        status, error = "failed", f"{type(exc).__name__}: {exc}".splitlines()[0]
    return _result(task, tr, status, error, sim_wall, time.perf_counter() - t0)


#: The most points of one batch in :func:`run_points`: each may bring a model of its own, and the native
#: kernel's registry holds 256 models a process (pamtwin/twin/native/pam_kernel.c).
MAX_BATCH = 128


def run_points(tasks: list[PointTask], nthread: int = 1) -> list[PointResult]:
    """Run points as batches of twins (:mod:`pamtwin.batch`), one per model structure among them.

    Each point's row is the one :func:`run_point` gives (the batch's members equal single runs bit
    for bit), but for the wall times: ``sim_wall_s`` and ``wall_s`` are its batch's loop and whole
    times shared evenly among its points.  Points that cannot run in a batch (a scenario
    that does not validate, the Python kernel, the lumped line's delay) run one by one.
    """
    from pamtwin.batch import Batch, structure_key
    from pamtwin.batch.cascade import AngleTrace
    from pamtwin.batch.core import log_sinks
    from pamtwin.run.loop import scenario_params

    out: dict[int, PointResult] = {}
    groups: dict[tuple, list[tuple[int, object, object]]] = {}
    memo: dict[str, object] = {}
    for i, task in enumerate(tasks):
        if task.robot is not None:        # the batch twin is the testbed's: a robot's point runs alone
            out[i] = run_point(task)
            continue
        try:
            sc = scenario_from_dict(task.raw, task.base_dir)
            key = repr((sc.base_dir, sc.params_file, sorted(sc.params.items())))
            if key not in memo:
                memo[key] = scenario_params(sc)
            p = memo[key]
            groups.setdefault(structure_key(p), []).append((i, sc, p))
        except Exception:  # noqa: BLE001 - run_point records why
            out[i] = run_point(task)
    # the native kernel registers each distinct model of a batch: at most MAX_BATCH members per batch
    chunks = [g[i:i + MAX_BATCH] for g in groups.values() for i in range(0, len(g), MAX_BATCH)]
    for members in chunks:
        t0 = time.perf_counter()
        angles = [AngleTrace() for _ in members]     # a member without a log runs in C where it can (pamtwin.batch)
        logs = [tasks[i].log for i, _, _ in members]
        for path in logs:
            if path:
                os.makedirs(os.path.dirname(path), exist_ok=True)
        make_logs = log_sinks(logs) if any(logs) else None

        def sinks(m, angles=angles, make_logs=make_logs):
            return (make_logs(m) if make_logs else []) + [angles[m.index]]
        try:
            b = Batch([sc for _, sc, _ in members], nthread=nthread, sinks=sinks,
                      resolved=[p for _, _, p in members])
        except Exception:  # noqa: BLE001 - not batchable: one by one
            for i, _, _ in members:
                out[i] = run_point(tasks[i])
            continue
        try:
            results = b.run()
        except Exception as exc:  # noqa: BLE001 - the batch as a whole failed: its points say why
            results = None
            why = f"{type(exc).__name__}: {exc}".splitlines()[0]
        finally:
            b.close()
        wall = (time.perf_counter() - t0) / len(members)
        traces = [_Trace.of(a) for a in angles]
        for j, (i, _, _) in enumerate(members):
            if results is None:
                out[i] = _result(tasks[i], traces[j], "failed", why, math.nan, wall)
                continue
            r = results[j]
            status = r.status if r.status in ("complete", "diverged") else "failed"
            out[i] = _result(tasks[i], traces[j], status, r.reason.splitlines()[0] if r.reason else "",
                             b.wall_s / len(members), wall)
    return [out[i] for i in range(len(tasks))]
