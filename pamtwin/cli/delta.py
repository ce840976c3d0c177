"""The Delta robot behind `pamtwin metrics` and `render` (see :mod:`pamtwin.robots.delta`).

`metrics` hands a log with the ``/pam/plate`` topic here; `render` tells a
Delta by :func:`is_delta` and draws it with :mod:`pamtwin.robot.render`, as
every robot but the testbed.  `run` runs a Delta scenario as any robot's
(:func:`pamtwin.robot.run.run_robot_scenario`).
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


def cmd_metrics_delta(log, args, per_joint=None) -> int:
    """The Delta's task metrics, and beside them each joint's and muscle's (``joints``, ``muscles``) where the
    log has the contract's version 2."""
    from pamtwin.analysis.metrics import format_joint_metrics
    from pamtwin.robots.delta.metrics import delta_log_metrics, format_delta_metrics
    m = delta_log_metrics(log, args.start)
    if args.json:
        print(json.dumps(jsonable({**m.as_dict(), **(per_joint or {})}), indent=2))
    else:
        print(format_delta_metrics(m) + ("\n" + format_joint_metrics(per_joint) if per_joint else ""))
    return 0
