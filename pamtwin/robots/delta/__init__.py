"""The PAM-driven Delta robot's own code (``models/delta/robot.yaml`` names it): what cannot be data.

``kinematics``, ``params`` and ``trajectory`` are numpy only; ``pose`` assembles the closed chains at any
joint angles; ``twin`` (MuJoCo) wraps :class:`pamtwin.twin.core.Twin`, whose PAM physics binds to the six
muscles of ``models/delta/delta.xml``; ``drivers`` holds the Delta's drivers of the one loop
(:func:`pamtwin.run.loop.run_loop`); ``log`` the Delta's plate topic (and its v1 per-axis topics);
``metrics`` what a Delta user reads; ``render`` its part of a render.  The functions here are what the
generic stages ask a robot's code for (each optional): ``load_scenario`` and ``run_scenario``
(:mod:`pamtwin.robot.run`), ``log_view`` (:mod:`pamtwin.robot.render`), ``resolved_run`` and
``task_metric_keys`` (:mod:`pamtwin.robot.run`, for a sweep's run ids and table).
"""


def log_view(model, log, times):
    """The Delta's poses, marker and caption for a render of ``log`` (:mod:`pamtwin.robot.render`)."""
    from pamtwin.robots.delta.render import DeltaLogView
    return DeltaLogView(model, log, times)


def load_scenario(source, sets=(), duration_s=None):
    """A Delta scenario (:func:`pamtwin.robot.run.load_robot_scenario` asks its robot's code)."""
    from pamtwin.robots.delta.scenario import load_delta_scenario
    return load_delta_scenario(source, sets, duration_s=duration_s)


def run_scenario(sc, out, params=None, progress=None, live=None):
    """Run a Delta scenario (:func:`pamtwin.robot.run.run_robot_scenario` asks its robot's code)."""
    from pamtwin.robots.delta.run import run_delta_scenario
    return run_delta_scenario(sc, out, params=params, progress=progress, live=live)


def resolved_run(sc):
    """What a Delta run depends on: its resolved scenario and its parameters as its log holds them (the
    twin's and the Delta's section), for a sweep's run id (:func:`pamtwin.robot.run.resolved_robot_run`)."""
    from pamtwin.config import to_plain
    from pamtwin.robots.delta.drivers import delta_setup
    from pamtwin.robots.delta.scenario import resolved
    setup = delta_setup(sc)
    return resolved(sc), {**setup.params.to_dict(), "delta": to_plain(setup.delta)}


def task_metric_keys():
    """The Delta's task metrics in a run's summary (the keys of ``DeltaMetrics.as_dict``), for a sweep's table."""
    from pamtwin.robots.delta.metrics import metric_keys
    return metric_keys()
