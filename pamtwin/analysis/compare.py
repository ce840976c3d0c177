"""Compare two run logs (hardware against twin, or any two): errors, fit, step metrics, plots.

Log ``A`` is the measured reference ``y``, log ``B`` the model ``yhat``
(``pamtwin compare HARDWARE.mcap TWIN.mcap``).

Alignment
    Common time base: a uniform grid over the overlap of the two logs'
    time spans at the coarser of their median sample periods; both logs are
    linearly interpolated onto it (when both already share the grid the
    samples are used as they are).  With ``lag=True`` the delay of B behind
    A is estimated by cross-correlation of the mean-removed angle (or the
    first signal both have; the correlation is turned into the
    mean squared difference over each lag's overlap, whose minimum is taken),
    within +/- ``max_lag_s``, refined to a fraction
    of a sample by a parabola through the peak, and B is shifted by it
    before the errors are computed.  Samples flagged ``gap`` in either log
    and samples where either log is NaN are left out.
Per signal (where both logs have it and it is not all NaN)
    ``rmse`` and ``max_error`` in the signal's SI unit (rad, rad/s, Pa, V, N,
    m, N m), and ``fit_pct``, the NRMSE fit of MATLAB System
    Identification's ``compare``: ``100 (1 - ||y - yhat|| / ||y - mean(y)||)``
    (100 = perfect, 0 = no better than the mean of A, negative = worse; NaN,
    JSON ``null``, for a constant ``y`` unless the error is zero, then 100).
Step-response metrics
    :func:`pamtwin.analysis.metrics.step_response_summary` of each log (its
    own reference against its own angle), side by side.

Python: :func:`compare_logs` (logs or paths) returns a :class:`LogComparison`,
:func:`compare_signals` (signal dicts) a :class:`Comparison` with one
:class:`SignalComparison` per compared signal and the common grid as its
:class:`Alignment`; their ``to_json()`` is the JSON below.

JSON (``pamtwin compare --json``)::

    {"a": {"path", "source", "status", "recovered", "samples", "duration_s"},
     "b": {...same...},
     "overlap_s": [t0, t1], "dt_s": float, "samples": int (compared grid samples),
     "excluded_samples": int (gap or NaN), "lag_s": float or null, "lag_applied": bool,
     "lag_at_limit": bool (the lag estimate hit +/- max_lag_s: no good match),
     "signals": {NAME: {"field", "unit", "rmse", "max_error", "fit_pct", "mean_a", "mean_b", "samples"}},
     "skipped": {NAME: "why"},
     "metrics": {"a": {...}, "b": {...}}   (step-response metrics, degrees and seconds),
     "tolerances": [{"signal", "metric", "op", "limit", "value", "pass"}],
     "pass": bool, "wall_s": float}

Signal names: ``angle``, ``velocity``, ``p1``, ``p2``, ``u1``, ``u2``,
``f1``, ``f2``, ``s1``, ``s2``, ``tau_ext``.

Tolerances (``--tolerance``) gate a CI job: exit 1 if any fails.
``NAME=VALUE`` means RMSE <= VALUE (SI unit); ``NAME=rmse<V``,
``NAME=max<V`` and ``NAME=fit>V`` (percent) say which (quote them in a
shell, or write the shell-safe ``fit:95``, ``rmse:0.01``, ``max:0.05``);
``all=fit>95`` applies to every compared signal.  Limits are inclusive
(``<`` means <=, ``>`` means >=).  A tolerance on a signal one of the logs
lacks fails.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib
import re
import time
from typing import Mapping

import numpy as np

from pamtwin.analysis.metrics import STEP_SUMMARY_KEYS, step_response_summary
from pamtwin.config import nearest, parse_key_value
from pamtwin.errors import PamtwinError
from pamtwin.log import RunLog, finite_signal, gap_mask, read_log, resample, same_times
from pamtwin.outputs import save_figure
from pamtwin.units import pa_to_bar, rad_to_deg

SIGNALS: dict[str, tuple[str, str]] = {
    "angle": ("angle_rad", "rad"), "velocity": ("velocity_rad_s", "rad/s"),
    "p1": ("p1_pa", "Pa"), "p2": ("p2_pa", "Pa"), "u1": ("u1_v", "V"), "u2": ("u2_v", "V"),
    "f1": ("f1_n", "N"), "f2": ("f2_n", "N"), "s1": ("s1_m", "m"), "s2": ("s2_m", "m"),
    "tau_ext": ("tau_ext_nm", "N m"),
}


#: The per-joint and per-muscle signals of the log contract's version 2 (:mod:`pamtwin.log.robot`),
#: compared as ``<joint>.<name>`` and ``<muscle>.<name>``: short name -> (field, unit).
JOINT_SIGNALS = {"q": ("q_rad", "rad"), "qd": ("qd_rad_s", "rad/s")}
MUSCLE_SIGNALS = {"p": ("p_pa", "Pa"), "p_sensed": ("p_sensed_pa", "Pa"), "u": ("u_v", "V"), "f": ("f_n", "N"),
                  "s": ("s_m", "m")}


#: The v2 signals of a one-joint, two-muscle robot: no more than ``/pam/sample`` holds.
SIGNALS_OF_ONE_JOINT = 2 + 2 * 5


def robot_signals(log: RunLog) -> tuple[dict[str, np.ndarray], dict[str, tuple[str, str]]] | None:
    """A log's v2 topics as one signal dict (``t_s`` and ``<joint>.q``, ``<muscle>.p``, ...) with its table
    (name -> (field in the dict, unit)), or None where it has none."""
    from pamtwin.log.robot import read_robot
    rl = read_robot(log)
    if rl is None or not rl.joints:
        return None
    first = next(iter(rl.joints.values()))
    sig, table = {"t_s": first["t_s"]}, {}
    for group, names in ((rl.joints, JOINT_SIGNALS), (rl.muscles, MUSCLE_SIGNALS)):
        for who, arrays in group.items():
            if len(arrays["t_s"]) != len(sig["t_s"]):
                continue
            for short, (fld, unit) in names.items():
                key = f"{who}.{short}"
                sig[key], table[key] = arrays[fld], (key, unit)
    return sig, table


def _v2_name(name: str) -> bool:
    who, _, short = name.rpartition(".")
    return bool(who) and (short in JOINT_SIGNALS or short in MUSCLE_SIGNALS)


class CompareError(PamtwinError, ValueError):
    """Bad compare input (tolerance syntax, no overlap)."""


def fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    """NRMSE fit, %, as MATLAB's ``compare``: ``100 (1 - ||y - yhat|| / ||y - mean(y)||)``."""
    y, yhat = np.asarray(y, float), np.asarray(yhat, float)
    if y.size == 0:
        return math.nan
    num = float(np.linalg.norm(y - yhat))
    den = float(np.linalg.norm(y - np.mean(y)))
    tiny = 1e-12 * max(1.0, float(np.max(np.abs(y)))) * math.sqrt(y.size)
    if den <= tiny:
        return 100.0 if num <= tiny else math.nan
    return 100.0 * (1.0 - num / den)


def _median_dt(t):
    return float(np.median(np.diff(t))) if len(t) > 1 else math.nan


def estimate_lag(t: np.ndarray, y: np.ndarray, yhat: np.ndarray, max_lag_s: float) -> float:
    """Delay of ``yhat`` behind ``y`` (s, > 0 = yhat late) on a uniform grid ``t``, by cross-correlation."""
    dt = _median_dt(t)
    a = np.nan_to_num(y - np.nanmean(y))
    b = np.nan_to_num(yhat - np.nanmean(yhat))
    n = len(a)
    m = int(min(max(1, round(max_lag_s / dt)), n - 1))
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    xc = np.fft.irfft(np.conj(np.fft.rfft(a, nfft)) * np.fft.rfft(b, nfft), nfft)
    # the cross-correlation xc(l) = sum a[i] b[i+l] turned into the mean squared difference over
    # each lag's overlap (with the overlap's energies from cumulative sums): its minimum is the
    # lag at which B best matches A, free of the bias that a plain correlation peak has toward 0
    ca = np.concatenate([[0.0], np.cumsum(a * a)])
    cb = np.concatenate([[0.0], np.cumsum(b * b)])
    lags = np.arange(-m, m + 1)
    lo_a, hi_a = np.maximum(0, -lags), np.minimum(n, n - lags)
    ea = ca[hi_a] - ca[lo_a]
    eb = cb[hi_a + lags] - cb[lo_a + lags]
    cnt = hi_a - lo_a
    mse = (ea + eb - 2.0 * xc[lags % nfft]) / cnt
    k = int(np.argmin(mse))
    best = int(lags[k])
    if 0 < k < len(lags) - 1:
        y0, y1, y2 = mse[k - 1], mse[k], mse[k + 1]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den > 0 else 0.0
    else:
        frac = 0.0
    return float((best + frac) * dt)


@dataclasses.dataclass(frozen=True)
class Alignment:
    """The common time base of two logs: ``grid`` over their overlap, B's times shifted by the lag."""
    grid: np.ndarray    # common times, s
    t_a: np.ndarray     # A's sample times, s
    t_b: np.ndarray     # B's sample times minus the lag, s
    mask: np.ndarray    # True on the grid where neither log is flagged gap
    dt_s: float         # grid period, s
    same: bool          # both logs already on the grid: their samples are used as they are

    def on_a(self, x: np.ndarray) -> np.ndarray:
        """A signal of A on the grid (linear interpolation)."""
        return x if self.same else resample(self.t_a, x, self.grid)

    def on_b(self, x: np.ndarray) -> np.ndarray:
        """A signal of B on the grid (linear interpolation, after the lag shift)."""
        return x if self.same else resample(self.t_b, x, self.grid)


def align(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray], lag_s: float = 0.0) -> Alignment:
    """The common grid over the overlap of ``a`` and ``b`` (B shifted earlier by ``lag_s``) at the coarser
    of their median periods; where both share their samples (and no lag), those samples are the grid."""
    ta, tb = a["t_s"], b["t_s"] - lag_s
    t0, t1 = max(ta[0], tb[0]), min(ta[-1], tb[-1])
    if not t1 > t0:
        raise CompareError(f"the logs do not overlap in time (A: {ta[0]:.6g}-{ta[-1]:.6g} s, "
                           f"B: {tb[0]:.6g}-{tb[-1]:.6g} s{', after the lag shift' if lag_s else ''})")
    dt = max(_median_dt(ta), _median_dt(tb))
    same = lag_s == 0.0 and same_times(ta, tb)
    if same:
        grid = ta
    else:
        n = int(math.floor((t1 - t0) / dt + 1e-9)) + 1
        grid = t0 + np.arange(n) * dt
    mask = ~(gap_mask(a, grid, ta) | gap_mask(b, grid, tb))
    return Alignment(grid, ta, tb, mask, dt, same)


@dataclasses.dataclass(frozen=True)
class SignalComparison:
    """Errors of one signal, B against A, over the grid samples both have (SI unit of the signal)."""
    field: str
    unit: str
    rmse: float
    max_error: float
    fit_pct: float
    mean_a: float
    mean_b: float
    samples: int


@dataclasses.dataclass
class Comparison:
    """Errors between two sets of signals on their common grid (see the module docstring)."""
    overlap_s: list[float]
    dt_s: float
    samples: int
    lag_s: float | None
    lag_applied: bool
    lag_at_limit: bool
    signals: dict[str, SignalComparison]
    skipped: dict[str, str]
    excluded_samples: int
    alignment: Alignment = dataclasses.field(repr=False, compare=False)

    def to_json(self) -> dict:
        return {"overlap_s": list(self.overlap_s), "dt_s": self.dt_s, "samples": self.samples, "lag_s": self.lag_s,
                "lag_applied": self.lag_applied, "lag_at_limit": self.lag_at_limit,
                "signals": {k: dataclasses.asdict(v) for k, v in self.signals.items()},
                "skipped": dict(self.skipped), "excluded_samples": self.excluded_samples}


def compare_signals(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray], lag: bool = False,
                    max_lag_s: float = 1.0, names=None, table: Mapping[str, tuple[str, str]] | None = None) -> Comparison:
    """Errors between two signal dicts (``RunLog.signals``-like: ``t_s`` and fields); ``table``: name ->
    (field, unit) of the signals compared (default :data:`SIGNALS`)."""
    lag_s = None
    lag_at_limit = False
    table = SIGNALS if table is None else table
    names = list(names or table)
    if lag:
        al = align(a, b)
        lag_sig = next((table[n][0] for n in [n for n in ["angle"] if n in table] + names
                        if finite_signal(a, table[n][0]) is not None
                        and finite_signal(b, table[n][0]) is not None), None)
        if lag_sig is not None:
            ya, yb = al.on_a(a[lag_sig]), al.on_b(b[lag_sig])
            lim = min(max_lag_s, 0.25 * (al.grid[-1] - al.grid[0]))
            lag_s = estimate_lag(al.grid, ya, yb, lim)
            lag_at_limit = abs(lag_s) >= lim - 1.5 * _median_dt(al.grid)
        else:
            lag_s = 0.0
    al = align(a, b, lag_s or 0.0)
    rows: dict[str, SignalComparison] = {}
    skipped: dict[str, str] = {}
    excluded = ~al.mask
    for name in names:
        fld, unit = table[name]
        xa, xb = finite_signal(a, fld), finite_signal(b, fld)
        if xa is None or xb is None:
            who = " and ".join(w for w, x in (("A", xa), ("B", xb)) if x is None)
            skipped[name] = f"not in {who}"
            continue
        ya, yb = al.on_a(xa), al.on_b(xb)
        ok = al.mask & np.isfinite(ya) & np.isfinite(yb)
        excluded |= ~(np.isfinite(ya) & np.isfinite(yb))
        if ok.sum() < 2:
            skipped[name] = "fewer than 2 comparable samples"
            continue
        e = yb[ok] - ya[ok]
        rows[name] = SignalComparison(fld, unit, float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e))),
                                      fit_percent(ya[ok], yb[ok]), float(np.mean(ya[ok])), float(np.mean(yb[ok])),
                                      int(ok.sum()))
    return Comparison([float(al.grid[0]), float(al.grid[-1])], al.dt_s, int(len(al.grid)), lag_s, bool(lag),
                      bool(lag_at_limit), rows, skipped, int(excluded.sum()), al)


@dataclasses.dataclass(frozen=True)
class LogInfo:
    """What a comparison says about each log."""
    path: str
    source: str
    status: str
    recovered: bool
    samples: int
    duration_s: float

    @classmethod
    def of(cls, log: RunLog) -> "LogInfo":
        t = log.signals["t_s"]
        return cls(str(log.path), log.source, log.status, bool(log.recovered), len(log),
                   float(t[-1] - t[0]) if len(t) > 1 else 0.0)


@dataclasses.dataclass(frozen=True)
class Tolerance:
    signal: str
    metric: str  # rmse | max | fit
    op: str      # "<" or ">"
    limit: float

    def text(self) -> str:
        return f"{self.signal}={self.metric}{self.op}{self.limit:g}"


_TOL = re.compile(r"^\s*(rmse|max|fit)\s*(<=|<|>=|>|:)\s*([-+0-9.eE]+)\s*%?\s*$")


def parse_tolerance(text: str) -> Tolerance:
    """``angle=0.01`` (RMSE <= 0.01 rad), ``p1=rmse<5000``, ``angle=max<0.05``, ``angle=fit>95``, ``all=fit>95``."""
    name, spec = parse_key_value(text, "--tolerance", CompareError, "SIGNAL=VALUE or SIGNAL=fit>PCT",
                                 f" (signals: {', '.join(SIGNALS)}, all)")
    if name not in SIGNALS and name != "all" and not _v2_name(name):
        raise CompareError(f"--tolerance {text!r}: unknown signal {name!r}{nearest(name, list(SIGNALS) + ['all'])}")
    try:
        return Tolerance(name, "rmse", "<", _pos(float(spec), text))
    except ValueError:
        pass
    m = _TOL.match(spec)
    if not m:
        raise CompareError(f"--tolerance {text!r}: the value must be a number (RMSE, SI unit), rmse<V, max<V or fit>PCT")
    metric, op, val = m.group(1), m.group(2)[0], float(m.group(3))
    if op == ":":  # shell-safe spelling: fit:95, rmse:0.01, max:0.05
        op = ">" if metric == "fit" else "<"
    if (metric == "fit") != (op == ">"):
        raise CompareError(f"--tolerance {text!r}: use fit>PCT, rmse<V and max<V")
    return Tolerance(name, metric, op, val if metric == "fit" else _pos(val, text))


def _pos(v, text):
    if not (v >= 0 and math.isfinite(v)):
        raise CompareError(f"--tolerance {text!r}: the limit must be a finite number >= 0")
    return v


@dataclasses.dataclass(frozen=True)
class ToleranceCheck:
    """One tolerance on one signal: its value (None where the signal was not compared) and the verdict."""
    signal: str
    metric: str
    op: str
    limit: float
    value: float | None
    passed: bool
    why: str | None = None  # why the signal was not compared

    def to_json(self) -> dict:
        out = {"signal": self.signal, "metric": self.metric, "op": self.op, "limit": self.limit,
               "value": self.value, "pass": self.passed}
        if self.why is not None:
            out["why"] = self.why
        return out


_TOLERANCE_METRIC = {"rmse": "rmse", "max": "max_error", "fit": "fit_pct"}


def check(result: Comparison, tolerances) -> list[ToleranceCheck]:
    """Each tolerance against the comparison (``all`` expands to every compared signal)."""
    rows = []
    for tol in tolerances:
        names = list(result.signals) if tol.signal == "all" else [tol.signal]
        for name in names:
            s = result.signals.get(name)
            val = getattr(s, _TOLERANCE_METRIC[tol.metric]) if s else math.nan
            if not math.isfinite(val):
                ok = False
            else:
                ok = val <= tol.limit if tol.op == "<" else val >= tol.limit
            rows.append(ToleranceCheck(name, tol.metric, tol.op, tol.limit, val if s else None, bool(ok),
                                       None if s else result.skipped.get(name, "not compared")))
    return rows


@dataclasses.dataclass
class LogComparison:
    """:func:`compare_logs`' result: both logs, the signal comparison, step metrics and tolerances."""
    a: LogInfo
    b: LogInfo
    comparison: Comparison
    metrics: dict[str, dict | None]     # {"a": ..., "b": ...}: step_response_summary of each log
    tolerances: list[ToleranceCheck]
    passed: bool
    wall_s: float = math.nan
    plots: list[str] | None = None

    def to_json(self) -> dict:
        out = {"a": dataclasses.asdict(self.a), "b": dataclasses.asdict(self.b), **self.comparison.to_json(),
               "metrics": dict(self.metrics), "tolerances": [t.to_json() for t in self.tolerances],
               "pass": self.passed}
        if self.plots is not None:
            out["plots"] = list(self.plots)
        out["wall_s"] = self.wall_s
        return out


def compare_logs(a: RunLog | str | pathlib.Path, b: RunLog | str | pathlib.Path, lag: bool = False,
                 max_lag_s: float = 1.0, tolerances=(), plot_dir=None) -> LogComparison:
    """Compare run logs ``a`` (measured) and ``b`` (model), each a :class:`RunLog` or a path;
    see the module docstring for the result."""
    w0 = time.perf_counter()
    a = a if isinstance(a, RunLog) else read_log(a)
    b = b if isinstance(b, RunLog) else read_log(b)
    sig_a, sig_b, table = a.signals, b.signals, SIGNALS
    ra, rb = robot_signals(a), robot_signals(b)
    if ra is not None and rb is not None and len(rb[1]) > SIGNALS_OF_ONE_JOINT:
        # a robot of many joints or muscles: every joint and muscle by name, from the v2 topics
        sig_a, sig_b = ra[0], rb[0]
        table = {k: v for k, v in ra[1].items() if k in rb[1]}
        if not table:
            raise CompareError(f"{getattr(a, 'path', 'A')} and {getattr(b, 'path', 'B')}: no joint or muscle in "
                               f"common (logs of two different robots?): nothing to compare")
    cmp = compare_signals(sig_a, sig_b, lag=lag, max_lag_s=max_lag_s, table=table)
    checks = check(cmp, tolerances)
    one_joint = table is SIGNALS     # a robot's step metrics are its task's (pamtwin metrics), not one angle's
    res = LogComparison(LogInfo.of(a), LogInfo.of(b), cmp,
                        {"a": step_response_summary(a.signals) if one_joint else None,
                         "b": step_response_summary(b.signals) if one_joint else None},
                        checks, all(r.passed for r in checks))
    if plot_dir is not None:
        res.plots = [str(p) for p in plot_compare(a, b, cmp, plot_dir, signals=(sig_a, sig_b, table))]
    res.wall_s = time.perf_counter() - w0
    return res


_DISPLAY = {"rad": (rad_to_deg, "deg"), "rad/s": (rad_to_deg, "deg/s"), "Pa": (pa_to_bar, "bar abs"),
            "m": (lambda x: x * 1e3, "mm")}


def plot_compare(a: RunLog, b: RunLog, res: Comparison, plot_dir, max_points: int = 4000,
                 signals=None) -> list[pathlib.Path]:
    """One PNG per compared signal: both logs overlaid, the difference B - A underneath.

    ``signals``: (A's signals, B's, table) where they are not the logs' ``/pam/sample`` ones."""
    sig_a, sig_b, table = signals or (a.signals, b.signals, SIGNALS)
    from pamtwin.analysis.plots import pyplot  # matplotlib only where a plot is drawn
    plt = pyplot()
    plot_dir = pathlib.Path(plot_dir)
    plot_dir.mkdir(parents=True, exist_ok=True)
    al = res.alignment
    t, mask = al.grid, al.mask
    stride = max(1, len(t) // max_points)
    paths = []
    for name, s in res.signals.items():
        fld, unit = table[name]
        conv, dunit = _DISPLAY.get(unit, (lambda x: x, unit))
        ya, yb = conv(al.on_a(sig_a[fld])), conv(al.on_b(sig_b[fld]))
        ya, yb = np.where(mask, ya, np.nan), np.where(mask, yb, np.nan)
        tt = t[::stride]
        fig, ax = plt.subplots(2, 1, figsize=(8, 4.6), sharex=True, constrained_layout=True,
                               gridspec_kw={"height_ratios": [2.2, 1]})
        ax[0].plot(tt, ya[::stride], lw=1.2, color="0.15", label=f"A: {a.path.name}")
        ax[0].plot(tt, yb[::stride], lw=1.0, color="C1", label=f"B: {b.path.name}")
        ax[0].set_ylabel(f"{name} ({dunit})")
        ax[0].legend(loc="best", frameon=False, fontsize=8)
        ax[0].set_title(f"{name}: fit {s.fit_pct:.1f} %, RMSE {s.rmse:.4g} {unit}", fontsize=10)
        ax[1].plot(tt, (yb - ya)[::stride], lw=0.8, color="C3")
        ax[1].axhline(0, color="0.6", lw=0.6)
        ax[1].set_ylabel(f"B - A ({dunit})")
        ax[1].set_xlabel("time (s)")
        p = plot_dir / f"compare_{name}.png"
        save_figure(fig, p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths


def format_result(res: LogComparison) -> str:
    c = res.comparison
    lines = [f"A: {res.a.path} ({res.a.source or '?'}, {res.a.samples} samples)",
             f"B: {res.b.path} ({res.b.source or '?'}, {res.b.samples} samples)",
             f"overlap {c.overlap_s[0]:.4f}-{c.overlap_s[1]:.4f} s at dt {c.dt_s:.4g} s, "
             f"{c.samples} samples ({c.excluded_samples} left out: gap or NaN)"]
    if c.lag_s is not None:
        lines.append(f"lag of B behind A: {c.lag_s * 1e3:.2f} ms (applied)"
                     + ("; at the search limit (--max-lag): the signals may not match at any lag"
                        if c.lag_at_limit else ""))
    w = max([9] + [len(n) for n in c.signals] + [len(n) for n in c.skipped])
    lines.append(f"{'signal':{w}s} {'unit':6s} {'RMSE':>11s} {'max |err|':>11s} {'fit %':>8s}")
    for name, s in c.signals.items():
        fit = "n/a" if not math.isfinite(s.fit_pct) else f"{s.fit_pct:.2f}"
        lines.append(f"{name:{w}s} {s.unit:6s} {s.rmse:11.4g} {s.max_error:11.4g} {fit:>8s}")
    for name, why in c.skipped.items():
        lines.append(f"{name:{w}s} skipped: {why}")
    ma, mb = res.metrics["a"], res.metrics["b"]
    if ma and mb:
        lines.append(f"{'step metrics':24s} {'A':>12s} {'B':>12s}")
        for k in STEP_SUMMARY_KEYS[2:] + ("steps",):
            if k in ma or k in mb:
                fa, fb = ma.get(k, math.nan), mb.get(k, math.nan)
                lines.append(f"{k:24s} {fa:12.4g} {fb:12.4g}")
    for r in res.tolerances:
        v = "missing" if r.value is None else f"{r.value:.4g}"
        lines.append(f"tolerance {r.signal}: {r.metric} {r.op} {r.limit:g}: {v} -> "
                     f"{'pass' if r.passed else 'FAIL'}")
    if res.tolerances:
        lines.append("PASS" if res.passed else "FAIL")
    return "\n".join(lines)
