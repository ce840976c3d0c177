"""Subcommands `metrics` and `report` (see pamtwin.cli)."""
from __future__ import annotations

import json
import math

from pamtwin.cli.signals import interruptible
from pamtwin.outputs import jsonable


def _cmd_metrics(args) -> int:
    from pamtwin.analysis.metrics import MetricsError, MetricSettings, format_metrics, log_metrics
    from pamtwin.cli.hardware import read_log_noted
    if not 0 < args.band < 1:
        raise MetricsError(f"--band = {args.band}: must be a fraction in (0, 1), e.g. 0.05")
    if not math.isfinite(args.start):
        raise MetricsError(f"--start = {args.start}: must be a finite time in seconds")
    log = read_log_noted(args.log)
    from pamtwin.robots.delta.log import PLATE_TOPIC
    from pamtwin.analysis.metrics import format_joint_metrics, joint_metrics
    per_joint = joint_metrics(log, args.start)
    if PLATE_TOPIC in log.extra:      # a Delta run log: the plate's metrics (its /pam/sample is axis 1's)
        from pamtwin.cli.delta import cmd_metrics_delta
        return cmd_metrics_delta(log, args, per_joint)
    if per_joint is not None and len(per_joint["joints"]) > 1:   # a robot of many joints: each joint by name
        print(json.dumps(jsonable(per_joint), indent=2) if args.json else format_joint_metrics(per_joint))
        return 0
    m = log_metrics(log, MetricSettings(settle_band=args.band, t_start_s=args.start))
    print(json.dumps(jsonable(m), indent=2) if args.json else format_metrics(m))
    return 0


@interruptible("report", lambda a: f"the figures done so far are in {a.output} (report.md was not written)")
def _cmd_report(args) -> int:
    from pamtwin.analysis.report import main as report_main
    return report_main(args)


def add_parsers(sub) -> None:
    """Add `metrics` and `report`."""
    m = sub.add_parser("metrics", help="tracking metrics of a run log (twin or hardware)")
    m.add_argument("log", help="MCAP run log")
    m.add_argument("--json", action="store_true", help="print JSON (NaN as null)")
    m.add_argument("--band", type=float, default=0.05, help="settling band, fraction of the step (default 0.05)")
    m.add_argument("--start", type=float, default=0.0, help="ignore samples before this time, s")
    m.set_defaults(func=_cmd_metrics)
    r = sub.add_parser("report", help="run the paper's experiments and write DIR/report.md with figures")
    r.add_argument("-o", "--output", required=True, help="output directory")
    r.add_argument("--only", action="append", metavar="SCENARIO",
                   help="run only these experiments (repeat): square-4bar, square-2bar, square-no-load, sine-2s, "
                        "wide-25deg-arm, tube-10m, mass-1kg, mass-5kg")
    r.add_argument("--json", action="store_true", help="print DIR/report.json (every metric, status and figure)")
    r.add_argument("-q", "--quiet", "--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_report)
