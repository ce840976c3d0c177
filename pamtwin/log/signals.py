"""Signals of a run log: which are present, and one resampler onto other times.

Present
    A field is *absent* where the log lacks it or every sample is NaN
    (JSON ``null``); :func:`finite_signal` returns ``None`` then.
Resampling (:func:`resample`, :func:`resample_signals`)
    Measured signals are interpolated linearly (``numpy.interp``: a NaN
    sample makes its neighbourhood NaN, and times outside the source span
    take the first or last value); commands and references
    (:data:`~pamtwin.log.contract.HOLD_FIELDS`) hold the previous sample, a
    sample applying over ``[t, t + dt)``.  Times within
    :data:`TIME_TOLERANCE_S` (1 ns, the resolution of MCAP's ``log_time``)
    count as equal, so that a destination time that is a sample time up to
    rounding takes that sample.
Gaps
    :func:`gap_mask`: destination times whose linear interpolation of the
    ``gap`` flag is above 0, i.e. at or next to a flagged sample.
"""
from __future__ import annotations

from typing import Collection, Mapping

import numpy as np

from pamtwin.log.contract import HOLD_FIELDS

#: Times this close count as the same time, s (MCAP log_time is in ns).
TIME_TOLERANCE_S = 1e-9


def finite_signal(signals, name: str, complete: bool = False) -> np.ndarray | None:
    """A field's array, or None where it is absent (missing, or all NaN).

    ``signals`` is a mapping of arrays or an object with one as ``.signals`` (a :class:`RunLog`).
    With ``complete=True`` a field with any NaN sample counts as absent too (for inputs that a
    replay needs in every sample)."""
    sig = signals.signals if hasattr(signals, "signals") else signals
    x = sig.get(name)
    if x is None:
        return None
    ok = np.isfinite(x)
    return x if (ok.all() if complete else ok.any()) else None


def hold_index(t_src: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Index of the source sample at or before each destination time (clipped to the source)."""
    return np.clip(np.searchsorted(t_src, t_dst + TIME_TOLERANCE_S, side="right") - 1, 0, len(t_src) - 1)


def resample(t_src: np.ndarray, x: np.ndarray, t_dst: np.ndarray, hold: bool = False) -> np.ndarray:
    """``x`` sampled at ``t_src`` (increasing) onto ``t_dst``: linear, or previous-sample hold."""
    if hold:
        return np.asarray(x)[hold_index(t_src, t_dst)]
    return np.interp(t_dst, t_src, x)


def same_times(t_a: np.ndarray, t_b: np.ndarray) -> bool:
    """Whether two time bases are the same samples (equal length, equal within the tolerance)."""
    return len(t_a) == len(t_b) and bool(np.allclose(t_a, t_b, rtol=0, atol=TIME_TOLERANCE_S))


def resample_signals(signals: Mapping[str, np.ndarray], t_dst: np.ndarray,
                     hold: Collection[str] = HOLD_FIELDS) -> dict[str, np.ndarray]:
    """Every array of ``signals`` (with its times ``t_s``) onto ``t_dst``; ``t_s`` becomes a copy of ``t_dst``.

    Where the two time bases are the same samples the arrays are returned as they are."""
    t = signals["t_s"]
    if same_times(t, t_dst):
        out = dict(signals)
        out["t_s"] = np.array(t_dst, float)
        return out
    idx = hold_index(t, t_dst)
    out = {"t_s": np.array(t_dst, float)}
    for k, x in signals.items():
        if k != "t_s":
            out[k] = np.asarray(x)[idx] if k in hold else np.interp(t_dst, t, x)
    return out


def gap_mask(signals: Mapping[str, np.ndarray], t_dst: np.ndarray, t_src: np.ndarray | None = None) -> np.ndarray:
    """True at the destination times at or next to a sample flagged ``gap`` (all False without the field).

    ``t_src``: the times of ``signals`` where they differ from its ``t_s`` (e.g. shifted by a lag)."""
    g = signals.get("gap")
    if g is None:
        return np.zeros(len(t_dst), bool)
    return resample(signals["t_s"] if t_src is None else t_src, np.nan_to_num(g), t_dst) > 0.0
