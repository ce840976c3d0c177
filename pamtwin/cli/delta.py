"""The Delta robot behind `pamtwin run` and `pamtwin metrics` (see :mod:`pamtwin.robots.delta`).

`run` hands a Delta scenario (a bundled ``delta-*`` name, or a YAML file
with ``robot: delta``) here; `metrics` a log with the ``/pam/plate`` topic;
`render` tells a Delta by :func:`is_delta` and draws it with
:mod:`pamtwin.robot.render`, as every robot but the testbed.
"""
from __future__ import annotations

import json

from pamtwin.outputs import jsonable


def is_delta(source) -> bool:
    """A Delta scenario (bundled name or ``robot: delta`` file), or a run log with the ``/pam/plate`` topic.

    A log is read to tell (a render reads it anyway; the read is a small share of a render's time).
    """
    from pamtwin.robot.scenario import scenario_robot
    if source is None:
        return False
    if str(source).lower().endswith(".mcap"):
        import pathlib
        if not pathlib.Path(source).is_file():
            return False
        from pamtwin.robots.delta.log import PLATE_TOPIC
        from pamtwin.errors import LogError
        from pamtwin.log.reader import read_log
        try:
            return PLATE_TOPIC in read_log(source).extra
        except LogError:
            return False      # the testbed's renderer says what is wrong with it
    spec = scenario_robot(source)
    return spec is not None and spec.name == "delta"


def cmd_run_delta(args, live=None) -> int:
    from pamtwin.robots.delta.metrics import DeltaMetrics, format_delta_metrics
    from pamtwin.robots.delta.run import run_delta_scenario
    from pamtwin.robots.delta.scenario import load_delta_scenario
    from pamtwin.cli.params_option import params_file
    from pamtwin.cli.signals import snapshot
    sc = load_delta_scenario(args.scenario, args.set or (), duration_s=args.duration)
    if args.output is None:
        args.output = f"{sc.name}.mcap"
        args.log_before = snapshot(args.output)
    res = run_delta_scenario(sc, args.output, params=params_file(args, robot="delta"),
                             progress=None if not args.no_progress else False, live=live)
    s = res.summary
    if args.json:
        print(json.dumps(jsonable(s), indent=2))
        return 0
    m = DeltaMetrics(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in s.items()
                        if k in DeltaMetrics.__dataclass_fields__})
    print(f"{sc.name}: {res.samples} samples, {s['duration_s']:.3f} s simulated in {s['wall_s']:.2f} s "
          f"({s['real_time_factor']:.2f}x real time)"
          + (f"; controller {s['controller_us_per_step']:.0f} us per step" if "controller_us_per_step" in s else ""))
    print(format_delta_metrics(m))
    print(f"log: {args.output}")
    return 0


def cmd_metrics_delta(log, args, per_joint=None) -> int:
    """The Delta's task metrics, and beside them each joint's and muscle's (``joints``, ``muscles``) where the
    log has the contract's version 2."""
    from pamtwin.analysis.metrics import format_joint_metrics
    from pamtwin.robots.delta.metrics import delta_log_metrics, format_delta_metrics
    m = delta_log_metrics(log)
    if args.json:
        print(json.dumps(jsonable({**m.as_dict(), **(per_joint or {})}), indent=2))
    else:
        print(format_delta_metrics(m) + ("\n" + format_joint_metrics(per_joint) if per_joint else ""))
    return 0
