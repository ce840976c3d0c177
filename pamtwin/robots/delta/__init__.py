"""The PAM-driven Delta robot's own code (``models/delta/robot.yaml`` names it): what cannot be data.

``kinematics``, ``params`` and ``trajectory`` are numpy only; ``pose`` assembles the closed chains at any
joint angles; ``twin`` (MuJoCo) wraps :class:`pamtwin.twin.core.Twin`, whose PAM physics binds to the six
muscles of ``models/delta/delta.xml``; ``drivers`` holds the Delta's drivers of the one loop
(:func:`pamtwin.run.loop.run_loop`); ``log`` the Delta's plate topic;
``metrics`` what a Delta user reads; ``render`` its part of a render.  The functions here are what the
generic stages ask a robot's code for (each optional): ``prepare`` and ``twin_class``
(:mod:`pamtwin.run.session`), ``load_scenario``, ``run_task``,
``format_summary`` and ``task_metric_keys`` (:mod:`pamtwin.robot.run`), ``log_view``
(:mod:`pamtwin.robot.render`), ``load_setup`` (a parameter file of its own layout).
"""


def log_view(model, log, times):
    """The Delta's poses, marker and caption for a render of ``log`` (:mod:`pamtwin.robot.render`)."""
    from pamtwin.robots.delta.render import DeltaLogView
    return DeltaLogView(model, log, times)


def load_scenario(source, sets=(), duration_s=None):
    """A Delta scenario (:func:`pamtwin.robot.run.load_robot_scenario` asks its robot's code)."""
    from pamtwin.robots.delta.scenario import load_delta_scenario
    return load_delta_scenario(source, sets, duration_s=duration_s)


def prepare(sc, twin):
    """The twin at the Delta scenario's start, its driver, its control periods and its plate path
    (:mod:`pamtwin.run.session` asks its robot's code)."""
    from pamtwin.robots.delta.drivers import prepare_delta
    path, driver, n = prepare_delta(sc, twin)
    return driver, n, {"path": path}


def twin_class():
    """The Delta's twin (:func:`pamtwin.run.session.open_robot_twin` asks its robot's code)."""
    from pamtwin.robots.delta.twin import DeltaTwin
    return DeltaTwin


def run_task(session):
    """The Delta's part of a run (:func:`pamtwin.robot.run.run_robot_scenario` asks its robot's code)."""
    from pamtwin.robots.delta.run import DeltaTask
    return DeltaTask(session)


def format_summary(summary: dict) -> str:
    """The Delta's metrics as ``pamtwin run`` prints them (:func:`pamtwin.robot.run.format_robot_summary`)."""
    from pamtwin.robots.delta.run import format_summary
    return format_summary(summary)


def load_setup(path=None, overrides=None):
    """The Delta's parameters from its file (:func:`pamtwin.robot.replay.robot_setup` asks its robot's code)."""
    from pamtwin.robots.delta.params import load_delta
    return load_delta(path, overrides)


def task_metric_keys():
    """The Delta's task metrics in a run's summary (the keys of ``DeltaMetrics.as_dict``), for a sweep's table."""
    from pamtwin.robots.delta.metrics import metric_keys
    return metric_keys()
