"""Subcommand `sweep` (see pamtwin.cli): parameter sweeps and Monte-Carlo campaigns on Dask."""
from __future__ import annotations

import json
import signal
import sys

from pamtwin.cli.signals import ignore_further_interrupts


def _cmd_sweep(args) -> int:
    from pamtwin.campaigns import load_sweep, run_sweep   # numpy, Dask, MuJoCo: only when the command runs
    from pamtwin.campaigns.runner import quiet_shutdown
    spec = load_sweep(args.sweep, density=args.density)

    def interrupt(signum, frame):
        # Dask's client logs the cancelled calls of its event loop as errors with tracebacks the moment
        # the interrupt lands, before any finally block runs: quiet its loggers first
        quiet_shutdown()
        raise KeyboardInterrupt(f"interrupted by signal {signum} ({signal.Signals(signum).name})")
    # SIGTERM, like Ctrl-C: close the cluster, keep the table
    old = {s: signal.signal(s, interrupt) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        out = run_sweep(spec, args.output, scheduler=args.scheduler, workers=args.workers, keep_logs=args.keep_logs,
                        progress=False if args.no_progress else None, max_runs=args.max_runs,
                        retry_failed=args.retry_failed, force=args.force, batch=args.batch)
    except KeyboardInterrupt as exc:
        ignore_further_interrupts()
        sys.stderr.write(f"pamtwin: sweep {str(exc) or 'interrupted by signal 2 (SIGINT)'}; finished runs are in "
                         f"{args.output}/results.csv (run the same command again to do the rest)\n")
        return 130
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    c = out.counts
    if args.json:
        print(json.dumps({"sweep": spec.name, "planned": out.planned, "unique_runs": out.unique_runs,
                          "skipped": out.skipped, "executed": out.executed, "counts": c, "remaining": out.remaining,
                          "workers": out.workers, "run_phase_s": out.run_phase_s, "table": str(out.table),
                          "plots": [str(x) for x in out.plots], "report": str(out.report) if out.report else None},
                         indent=2))
        return 0
    print(f"sweep {spec.name}: {out.planned} points, {out.unique_runs} distinct runs; {out.skipped} already done, "
          f"{out.executed} run now ({c['complete']} complete, {c['diverged']} diverged, {c['failed']} failed)"
          + (f" on {out.workers} worker(s) in {out.run_phase_s:.1f} s" if out.executed else "")
          + (f"; {out.remaining} still missing" if out.remaining else ""))
    if args.batch and args.batch > 1 and spec.robot is not None and out.executed:
        print(f"--batch {args.batch}: the {spec.robot}'s points ran one by one (the batch twin is the testbed's)")
    print(f"table: {out.table}")
    if out.plots:
        print(f"plots: {out.plots[0].parent} ({len(out.plots)})")
    if out.report:
        print(f"report: {out.report}")
    return 0


def add_parsers(sub) -> None:
    """Add `sweep`."""
    s = sub.add_parser("sweep", help="run a parameter sweep or Monte-Carlo campaign (YAML, or a bundled campaign) on Dask",
                       description="Run every point of SWEEP (a sweep YAML file or a bundled campaign such as "
                                   "`robustness`) into DIR/results.csv; a restart into the same DIR runs only "
                                   "what is missing.  See docs/campaigns.md.")
    s.add_argument("sweep", help="sweep YAML file, or a bundled campaign name (robustness, delta-payload, ...)")
    s.add_argument("-o", "--output", required=True, help="output directory (results.csv, plots/, logs/)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (default: a local cluster on loopback)")
    s.add_argument("--workers", type=int, help="local cluster: worker processes (default: all cores)")
    s.add_argument("--keep-logs", action="store_true", help="keep each run's MCAP log as DIR/logs/RUNID.mcap")
    s.add_argument("--json", action="store_true", help="print the outcome (counts, table, plots, report) as JSON")
    s.add_argument("-q", "--quiet", "--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    s.add_argument("--density", type=int, default=1,
                   help="refine every linspace grid axis K times (and K times the random samples); default 1")
    s.add_argument("--max-runs", type=int, help="stop after this many new runs (the rest stays for a restart)")
    s.add_argument("--batch", type=int, metavar="N",
                   help="run a worker's points N at a time as one batch of twins (pamtwin.batch; the same results; "
                        "a testbed base only: a robot's points run one by one)")
    s.add_argument("--retry-failed", action="store_true", help="run again the points recorded as failed")
    s.add_argument("--force", action="store_true",
                   help="DIR holds another sweep's results.csv: keep it as results.csv.bak and start a new table "
                        "(without --force such a folder is refused)")
    s.set_defaults(func=_cmd_sweep)
