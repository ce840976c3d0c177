"""The PAM-driven Delta robot's own code (``models/delta/robot.yaml`` names it): what cannot be data.

``kinematics``, ``params`` and ``trajectory`` are numpy only; ``pose`` assembles the closed chains at any
joint angles; ``twin`` (MuJoCo) wraps :class:`pamtwin.twin.core.Twin`, whose PAM physics binds to the six
muscles of ``models/delta/delta.xml``; ``drivers`` holds the Delta's drivers of the one loop
(:func:`pamtwin.run.loop.run_loop`); ``log`` the Delta's plate topic (and its v1 per-axis topics);
``metrics`` what a Delta user reads; ``render`` its part of a render.  The functions here are what the
generic stages ask a robot's code for (each optional): ``load_scenario`` and ``run_scenario``
(:mod:`pamtwin.robot.run`), ``log_view`` (:mod:`pamtwin.robot.render`), ``load_setup``
(:mod:`pamtwin.robot.replay`).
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


def load_setup(path=None, overrides=None):
    """The Delta's parameters from its file (:func:`pamtwin.robot.replay.robot_setup` asks its robot's code)."""
    from pamtwin.robots.delta.params import load_delta
    return load_delta(path, overrides)
