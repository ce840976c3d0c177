"""A run log at rest: valve saturation and the angle's peak-to-peak between steps (limit-cycle check).

For a step reference, "at rest" is from ``--after`` seconds after each step
to the next step (or the log's end).  With the GPC's reference preview the
arm starts moving ``N Ts`` before a step (N = 300: 0.3 s), so the figures
are given twice: to the next step, and to the preview's start::

    pamtwin run -o run.mcap
    python tools/rest_check.py run.mcap [--after 1.5] [--preview 0.3]

Prints, per window and overall: the share of samples with a valve within
0.01 V of 0 or 10 V, the angle's peak-to-peak (deg), and the mean |error|
over the last 0.5 s (deg).
"""
from __future__ import annotations

import argparse

import numpy as np

from pamtwin.analysis.metrics import compute
from pamtwin.log import read_log


def step_times(t, ref, ang):
    """The steps as ``pamtwin metrics`` finds them."""
    return [st["t_s"] for st in compute(t, np.degrees(ref), np.degrees(ang))["steps"]]


def windows(t, ref, ang, after_s: float, end_early_s: float):
    steps = step_times(t, ref, ang)
    ends = steps[1:] + [float(t[-1]) + 1e-9 + end_early_s]
    return [(a + after_s, b - end_early_s) for a, b in zip(steps, ends) if b - end_early_s > a + after_s]


def rest_figures(path, after_s: float = 1.5, preview_s: float = 0.3) -> dict:
    s = read_log(path).signals
    t, ref, ang = s["t_s"], s["angle_ref_rad"], s["angle_rad"]
    u = np.stack([s["u1_v"], s["u2_v"]])
    out = {}
    for label, early in (("to the next step", 0.0), ("to the preview's start", preview_s)):
        sat, p2p, sse = [], [], []
        for a, b in windows(t, ref, ang, after_s, early):
            m = (t >= a) & (t < b)
            sat.append(np.any((u[:, m] < 0.01) | (u[:, m] > 9.99), axis=0))
            p2p.append(float(np.ptp(np.degrees(ang[m]))))
            w = (t >= b - 0.5) & (t < b)
            sse.append(float(np.mean(np.abs(np.degrees(ang[w] - ref[w])))))
        out[label] = {"saturated_pct": 100.0 * float(np.concatenate(sat).mean()) if sat else float("nan"),
                      "peak_to_peak_deg": max(p2p) if p2p else float("nan"),
                      "steady_error_deg": float(np.mean(sse)) if sse else float("nan")}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--after", type=float, default=1.5)
    ap.add_argument("--preview", type=float, default=0.3)
    a = ap.parse_args()
    for label, f in rest_figures(a.log, a.after, a.preview).items():
        print(f"{label:24s} valves saturated {f['saturated_pct']:.2f} % of the samples, angle peak-to-peak "
              f"{f['peak_to_peak_deg']:.4f} deg, mean |error| over the last 0.5 s {f['steady_error_deg']:.4f} deg")


if __name__ == "__main__":
    main()
