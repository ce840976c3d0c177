"""Tracking metrics from any run log (twin or hardware alike).

Definitions (angles in degrees at the output; computed on the logged
samples, no interpolation beyond linear crossing times):

Steps
    A *step* is a sample ``k`` where the reference jumps by more than
    ``step_threshold_deg`` (0.5 deg) in one sample.  Its *window* runs from
    ``k`` to the next step (or the end of the log).  ``r0``/``r1`` are the
    reference before and after, ``A = r1 - r0``, and ``y`` the angle.  The
    window stops at 90 % of the way to the next step, so that a controller
    with reference preview, which moves ahead of the next step, is not
    counted as unsettled.
Rise time (10-90 %)
    ``t90 - t10``, the first times after the step at which ``y`` crosses
    ``r0 + 0.1 A`` and ``r0 + 0.9 A`` (linear interpolation between samples).
    With reference preview the arm may start before the step; a crossing
    already passed at the step counts as the step time.
Settling time
    Time from the step until ``|y - r1|`` enters and stays within the band
    ``settle_band`` x ``|A|`` (default 5 %) up to the end of the window;
    ``NaN`` if it never stays.
Steady-state error
    Mean of ``|y - r1|`` over the last ``steady_window_s`` (0.5 s) of the
    window (or its last 20 % when shorter).
Overshoot (%)
    ``100 max(sign(A) (y - r1)) / |A|`` over the window, floored at 0.  The
    paper's Table I reports it separately for rising steps (*positive
    overshoot*) and falling steps (*negative overshoot*); so do we.
Tracking error
    ``max |r - y|`` and RMS of ``r - y`` over the whole log after
    ``t_start_s``.
Sine-type references (no steps)
    *Switching instants* are the reference's reversals (sign changes of its
    slope); ``max_error_switching_deg`` is the max ``|r - y|`` within
    ``switch_window_s`` (0.1 s) of one, ``max_error_tracking_deg`` the max
    elsewhere.

Aggregates over steps: rise and settling times and steady-state error are
medians/means over all steps; positive (negative) overshoot is the mean over
rising (falling) steps.

One path from a log to its metrics: :func:`compute` on arrays in degrees;
:func:`signal_metrics` on a log's signals (radians, as logged);
:func:`log_metrics` on a :class:`~pamtwin.log.RunLog` (``pamtwin metrics``);
:func:`step_response_summary`, the subset ``pamtwin compare`` shows side by
side, or None for a log without a reference.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Mapping

import numpy as np

from pamtwin.errors import PamtwinError
from pamtwin.log import RunLog, finite_signal
from pamtwin.log.contract import has_reference
from pamtwin.units import rad_to_deg


@dataclasses.dataclass(frozen=True)
class MetricSettings:
    step_threshold_deg: float = 0.5
    settle_band: float = 0.05
    steady_window_s: float = 0.5
    switch_window_s: float = 0.1
    t_start_s: float = 0.0


def _crossing(t, y, level, sign, k0):
    """First time after index k0 at which sign*(y - level) >= 0, linearly interpolated."""
    d = sign * (y[k0:] - level)
    idx = np.nonzero(d >= 0)[0]
    if idx.size == 0:
        return math.nan
    i = k0 + int(idx[0])
    if i == k0:
        return float(t[i])
    y0, y1 = y[i - 1], y[i]
    frac = (level - y0) / (y1 - y0) if y1 != y0 else 0.0
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def step_metrics(t, r, y, k, k_end, settings: MetricSettings) -> dict:
    """Metrics of one step at sample ``k`` whose window ends before ``k_end`` (degrees, seconds)."""
    r0, r1 = float(r[k - 1]), float(r[k])
    a = r1 - r0
    sgn = 1.0 if a > 0 else -1.0
    tt, yy = t[k:k_end], y[k:k_end]
    t10 = _crossing(t[:k_end], y[:k_end], r0 + 0.1 * a, sgn, k)
    t90 = _crossing(t[:k_end], y[:k_end], r0 + 0.9 * a, sgn, k)
    band = settings.settle_band * abs(a)
    outside = np.nonzero(np.abs(yy - r1) > band)[0]
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == len(yy) - 1:
        settle = math.nan
    else:
        settle = float(tt[outside[-1] + 1] - t[k])
    dur = tt[-1] - tt[0]
    w = settings.steady_window_s if dur > 2 * settings.steady_window_s else 0.2 * dur
    tail = np.abs(yy[tt >= tt[-1] - w] - r1)
    over = max(0.0, float(np.max(sgn * (yy - r1)))) * 100.0 / abs(a)
    return {"t_s": float(t[k]), "from_deg": r0, "to_deg": r1, "rise_time_s": t90 - t10,
            "settling_time_s": settle, "steady_state_error_deg": float(np.mean(tail)), "overshoot_pct": over,
            "direction": "rising" if a > 0 else "falling"}


def compute(t, r_deg, y_deg, settings: MetricSettings | None = None) -> dict:
    """All metrics from time, reference and angle arrays (degrees)."""
    s = settings or MetricSettings()
    t, r, y = (np.asarray(x, float) for x in (t, r_deg, y_deg))
    keep = t >= s.t_start_s
    err = (r - y)[keep]
    out = {"samples": int(len(t)), "duration_s": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
           "max_error_deg": float(np.max(np.abs(err))) if err.size else math.nan,
           "rms_error_deg": float(np.sqrt(np.mean(err ** 2))) if err.size else math.nan,
           "settings": dataclasses.asdict(s)}
    jumps = np.nonzero(np.abs(np.diff(r)) > s.step_threshold_deg)[0] + 1
    jumps = jumps[t[jumps] >= s.t_start_s]
    steps = []
    for n, k in enumerate(jumps):
        k_end = k + int(0.9 * (int(jumps[n + 1]) - k)) if n + 1 < len(jumps) else len(t)
        if k_end - k >= 3:
            steps.append(step_metrics(t, r, y, int(k), k_end, s))
    out["steps"] = steps
    if steps:
        fin = lambda xs: [x for x in xs if math.isfinite(x)]  # noqa: E731
        rise = fin(st["rise_time_s"] for st in steps)
        settle = [st["settling_time_s"] for st in steps]
        out["rise_time_s"] = float(np.median(rise)) if rise else math.nan
        out["settling_time_s"] = float(np.median(settle)) if all(map(math.isfinite, settle)) else math.nan
        out["steady_state_error_deg"] = float(np.mean([st["steady_state_error_deg"] for st in steps]))
        ups = [st["overshoot_pct"] for st in steps if st["direction"] == "rising"]
        downs = [st["overshoot_pct"] for st in steps if st["direction"] == "falling"]
        out["positive_overshoot_pct"] = float(np.mean(ups)) if ups else math.nan
        out["negative_overshoot_pct"] = float(np.mean(downs)) if downs else math.nan
    else:
        dr = np.diff(r)
        sgn = np.sign(dr)
        nz = np.nonzero(sgn)[0]
        rev = [int(nz[i + 1]) for i in range(len(nz) - 1) if sgn[nz[i]] != sgn[nz[i + 1]]]
        if rev:
            near = np.zeros(len(t), bool)
            for k in rev:
                near |= np.abs(t - t[k]) <= s.switch_window_s
            e = np.abs(r - y)
            m_sw = near & keep
            m_tr = ~near & keep
            out["switching_instants"] = len(rev)
            out["max_error_switching_deg"] = float(np.max(e[m_sw])) if m_sw.any() else math.nan
            out["max_error_tracking_deg"] = float(np.max(e[m_tr])) if m_tr.any() else math.nan
    return out


def signal_metrics(signals: Mapping[str, np.ndarray], settings: MetricSettings | None = None) -> dict:
    """Metrics of a log's signals: ``angle_ref_rad`` against ``angle_rad`` over ``t_s`` (radians in, degrees out)."""
    return compute(signals["t_s"], rad_to_deg(signals["angle_ref_rad"]), rad_to_deg(signals["angle_rad"]), settings)


class MetricsError(PamtwinError, ValueError):
    """A log or a setting the metrics cannot be computed from."""


def check_metric_inputs(log: RunLog, settings: MetricSettings) -> None:
    """One line naming the file or the setting, before any computation: the log has a finite angle,
    ``t_start_s`` is a finite time before the log's end."""
    name = getattr(log, "path", None) or "log"
    s = log.signals
    if not math.isfinite(settings.t_start_s):
        raise MetricsError(f"--start = {settings.t_start_s}: must be a finite time in seconds")
    ang = s.get("angle_rad")
    if ang is None or not np.isfinite(ang).any():
        raise MetricsError(f"{name}: no angle_rad samples (a pressure-only recording?): the tracking metrics need "
                           f"the angle; `pamtwin compare` compares pressures")
    t = s["t_s"]
    if not len(t) or settings.t_start_s > t[-1]:
        raise MetricsError(f"--start = {settings.t_start_s:g}: must be before the log's last sample at "
                           f"t = {t[-1] if len(t) else 0:g} s")


def log_metrics(log: RunLog, settings: MetricSettings | None = None) -> dict:
    """Metrics of a run log (its ``angle_ref_rad`` against ``angle_rad``), with its ``source``."""
    check_metric_inputs(log, settings or MetricSettings())
    res = signal_metrics(log.signals, settings)
    res["source"] = log.source
    return res


#: The keys of :func:`step_response_summary` (besides ``steps``, the number of steps), in order.
STEP_SUMMARY_KEYS = ("samples", "duration_s", "max_error_deg", "rms_error_deg", "rise_time_s", "settling_time_s",
                     "steady_state_error_deg", "positive_overshoot_pct", "negative_overshoot_pct",
                     "max_error_switching_deg", "max_error_tracking_deg")


def step_response_summary(signals: Mapping[str, np.ndarray]) -> dict | None:
    """The step-response metrics of a log that ``compare`` shows side by side (:data:`STEP_SUMMARY_KEYS`
    and ``steps``, their number), over the samples with a finite angle; None where the log has no angle
    or no reference (a reference with NaN, or equal to the angle by the contract's fill rule)."""
    ang = finite_signal(signals, "angle_rad")
    ref = signals.get("angle_ref_rad")
    if ang is None or ref is None or not np.isfinite(ref).all() or not has_reference(ref, ang):
        return None
    ok = np.isfinite(ang)
    m = signal_metrics({"t_s": signals["t_s"][ok], "angle_ref_rad": ref[ok], "angle_rad": ang[ok]})
    res = {k: m[k] for k in STEP_SUMMARY_KEYS if k in m}
    res["steps"] = len(m.get("steps", []))
    return res


def format_metrics(m: dict) -> str:
    rows = [("samples", f"{m['samples']}"), ("duration", f"{m['duration_s']:.3f} s"),
            ("max |error|", f"{m['max_error_deg']:.4f} deg"), ("RMS error", f"{m['rms_error_deg']:.4f} deg")]
    for key, label, unit, fmt in (("rise_time_s", "rise time 10-90 %", "s", ".4f"),
                                  ("settling_time_s", f"settling time ({100 * m['settings']['settle_band']:g} % band)", "s", ".4f"),
                                  ("steady_state_error_deg", "steady-state error", "deg", ".4f"),
                                  ("positive_overshoot_pct", "positive overshoot", "%", ".2f"),
                                  ("negative_overshoot_pct", "negative overshoot", "%", ".2f"),
                                  ("max_error_switching_deg", "max error at switching", "deg", ".4f"),
                                  ("max_error_tracking_deg", "max error in tracking", "deg", ".4f")):
        if key in m:
            rows.append((label, f"{m[key]:{fmt}} {unit}"))
    if m.get("steps"):
        rows.append(("steps", f"{len(m['steps'])}"))
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"{a:<{w}}  {b}" for a, b in rows)


def joint_metrics(log: RunLog, t_start_s: float = 0.0, atmospheric_pa: float | None = None) -> dict | None:
    """Per joint and per muscle figures of a log of the contract's version 2 (None where it has none):
    ``joints.<j>``: ``max_abs_error_deg``, ``rms_error_deg``, ``final_error_deg`` (reference - angle, from
    ``t_start_s`` on); ``muscles.<m>``: ``peak_pressure_bar_gauge``, ``valve_saturated_pct`` (within 0.01 V of
    0 or 10 V)."""
    from pamtwin.log.robot import read_robot
    rl = read_robot(log)
    if rl is None:
        return None
    if atmospheric_pa is None:
        atmospheric_pa = float((log.json_meta("params") or {}).get("gas", {}).get("atmospheric_pa", 101325.0))
    out: dict = {"joints": {}, "muscles": {}}
    for name, a in rl.joints.items():
        keep = a["t_s"] >= t_start_s - 1e-12
        e = np.degrees(a["q_ref_rad"][keep] - a["q_rad"][keep])
        e = e[np.isfinite(e)]
        out["joints"][name] = {"max_abs_error_deg": float(np.max(np.abs(e))) if len(e) else math.nan,
                               "rms_error_deg": float(np.sqrt(np.mean(e * e))) if len(e) else math.nan,
                               "final_error_deg": float(e[-1]) if len(e) else math.nan}
    for name, a in rl.muscles.items():
        keep = a["t_s"] >= t_start_s - 1e-12
        p, u = a["p_pa"][keep], a["u_v"][keep]
        u = u[np.isfinite(u)]
        out["muscles"][name] = {
            "peak_pressure_bar_gauge": float((np.nanmax(p) - atmospheric_pa) / 1e5) if len(p) else math.nan,
            "valve_saturated_pct": float(100.0 * np.mean((u <= 0.01) | (u >= 9.99))) if len(u) else math.nan}
    return out


def format_joint_metrics(m: dict) -> str:
    lines = []
    for name, j in m["joints"].items():
        lines.append(f"joint {name:14s} error max {j['max_abs_error_deg']:.3f} deg, rms {j['rms_error_deg']:.3f} deg, "
                     f"final {j['final_error_deg']:.3f} deg")
    for name, mm in m["muscles"].items():
        lines.append(f"muscle {name:13s} peak {mm['peak_pressure_bar_gauge']:.2f} bar gauge, valve saturated "
                     f"{mm['valve_saturated_pct']:.1f} % of samples")
    return "\n".join(lines)
