"""Prescribed signals for scenarios: constant, steps, ramp, chirp, CSV table, mirror.

Each is a pure function of time, built once from a validated mapping.  All
times in seconds; values in the signal's own unit (volts for valves,
degrees for angle references at the config edge).
"""
from __future__ import annotations

import csv
import dataclasses
import math
import pathlib
from typing import Any, Callable

import numpy as np

from pamtwin.config import build, field
from pamtwin.errors import ScenarioError, names_list, short_repr
from pamtwin.units import deg_to_rad

@dataclasses.dataclass(frozen=True)
class Constant:
    value: float = field()


@dataclasses.dataclass(frozen=True)
class Steps:
    times_s: tuple[float, ...] = field("s", doc="strictly increasing; the value holds from each time on")
    values: tuple[float, ...] = field(doc="one per time")


@dataclasses.dataclass(frozen=True)
class Ramp:
    t0_s: float = field("s")
    t1_s: float = field("s", doc="> t0_s")
    v0: float = field()
    v1: float = field()


@dataclasses.dataclass(frozen=True)
class Chirp:
    offset: float = field()
    amplitude: float = field()
    f0_hz: float = field("Hz", lo=0, lo_open=True)
    f1_hz: float = field("Hz", lo=0, lo_open=True)
    t1_s: float = field("s", doc="> t0_s; the offset before t0_s and after t1_s")
    t0_s: float = field("s", default=0.0)


@dataclasses.dataclass(frozen=True)
class Sine:
    offset: float = field()
    amplitude: float = field()
    period_s: float = field("s", lo=0, lo_open=True)
    phase_deg: float = field("deg", default=0.0)


@dataclasses.dataclass(frozen=True)
class Square:
    offset: float = field()
    amplitude: float = field()
    period_s: float = field("s", lo=0, lo_open=True)
    t0_s: float = field("s", default=0.0, doc="first rising edge; the offset before it")


@dataclasses.dataclass(frozen=True)
class Table:
    path: str = field(doc="CSV file, relative to the scenario's folder")
    value_column: str = field()
    time_column: str = field(default="t_s")


@dataclasses.dataclass(frozen=True)
class Mirror:
    of: int = field("-", lo=0, doc="index (0-based) of another valve")
    about: float = field("V", default=5.0)


#: signal ``type`` -> its fields
KINDS = {"constant": Constant, "steps": Steps, "ramp": Ramp, "chirp": Chirp, "sine": Sine, "square": Square,
         "table": Table, "mirror": Mirror}


def _after(t1: float, t0: float, where: str) -> None:
    if t1 <= t0:
        raise ScenarioError(f"{where}.t1_s = {t1}: must be > t0_s = {t0}")


def build_signal(spec: Any, where: str, base_dir: pathlib.Path | None = None) -> Callable[[float], float] | tuple:
    """A function ``f(t_s) -> value`` from a signal mapping (``mirror`` returns a marker tuple)."""
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        spec = {"type": "constant", "value": spec}
    if not isinstance(spec, dict) or "type" not in spec:
        raise ScenarioError(f"{where} = {spec!r}: must be a mapping with 'type' (one of {', '.join(KINDS)})")
    kind = spec["type"]
    if kind not in KINDS:
        raise ScenarioError(f"{where}.type = {kind!r}: must be one of {', '.join(KINDS)}")
    sig = build(KINDS[kind], {k: v for k, v in spec.items() if k != "type"}, where, ScenarioError)
    if isinstance(sig, Constant):
        c = sig.value
        return lambda t: c
    if isinstance(sig, Steps):
        if len(sig.times_s) != len(sig.values) or not sig.times_s:
            raise ScenarioError(f"{where}: times_s and values must be lists of equal, non-zero length")
        ts_a = np.array(sig.times_s)
        vs_a = list(sig.values)
        if np.any(np.diff(ts_a) <= 0):
            raise ScenarioError(f"{where}.times_s = {list(sig.times_s)}: must be strictly increasing")

        def steps(t):
            i = int(np.searchsorted(ts_a, t + 1e-12, side="right")) - 1
            return vs_a[max(i, 0)]
        return steps
    if isinstance(sig, Ramp):
        t0, t1, v0, v1 = sig.t0_s, sig.t1_s, sig.v0, sig.v1
        _after(t1, t0, where)
        return lambda t: v0 if t <= t0 else (v1 if t >= t1 else v0 + (v1 - v0) * (t - t0) / (t1 - t0))
    if isinstance(sig, Chirp):
        off, amp, f0, f1, t0, t1 = sig.offset, sig.amplitude, sig.f0_hz, sig.f1_hz, sig.t0_s, sig.t1_s
        _after(t1, t0, where)
        k = (f1 - f0) / (t1 - t0)

        def chirp(t):
            if t < t0 or t > t1:
                return off
            tau = t - t0
            return off + amp * math.sin(2 * math.pi * (f0 * tau + 0.5 * k * tau * tau))
        return chirp
    if isinstance(sig, Sine):
        off, amp, per = sig.offset, sig.amplitude, sig.period_s
        ph = deg_to_rad(sig.phase_deg)
        return lambda t: off + amp * math.sin(2 * math.pi * t / per + ph)
    if isinstance(sig, Square):
        off, amp, per, t0 = sig.offset, sig.amplitude, sig.period_s, sig.t0_s

        def square(t):
            if t < t0:
                return off
            return off + (amp if ((t - t0) % per) < per / 2 else -amp)
        return square
    if isinstance(sig, Table):
        path = pathlib.Path(sig.path)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            raise ScenarioError(f"{where}.path = {sig.path!r}: file not found")
        tcol, vcol = sig.time_column, sig.value_column
        with open(path, newline="") as fh:
            rd = csv.DictReader(fh)
            for col in (tcol, vcol):
                if rd.fieldnames is None or col not in rd.fieldnames:
                    raise ScenarioError(f"{where}: column {short_repr(col)} not in {path.name} (columns: "
                                        f"{names_list(rd.fieldnames or [])})")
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
    assert isinstance(sig, Mirror)
    return ("mirror", sig.of, sig.about)
