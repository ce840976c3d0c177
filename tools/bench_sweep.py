"""Benchmark `pamtwin sweep`: one 32-run sweep on 1 worker process, then on 2 (local Dask cluster).

    python tools/bench_sweep.py [--runs 32] [--duration 8] [--workers 1 2] [--json]

Each run is the closed-loop `square-4bar` scenario (cascade) for DURATION s at
a different payload mass.  Prints, per worker count, the wall time of the
sweep's run phase (first submit to last row written; workers already started
and warmed) and of the whole call (cluster start included), the speed-up of
each against one worker, and the load average before and after (another
process using the CPU disturbs the figures: rerun then).
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from pamtwin.campaigns import load_sweep, run_sweep  # noqa: E402


def spec(runs: int, duration: float):
    return load_sweep({"name": "bench", "base": "square-4bar", "duration_s": duration,
                       "grid": {"payload.mass_kg": {"linspace": [0.0, 3.1, runs]}}})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=32)
    ap.add_argument("--duration", type=float, default=8.0,
                    help="simulated seconds per run (8: nearly the whole square-4bar, a run of realistic length)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    res = {"cpus": os.cpu_count(), "runs": args.runs, "duration_s": args.duration,
           "load_before": os.getloadavg(), "results": []}
    for n in args.workers:
        with tempfile.TemporaryDirectory() as d:
            out = run_sweep(spec(args.runs, args.duration), pathlib.Path(d) / "o", workers=n, progress=False, plots=False)
            assert out.executed == args.runs and out.counts["complete"] == args.runs, out.counts
            res["results"].append({"workers": out.workers, "run_phase_s": out.run_phase_s, "total_s": out.total_s,
                                   "cluster_start_s": out.cluster_start_s, "load_after": os.getloadavg()})
    res["load_after"] = os.getloadavg()
    base = res["results"][0]
    for r in res["results"]:
        r["speedup_run_phase"] = base["run_phase_s"] / r["run_phase_s"]
        r["speedup_total"] = base["total_s"] / r["total_s"]
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"{args.runs} runs of square-4bar ({args.duration:g} s simulated each) on {res['cpus']} CPUs; "
          f"load average before {res['load_before'][0]:.2f}")
    print(f"{'workers':>7} {'run phase (s)':>14} {'total (s)':>10} {'cluster start (s)':>18} {'speed-up':>9} "
          f"{'speed-up total':>15} {'load after':>11}")
    for r in res["results"]:
        print(f"{r['workers']:>7} {r['run_phase_s']:>14.2f} {r['total_s']:>10.2f} {r['cluster_start_s']:>18.2f} "
              f"{r['speedup_run_phase']:>8.2f}x {r['speedup_total']:>14.2f}x {r['load_after'][0]:>11.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
