"""The fastest Adept cycle each controller holds with a placement error under 1 mm: ``python tools/delta_study.py``.

For each controller (the per-axis cascade, the PID baseline) and payload
(0 and 0.5 kg), the Adept cycle (2 cycles, 35 ms dwells) runs at cycle times
from slow to fast; the fastest time whose every placement error (at the end
of each dwell) is under 1 mm is reported with the run's metrics.  Prints one
JSON line per run and a table at the end (docs/delta.md quotes it).
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from pamtwin.robot.run import run_robot_scenario
from pamtwin.robots.delta.scenario import delta_scenario_from_dict

TIMES = (1.0, 0.8, 0.7, 0.6, 0.55, 0.5, 0.45, 0.4, 0.35, 0.3)
LIMIT_MM = 1.0


def run_cycle(controller: str, payload_kg: float, cycle_time_s: float, cycles: int = 2, carry: bool = False,
              **ctrl) -> dict:
    sc = delta_scenario_from_dict({"name": f"adept-{controller}-{payload_kg}-{cycle_time_s}", "robot": "delta",
                                   "payload_kg": payload_kg, "carry": carry,
                                   "trajectory": {"type": "adept", "cycle_time_s": cycle_time_s, "cycles": cycles},
                                   "controller": {"type": controller, **ctrl}})
    try:
        s = run_robot_scenario(sc, None, progress=False).summary
    except Exception as exc:    # a diverged run counts as a failed cycle time
        return {"controller": controller, "payload_kg": payload_kg, "cycle_time_s": cycle_time_s,
                "placement_error_max_mm": math.inf, "error": str(exc)}
    keep = ("path_error_rms_mm", "path_error_max_mm", "placement_error_max_mm", "settling_max_s",
            "peak_pressure_bar_gauge", "valve_saturation", "closure_max_mm", "tilt_max_deg", "real_time_factor",
            "controller_us_per_step")
    return {"controller": controller, "payload_kg": payload_kg, "cycle_time_s": cycle_time_s,
            **{k: s[k] for k in keep}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--times", type=float, nargs="*", default=TIMES)
    ap.add_argument("--controllers", nargs="*", default=["cascade", "pid-cascade"])
    ap.add_argument("--payloads", type=float, nargs="*", default=[0.0, 0.5])
    ap.add_argument("--carry", action="store_true", help="the payload is a part picked and placed (scenario carry)")
    args = ap.parse_args(argv)
    best = {}
    for c in args.controllers:
        for m in args.payloads:
            for t in sorted(args.times, reverse=True):
                r = run_cycle(c, m, t, carry=args.carry)
                print(json.dumps(r), flush=True)
                if r["placement_error_max_mm"] < LIMIT_MM:
                    best[(c, m)] = r
                else:
                    break      # slower times held; the first failure ends the search
    print("\n| controller | payload (kg) | fastest cycle (s) | placement max (mm) | path error rms / max (mm) | "
          "settling max (s) | peak pressure (bar g) | valve saturation max (%) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for (c, m), r in best.items():
        print(f"| {c} | {m} | {r['cycle_time_s']} | {r['placement_error_max_mm']:.2f} | "
              f"{r['path_error_rms_mm']:.1f} / {r['path_error_max_mm']:.1f} | {r['settling_max_s']:.3f} | "
              f"{max(r['peak_pressure_bar_gauge']):.2f} | {100 * max(r['valve_saturation']):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
