"""The paper's 14 claims as checks on the twin, and the calibration that fits the uncertain parameters to them.

Each claim names the scenarios it is measured on, how its number is read
from their metrics (the same code as ``pamtwin metrics``: :func:`pamtwin.analysis.report.run_one`)
and when it holds.  A number "holds" within 25 % of the paper's; a bound
holds below it.  Settling uses the 5 % band of ``pamtwin metrics``.

Table I was run with the arm not attached (the paper reports Fig. 7, "the
arm is not attached yet", then Table I, and attaches the arm only at
Fig. 10; Fig. 7's rise time is Table I's at 4 bar): claims 1-10 are
measured on ``square-no-load`` (4 bar) and ``square-no-load-2bar``.

Calibration cost
----------------
Each claim gives a normalised residual ``r``: ``log(twin/paper) / log(1.25)``
for a number (``|r| <= 1`` holds), ``max(0, log(twin/bound)) / log(1.25)``
for a bound (so a miss by a factor counts the same either way), and
``log(20) / log(1.25)`` = 13.4 (``DIVERGED_RESIDUAL``, the cap of every
residual) for a run that diverges, a number that is not there (no rise, no
settling) or one off by more than a factor of 20.  Claim 11
has two halves: its number is the error at switching, and its tracking
error must stay under 1 deg (a miss there counts as a miss of the claim).  The cost is ``sum r^2`` over the claims;
:func:`calibrate` minimises it over the chosen parameters within their
stated plausible ranges with :func:`scipy.optimize.differential_evolution`
(global, derivative-free: the metrics are piecewise in the parameters and the
cost has several basins; seeded, so a calibration is repeatable), each
evaluation's scenarios spread over the worker processes.  With ``batch`` the
runs of the candidates known together (the first generation, each trial, and
with ``updating="deferred"`` every generation) are members of batches of twins
(:mod:`pamtwin.batch`, grouped by the model's structure): the members equal
single runs bit for bit, so the fit is the same as without.  Only physical,
uncertain parameters with a stated range can be fitted; the controller's
settings come from the paper or from the documented design analysis
(docs/experiments.md), never from the fit.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Sequence

import numpy as np
import yaml

from pamtwin.config import load_yaml
from pamtwin.errors import ParameterError

#: Scenarios the claims are measured on.
CLAIM_SCENARIOS = ("square-no-load", "square-no-load-2bar", "sine-2s", "wide-25deg-arm", "tube-10m", "mass-1kg",
                   "mass-5kg")
#: The error in the last 4 s after a load step under which the load counts as rejected, deg.
REJECTED_DEG = 0.2
#: The largest residual a claim can cost: a miss by a factor of 20.  A run that diverges, a number that is
#: not there (no rise, no settling) and a number off by more than that all cost this much, so the fit can
#: never buy a better score by making the arm stop moving (which it did while a missing number cost less
#: than a wild one: the fitted braid friction then froze the no-arm pulley).
DIVERGED_RESIDUAL = math.log(20.0) / math.log(1.25)


@dataclasses.dataclass(frozen=True)
class Claim:
    number: int
    text: str
    paper: float
    kind: str                                   # "rel25": within 25 %; "max": at most; "stable"
    read: Callable[[dict], float]               # metrics by scenario -> the twin's number
    scenarios: tuple[str, ...]

    guard: Callable[[dict], float] | None = None     # a second number that must stay under guard_max
    guard_max: float = math.inf

    def residual(self, value: float, guard: float = 0.0) -> float:
        cap = DIVERGED_RESIDUAL
        if not math.isfinite(value) or not math.isfinite(guard):
            return cap
        if value <= 0:
            if self.kind == "rel25":          # no overshoot where the paper has some: a miss by any factor
                return cap
            r = 0.0                           # at most a bound: 0 meets it
        elif self.kind == "rel25":
            r = math.log(value / self.paper) / math.log(1.25)
        else:
            r = max(0.0, math.log(value / self.paper)) / math.log(1.25)
        if guard > self.guard_max:
            g = math.log(guard / self.guard_max) / math.log(1.25)
            r = math.copysign(max(abs(r), g, 1.0 + 1e-9), r if r else 1.0)
        return max(-cap, min(cap, r))

    def holds(self, value: float, guard: float = 0.0) -> bool:
        return abs(self.residual(value, guard)) <= 1.0


def _m(sc, key):
    def read(ms):
        m = ms.get(sc)
        if m is None or m.get("status", "complete") != "complete":
            return math.nan
        v = m.get(key)
        return float(v) if v is not None else math.nan
    return read


def _settle_gap(ms):
    return _m("square-no-load-2bar", "settling_time_s")(ms) - _m("square-no-load", "settling_time_s")(ms)


def _sse(ms):
    return max(_m("square-no-load", "steady_state_error_deg")(ms), _m("square-no-load-2bar", "steady_state_error_deg")(ms))


def _rejected(ms):
    worst = max(_m(s, "max_error_last_4s_deg")(ms) for s in ("mass-1kg", "mass-5kg"))
    return worst


CLAIMS = (
    Claim(1, "rise time 4 bar (s)", 0.112, "rel25", _m("square-no-load", "rise_time_s"), ("square-no-load",)),
    Claim(2, "settling time 4 bar (s)", 0.119, "rel25", _m("square-no-load", "settling_time_s"), ("square-no-load",)),
    Claim(3, "positive overshoot 4 bar (%)", 1.9, "rel25", _m("square-no-load", "positive_overshoot_pct"),
          ("square-no-load",)),
    Claim(4, "negative overshoot 4 bar (%)", 21.45, "rel25", _m("square-no-load", "negative_overshoot_pct"),
          ("square-no-load",)),
    Claim(5, "rise time 2 bar (s)", 0.075, "rel25", _m("square-no-load-2bar", "rise_time_s"), ("square-no-load-2bar",)),
    Claim(6, "settling time 2 bar (s)", 0.418, "rel25", _m("square-no-load-2bar", "settling_time_s"),
          ("square-no-load-2bar",)),
    Claim(7, "positive overshoot 2 bar (%)", 10.65, "rel25", _m("square-no-load-2bar", "positive_overshoot_pct"),
          ("square-no-load-2bar",)),
    Claim(8, "negative overshoot 2 bar (%)", 23.8, "rel25", _m("square-no-load-2bar", "negative_overshoot_pct"),
          ("square-no-load-2bar",)),
    Claim(9, "steady-state error, worse of 4 and 2 bar (deg)", 0.04, "max", _sse,
          ("square-no-load", "square-no-load-2bar")),
    Claim(10, "4 bar settles faster than 2 bar, by (s)", 0.299, "rel25", _settle_gap,
          ("square-no-load", "square-no-load-2bar")),
    Claim(11, "sine T = 2 s: max error at switching (deg), with < 1 deg in tracking", 2.24, "rel25",
          _m("sine-2s", "max_error_switching_deg"), ("sine-2s",), _m("sine-2s", "max_error_tracking_deg"), 1.0),
    Claim(12, "+/-25 deg with the arm: max error (deg)", 3.25, "rel25", _m("wide-25deg-arm", "max_error_deg"),
          ("wide-25deg-arm",)),
    Claim(13, "10 m tube: stable, max error (deg)", 1.0, "max", _m("tube-10m", "max_error_deg"), ("tube-10m",)),
    Claim(14, f"1 and 5 kg at t = 10 s rejected: error in the last 4 s (deg, <= {REJECTED_DEG})", REJECTED_DEG, "max",
          _rejected, ("mass-1kg", "mass-5kg")),
)


def _entry(m: dict, complete: bool) -> dict:
    """A scenario's metrics as the claims read them: the numbers, and ``status`` complete or diverged."""
    m = {k: v for k, v in m.items() if isinstance(v, (int, float)) or v is None}
    m["status"] = "complete" if complete else "diverged"
    return m


def _run(args):
    from pamtwin.analysis.report import run_one
    name, sets = args
    m, _, status = run_one(name, list(sets))
    return name, _entry(m, status == "complete")


def _run_batch(jobs):
    """Run ``jobs`` (scenario name, settings) of one model structure as one batch of twins (:mod:`pamtwin.batch`).

    Returns ``([(name, metrics)], why)``: each job's entry as :func:`_run` gives it (a member equals the
    single run of its scenario bit for bit, and its metrics are read by the same code); ``why`` is empty,
    or says why the jobs could not share a batch (the Python kernel, the lumped line's delay), and they
    ran one by one.  A member that MuJoCo stopped (``failed``) runs again on its own, so that it ends as
    its single run does.
    """
    from pamtwin.analysis.report import scenario_metrics
    from pamtwin.batch import Batch
    from pamtwin.run.loop import CallbackSink
    from pamtwin.run.scenario import load_scenario
    scs = [load_scenario(name, list(sets)) for name, sets in jobs]
    rows: list[list[dict]] = [[] for _ in jobs]
    try:
        b = Batch(scs, nthread=1, sinks=lambda m: [CallbackSink(rows[m.index].append)])
    except ParameterError as exc:
        return [_run(j) for j in jobs], str(exc)
    try:
        results = b.run()
    finally:
        b.close()
    out = []
    for job, sc, r, rw in zip(jobs, scs, results, rows):
        if r.status in ("complete", "diverged"):
            out.append((job[0], _entry(scenario_metrics(job[0], sc, rw)[0], r.status == "complete")))
        else:
            out.append(_run(job))
    return out, ""


def _worker_init(parent_pid: int) -> None:
    """A worker of :func:`measure`: stopped by its parent, never by a signal meant for the parent.

    Ctrl-C reaches the whole foreground process group: the workers ignore it (the parent stops them);
    SIGTERM takes its default action (a worker forked from a command holds the command's handler,
    which would raise in it and print a traceback).  On Linux a worker also dies with its parent
    (``PR_SET_PDEATHSIG``), so that not even a SIGKILL of the parent leaves one running.
    """
    import os
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if os.getppid() != parent_pid:      # made by a fork server, not by the command: its stop() is the only way
        return
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL, 0, 0, 0)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):   # not Linux
        return
    if os.getppid() != parent_pid:      # the parent died before the line above
        os._exit(1)


def stop_workers(ex: ProcessPoolExecutor, timeout_s: float = 5.0) -> None:
    """Stop a pool at once: queued jobs cancelled, its worker processes killed and joined, so that an
    interrupted calibration leaves no process behind.

    SIGKILL, not SIGTERM: a worker inside a run catches SIGTERM to end that run cleanly and then
    waits for the next job; a worker writes no file (:func:`_run` keeps its samples in memory), so
    nothing is left half written.
    """
    def workers():
        return list((getattr(ex, "_processes", None) or {}).values())
    procs = workers()
    ex.shutdown(wait=False, cancel_futures=True)
    # the pool may start a worker it had queued while it shuts down: kill what it holds until none is alive
    deadline = time.monotonic() + timeout_s
    while True:
        procs += [p for p in workers() if p not in procs]
        for p in procs:
            if p.is_alive():
                p.kill()
        for p in procs:
            p.join(max(0.0, deadline - time.monotonic()))
        if not any(p.is_alive() for p in procs + workers()) or time.monotonic() > deadline:
            return


def _map(fn, items: list, workers: int) -> list:
    """``fn`` over ``items``, in that many worker processes with ``workers > 1``; an interrupt (Ctrl-C,
    SIGTERM as ``KeyboardInterrupt``) or any error stops the workers before it propagates."""
    import os
    if workers > 1:
        ex = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init, initargs=(os.getpid(),))
        try:
            result = list(ex.map(fn, items))
        except BaseException:
            from pamtwin.outputs import deferred_signals
            with deferred_signals():    # a second Ctrl-C waits for the workers to be stopped
                stop_workers(ex)
            raise
        ex.shutdown(wait=True)
        return result
    return list(map(fn, items))


#: The most members of one batch of :func:`measure_many`: each candidate brings models of its own, and the
#: native kernel's registry holds 256 models a process (pamtwin/twin/native/pam_kernel.c).
MAX_BATCH = 128


def batch_tasks(jobs: Sequence[tuple[str, tuple[str, ...]]], batch: int, workers: int = 1) -> list[list[int]]:
    """The batches that run ``jobs`` (scenario name, settings): lists of job indices, in order.

    Jobs are grouped by the model's structure (:func:`pamtwin.batch.structure_key`: a tube or none...),
    which the members of a batch must share; a group is split into as few batches of at most ``batch``
    members as there are, but at least one per worker (while it has members for them), of even sizes.
    """
    from pamtwin.batch import structure_key
    from pamtwin.run.loop import scenario_params
    from pamtwin.run.scenario import load_scenario
    groups: dict[tuple, list[int]] = {}
    for i, (name, sets) in enumerate(jobs):
        groups.setdefault(structure_key(scenario_params(load_scenario(name, list(sets)))), []).append(i)
    out = []
    for g in groups.values():
        k = max(-(-len(g) // batch), min(workers, len(g)))
        q, r = divmod(len(g), k)
        start = 0
        for j in range(k):
            n = q + (j < r)
            out.append(g[start:start + n])
            start += n
    return out


def measure_many(params_files: Sequence[str | pathlib.Path | None], sets: Sequence[str] = (), workers: int = 1,
                 scenarios: Sequence[str] = CLAIM_SCENARIOS, batch: int | None = None,
                 note: Callable[[str], None] | None = None) -> list[dict[str, dict]]:
    """:func:`measure` of several parameter files; one metrics mapping per file.

    With ``batch`` the runs (every scenario of every file) are members of batches of twins of at most
    ``batch`` members (:func:`batch_tasks`), spread over the worker processes; the metrics are the same
    as without, bit for bit.  ``note(text)`` hears of runs that could not be batched (they ran one by one).
    """
    jobs = []
    for f in params_files:
        extra = ([f"params_file={pathlib.Path(f).resolve()}"] if f else []) + list(sets)
        jobs += [(name, tuple(extra)) for name in scenarios]
    if batch is None:
        results = _map(_run, jobs, workers)
    else:
        if isinstance(batch, bool) or not isinstance(batch, int) or not 1 <= batch <= MAX_BATCH:
            raise ParameterError(f"--batch = {batch!r}: must be an integer in 1..{MAX_BATCH}")
        tasks = batch_tasks(jobs, batch, workers)
        results = [None] * len(jobs)
        for task, (got, why) in zip(tasks, _map(_run_batch, [[jobs[i] for i in t] for t in tasks], workers)):
            for i, r in zip(task, got):
                results[i] = r
            if why and note:
                note(f"{', '.join(sorted({jobs[i][0] for i in task}))}: run one by one, not as a batch ({why})")
    n = len(scenarios)
    return [dict(results[k * n:(k + 1) * n]) for k in range(len(params_files))]


def measure(params_file: str | pathlib.Path | None = None, sets: Sequence[str] = (), workers: int = 1,
            scenarios: Sequence[str] = CLAIM_SCENARIOS, batch: int | None = None) -> dict[str, dict]:
    """Run the claims' scenarios on a parameter file (default: the bench) and return their metrics.

    With ``workers > 1`` they run in that many processes; an interrupt (Ctrl-C, SIGTERM as
    ``KeyboardInterrupt``) or any error stops the workers before it propagates.  With ``batch`` they
    run as batches of twins (:func:`measure_many`), with the same metrics.
    """
    return measure_many([params_file], sets, workers, scenarios, batch)[0]


@dataclasses.dataclass(frozen=True)
class Score:
    number: int
    text: str
    paper: float
    twin: float
    holds: bool
    residual: float


def score(metrics: dict[str, dict]) -> list[Score]:
    """Each claim against the metrics of its scenarios."""
    out = []
    for c in CLAIMS:
        v = c.read(metrics)
        g = c.guard(metrics) if c.guard else 0.0
        out.append(Score(c.number, c.text, c.paper, v, c.holds(v, g), c.residual(v, g)))
    return out


def cost(scores: Sequence[Score]) -> float:
    """The calibration cost: the sum of the claims' squared normalised residuals (module docstring)."""
    return float(sum(s.residual ** 2 for s in scores))


def _fmt(x: float) -> str:
    """A claim's number; ``n/a`` where there is none (the run never settles, or diverged)."""
    return "n/a" if not math.isfinite(x) else f"{x:.4g}"


def scoreboard_markdown(scores: Sequence[Score]) -> str:
    """The scoreboard as a markdown table: claim, paper, twin (``n/a``: never settles or diverged), holds."""
    lines = ["| # | claim | paper | twin | holds |", "| --- | --- | --- | --- | --- |"]
    for s in scores:
        twin = _fmt(s.twin)
        lines.append(f"| {s.number} | {s.text} | {s.paper:g} | {twin} | {'yes' if s.holds else 'no'} |")
    lines.append(f"\n{sum(s.holds for s in scores)} of {len(scores)} claims hold.")
    return "\n".join(lines)


# ---- parameter files --------------------------------------------------------
def file_entry(raw: dict, dotted: str):
    """The entry ``a.b`` of a raw parameter mapping (a ``{value, ...}`` mapping or a bare value)."""
    cur = raw
    for part in dotted.split("."):
        if not isinstance(cur, dict) or part not in cur:
            raise ParameterError(f"--fit {dotted}: no such entry in the parameter file")
        cur = cur[part]
    return cur


def bounds_of(raw: dict, dotted: str) -> tuple[float, float]:
    """The plausible range the file states for ``dotted``; a parameter without one is not calibrated."""
    e = file_entry(raw, dotted)
    if not (isinstance(e, dict) and "range" in e):
        raise ParameterError(f"--fit {dotted}: the parameter file states no plausible range for it "
                             "(calibration only moves a value within its stated range)")
    lo, hi = e["range"]
    return float(lo), float(hi)


def with_values(raw: dict, values: dict[str, float]) -> dict:
    """A copy of the raw mapping with new values (units, sources and ranges kept).

    A component switched off by 0 passes its range check (``zero_is_off`` fields), so an ablation
    needs no other edit.
    """
    import copy
    out = copy.deepcopy(raw)
    for dotted, v in values.items():
        parts = dotted.split(".")
        cur = out
        for p in parts[:-1]:
            cur = cur.setdefault(p, {})
        e = cur.get(parts[-1])
        if isinstance(e, dict) and "value" in e:
            e["value"] = v
        else:
            cur[parts[-1]] = v
    return out


def write_params(raw: dict, path: pathlib.Path, header: str) -> None:
    path.write_text(header + yaml.safe_dump(raw, sort_keys=False, width=140), encoding="utf-8")


#: What calibration moves by default: the bench's least certain numbers (gaps in the literature).
DEFAULT_FIT = ("muscle.friction_n", "muscle.friction_n_per_pa", "muscle.damping_n_s_m", "muscle.friction_stiffness_n_m",
               "tendon.stiffness_n_m", "arm.pulley_mass_kg")

#: Each non-ideality and how it is switched off, for the ablation table.
ABLATION = {
    "valve spool lag": {"valve.spool_bandwidth_hz": 0.0},
    "valve centre leakage": {"valve.leak_conductance_m3_s_pa": 0.0},
    "valve play": {"valve.hysteresis_v": 0.0},
    "valve opening curve (a linear opening instead)": {"valve.opening_curve_v": [], "valve.opening_curve": []},
    "muscle force map (eq. (6) instead)": {"muscle.force_law": "eq6"},
    "braid friction (Dahl)": {"muscle.friction_n": 0.0, "muscle.friction_n_per_pa": 0.0},
    "elastic attachment": {"tendon.stiffness_n_m": 0.0, "tendon.damping_n_s_m": 0.0},
    # the elastic attachment needs the muscle's damping (the massless muscle's length rate)
    "braid damping (and the elastic attachment)": {"muscle.damping_n_s_m": 0.0, "tendon.stiffness_n_m": 0.0,
                                                   "tendon.damping_n_s_m": 0.0},
    "pressure-sensor lag": {"sensors.pressure_time_constant_s": 0.0},
    "joint LuGre (engine friction instead)": {"arm.friction_model": "engine"},
}


def initial_points(init) -> list[np.ndarray]:
    """The points :func:`scipy.optimize.differential_evolution` hands the objective for an initial
    population ``init`` on the bounds [0, 1]: its own scaling there and back (``(z - 0.5) + 0.5`` need not
    give ``z`` bit for bit), so that they can be measured ahead, together; a point it hands over otherwise
    is measured when it comes (the same cost, later)."""
    z = np.clip((np.asarray(init, dtype=np.float64) - 0.5) * 1.0 + 0.5, 0, 1)
    return list(0.5 + (z - 0.5) * 1.0)


#: How :func:`calibrate`'s differential evolution takes in its trials: one at a time, each accepted
#: before the next is drawn (``immediate``, the default), or a whole generation at once
#: (``deferred``, Storn and Price's original), which batches can measure together.
UPDATING = ("immediate", "deferred")


def calibrate(base: pathlib.Path, names: Sequence[str], max_evals: int = 40, workers: int = 1,
              progress: Callable[[int, float], None] | None = None, sets: Sequence[str] = (),
              batch: int | None = None, updating: str = "immediate", scenarios: Sequence[str] = CLAIM_SCENARIOS,
              note: Callable[[str], None] | None = None):
    """Fit ``names`` within their stated ranges to the claims; returns (values, scores, cost, evaluations).

    Each evaluation measures ``scenarios`` (default: the claims') with the candidate's values.  With
    ``batch`` the candidates that are known together, and the scenarios each needs, run as batches of
    twins of at most ``batch`` members (:func:`measure_many`): with ``updating="immediate"`` the first
    generation (the file's values among it), then each trial's scenarios; with ``"deferred"`` every
    generation.  The batch members equal single runs, so values, scores, cost and evaluations are those
    of the same call without ``batch``, bit for bit.  A candidate measured once is not measured again.
    """
    from scipy.optimize import differential_evolution
    if updating not in UPDATING:
        raise ParameterError(f"--updating = {updating!r}: must be one of {', '.join(UPDATING)}")
    raw = load_yaml(base, ParameterError)
    bounds = [bounds_of(raw, n) for n in names]
    x0 = [float(file_entry(raw, n)["value"]) for n in names]
    # search in [0, 1] per parameter (log where the range spans a decade or more)
    logs = [lo > 0 and hi / lo >= 10 for lo, hi in bounds]

    def to_x(z):
        out = []
        for zi, (lo, hi), lg in zip(z, bounds, logs):
            zi = min(1.0, max(0.0, float(zi)))
            out.append(lo * (hi / lo) ** zi if lg else lo + (hi - lo) * zi)
        return out

    def to_z(x):
        return [math.log(xi / lo) / math.log(hi / lo) if lg else (xi - lo) / (hi - lo)
                for xi, (lo, hi), lg in zip(x, bounds, logs)]
    best = {"cost": math.inf, "x": x0, "scores": None}
    n_eval = [0]
    measured: dict[tuple[str, ...], tuple[float, list[Score]]] = {}   # by the candidate's values (float.hex)
    tmp = tempfile.TemporaryDirectory(prefix="pamtwin-calibrate-")
    heard: set[str] = set()

    def hear(text):
        if note and text not in heard:
            heard.add(text)
            note(text)

    def measure_all(zs):
        """Measure the candidates among ``zs`` not measured yet, together (each its own parameter file)."""
        todo: dict[tuple[str, ...], list[float]] = {}
        for z in zs:
            x = to_x(z)
            key = tuple(v.hex() for v in x)
            if key not in measured:
                todo.setdefault(key, x)
        paths = []
        for i, x in enumerate(todo.values()):
            paths.append(pathlib.Path(tmp.name) / f"p{len(measured) + i}.yaml")
            write_params(with_values(raw, dict(zip(names, x))), paths[-1], "")
        for key, metrics in zip(todo, measure_many(paths, sets, workers, scenarios, batch, hear)):
            sc = score(metrics)
            measured[key] = (cost(sc), sc)

    def objective(z):
        x = to_x(z)
        key = tuple(v.hex() for v in x)
        if key not in measured:
            measure_all([z])
        c, sc = measured[key]
        n_eval[0] += 1
        if c < best["cost"]:
            best.update(cost=c, x=x, scores=sc)
        if progress:
            progress(n_eval[0], best["cost"])
        return c

    def generation(func, zs):
        """The map differential evolution evaluates a generation with: measured together, then taken in order."""
        zs = list(zs)
        if batch is not None:
            measure_all(zs)
        return [func(z) for z in zs]
    try:
        evolve = names and max_evals > 1
        if evolve:
            # a population of 3 per parameter (at least 6), as many generations as the budget allows; the
            # file's values are one member of the first generation, so the fit never ends worse than them
            pop = max(6, 3 * len(names))
            gens = max(1, (max_evals - 1) // pop - 1)
            rng = np.random.default_rng(0)
            init = rng.uniform(0.0, 1.0, (pop, len(names)))
            init[0] = np.clip(to_z(x0), 0.0, 1.0)
        if batch is not None:
            measure_all([to_z(x0)] + (initial_points(init) if evolve else []))
        objective(to_z(x0))
        if evolve:
            differential_evolution(objective, [(0.0, 1.0)] * len(names), maxiter=gens, popsize=pop, init=init,
                                   seed=0, polish=False, tol=0.0, updating=updating,
                                   workers=generation if updating == "deferred" else 1)
    finally:
        tmp.cleanup()
    return dict(zip(names, best["x"])), best["scores"], best["cost"], n_eval[0]


def ablation(base: pathlib.Path, workers: int = 1, sets: Sequence[str] = (),
             progress: Callable[[int], None] | None = None, batch: int | None = None,
             note: Callable[[str], None] | None = None) -> dict[str, list[Score]]:
    """The scoreboard with each non-ideality switched off in turn (and all on); with ``batch``, all the
    parameter sets measured together as batches of twins (:func:`measure_many`), with the same scores."""
    raw = load_yaml(base, ParameterError)
    with tempfile.TemporaryDirectory(prefix="pamtwin-ablation-") as tmp:
        if batch is not None:
            paths = []
            for i, off in enumerate(ABLATION.values()):
                paths.append(pathlib.Path(tmp) / f"p{i}.yaml")
                write_params(with_values(raw, off), paths[-1], "")
            got = measure_many([base] + paths, sets, workers, batch=batch, note=note)
            out = {label: score(m) for label, m in zip(["all on", *ABLATION], got)}
            if progress:
                progress(len(out))
            return out
        out = {"all on": score(measure(base, sets, workers=workers))}
        for label, off in ABLATION.items():
            path = pathlib.Path(tmp) / "p.yaml"
            write_params(with_values(raw, off), path, "")
            out[label] = score(measure(path, sets, workers=workers))
            if progress:
                progress(len(out))
    return out


def ablation_markdown(table: dict[str, list[Score]]) -> str:
    base = {s.number: s for s in table["all on"]}
    lines = ["| switched off | claims held | claims that change (twin value with it off) |", "| --- | --- | --- |"]
    for label, scores in table.items():
        moved = [f"{s.number}: {'holds' if s.holds else 'fails'} ({_fmt(s.twin)} vs {_fmt(base[s.number].twin)})"
                 for s in scores if label != "all on" and (s.holds != base[s.number].holds or
                                                          not np.isclose(s.twin, base[s.number].twin, rtol=0.05,
                                                                         equal_nan=True))]
        lines.append(f"| {label} | {sum(s.holds for s in scores)} | {'; '.join(moved) or '-'} |")
    return "\n".join(lines)
