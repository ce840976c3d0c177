"""The PAM-driven Delta robot: kinematics, parameters, the Delta twin, trajectories, drivers and metrics.

``kinematics``, ``params`` and ``trajectory`` are numpy only; ``twin`` (MuJoCo)
wraps :class:`pamtwin.twin.core.Twin`, whose PAM physics binds to the six
muscles of ``models/delta/delta.xml``; ``drivers`` holds the Delta's drivers of the
one loop (:func:`pamtwin.run.loop.run_loop`); ``log`` the versioned per-axis
and plate topics; ``metrics`` what a Delta user reads.
"""


def log_view(model, log, times):
    """The Delta's poses, marker and caption for a render of ``log`` (:mod:`pamtwin.robot.render`)."""
    from pamtwin.robots.delta.render import DeltaLogView
    return DeltaLogView(model, log, times)


def run_scenario(source, sets, duration_s, out, params) -> None:
    """Run a Delta scenario into a log for a render (:mod:`pamtwin.robot.render`)."""
    from pamtwin.robots.delta.render import run_delta_for_render
    run_delta_for_render(source, sets, duration_s, out, params)
