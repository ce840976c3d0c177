"""Prescribed signals for scenarios: constant, steps, ramp, chirp, CSV table, mirror.

Each is a pure function of time, built once from a validated mapping.  All
times in seconds; values in the signal's own unit (volts for valves,
degrees for angle references at the config edge).
"""
from __future__ import annotations

import csv
import math
import pathlib
from typing import Any, Callable

import numpy as np

from pamtwin.errors import ScenarioError

KINDS = ("constant", "steps", "ramp", "chirp", "sine", "square", "table", "mirror")
_KEYS = {
    "constant": {"value"},
    "steps": {"times_s", "values"},
    "ramp": {"t0_s", "t1_s", "v0", "v1"},
    "chirp": {"offset", "amplitude", "f0_hz", "f1_hz", "t0_s", "t1_s"},
    "sine": {"offset", "amplitude", "period_s", "phase_deg"},
    "square": {"offset", "amplitude", "period_s", "t0_s"},
    "table": {"path", "time_column", "value_column"},
    "mirror": {"of", "about"},
}
_OPTIONAL = {"chirp": {"t0_s"}, "sine": {"phase_deg"}, "square": {"t0_s"}, "mirror": {"about"},
             "table": {"time_column"}}


def _num(spec, key, where, lo=None, positive=False):
    v = spec[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(f"{where}.{key} = {v!r}: must be a finite number")
    if positive and v <= 0:
        raise ScenarioError(f"{where}.{key} = {v!r}: must be > 0")
    if lo is not None and v < lo:
        raise ScenarioError(f"{where}.{key} = {v!r}: must be >= {lo}")
    return float(v)


def build_signal(spec: Any, where: str, base_dir: pathlib.Path | None = None) -> Callable[[float], float] | tuple:
    """A function ``f(t_s) -> value`` from a signal mapping (``mirror`` returns a marker tuple)."""
    from pamtwin.config import nearest
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        spec = {"type": "constant", "value": spec}
    if not isinstance(spec, dict) or "type" not in spec:
        raise ScenarioError(f"{where} = {spec!r}: must be a mapping with 'type' (one of {', '.join(KINDS)})")
    kind = spec["type"]
    if kind not in KINDS:
        raise ScenarioError(f"{where}.type = {kind!r}: must be one of {', '.join(KINDS)}")
    allowed = _KEYS[kind] | {"type"}
    for k in spec:
        if k not in allowed:
            raise ScenarioError(f"{where}.{k}: unknown key for a {kind} signal{nearest(k, allowed)}")
    for k in _KEYS[kind] - _OPTIONAL.get(kind, set()):
        if k not in spec:
            raise ScenarioError(f"{where}.{k}: required key of a {kind} signal is missing")
    if kind == "constant":
        c = _num(spec, "value", where)
        return lambda t: c
    if kind == "steps":
        ts, vs = spec["times_s"], spec["values"]
        if not isinstance(ts, list) or not isinstance(vs, list) or len(ts) != len(vs) or not ts:
            raise ScenarioError(f"{where}: times_s and values must be lists of equal, non-zero length")
        ts_a = np.array([_num({"t": x}, "t", f"{where}.times_s") for x in ts])
        vs_a = [_num({"v": x}, "v", f"{where}.values") for x in vs]
        if np.any(np.diff(ts_a) <= 0):
            raise ScenarioError(f"{where}.times_s = {ts}: must be strictly increasing")

        def steps(t):
            i = int(np.searchsorted(ts_a, t + 1e-12, side="right")) - 1
            return vs_a[max(i, 0)]
        return steps
    if kind == "ramp":
        t0, t1, v0, v1 = (_num(spec, k, where) for k in ("t0_s", "t1_s", "v0", "v1"))
        if t1 <= t0:
            raise ScenarioError(f"{where}.t1_s = {t1}: must be > t0_s = {t0}")
        return lambda t: v0 if t <= t0 else (v1 if t >= t1 else v0 + (v1 - v0) * (t - t0) / (t1 - t0))
    if kind == "chirp":
        off, amp = _num(spec, "offset", where), _num(spec, "amplitude", where)
        f0, f1 = _num(spec, "f0_hz", where, positive=True), _num(spec, "f1_hz", where, positive=True)
        t0 = _num(spec, "t0_s", where) if "t0_s" in spec else 0.0
        t1 = _num(spec, "t1_s", where)
        if t1 <= t0:
            raise ScenarioError(f"{where}.t1_s = {t1}: must be > t0_s = {t0}")
        k = (f1 - f0) / (t1 - t0)

        def chirp(t):
            if t < t0 or t > t1:
                return off
            tau = t - t0
            return off + amp * math.sin(2 * math.pi * (f0 * tau + 0.5 * k * tau * tau))
        return chirp
    if kind == "sine":
        off, amp = _num(spec, "offset", where), _num(spec, "amplitude", where)
        per = _num(spec, "period_s", where, positive=True)
        ph = math.radians(_num(spec, "phase_deg", where)) if "phase_deg" in spec else 0.0
        return lambda t: off + amp * math.sin(2 * math.pi * t / per + ph)
    if kind == "square":
        off, amp = _num(spec, "offset", where), _num(spec, "amplitude", where)
        per = _num(spec, "period_s", where, positive=True)
        t0 = _num(spec, "t0_s", where) if "t0_s" in spec else 0.0

        def square(t):
            if t < t0:
                return off
            return off + (amp if ((t - t0) % per) < per / 2 else -amp)
        return square
    if kind == "table":
        path = pathlib.Path(str(spec["path"]))
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            raise ScenarioError(f"{where}.path = {str(spec['path'])!r}: file not found")
        tcol = spec.get("time_column", "t_s")
        vcol = spec["value_column"]
        with open(path, newline="") as fh:
            rd = csv.DictReader(fh)
            for col in (tcol, vcol):
                if rd.fieldnames is None or col not in rd.fieldnames:
                    raise ScenarioError(f"{where}: column {col!r} not in {path.name} (columns: {rd.fieldnames})")
            ts, vs = [], []
            for row_no, row in enumerate(rd, start=2):
                try:
                    ts.append(float(row[tcol]))
                    vs.append(float(row[vcol]))
                except (TypeError, ValueError):
                    raise ScenarioError(f"{path.name} row {row_no}: non-numeric value in {tcol!r} or {vcol!r}") from None
        if len(ts) < 2 or np.any(np.diff(ts) <= 0):
            raise ScenarioError(f"{path.name}: column {tcol!r} must hold at least 2 strictly increasing times")
        ta, va = np.array(ts), np.array(vs)
        return lambda t: float(np.interp(t, ta, va))
    if kind == "mirror":
        of = spec["of"]
        if isinstance(of, bool) or not isinstance(of, int) or of < 0:
            raise ScenarioError(f"{where}.of = {of!r}: must be the index (0-based) of another valve")
        about = _num(spec, "about", where) if "about" in spec else 5.0
        return ("mirror", of, about)
    raise ScenarioError(f"{where}.type = {kind!r}: not handled")  # pragma: no cover
