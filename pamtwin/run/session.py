"""The twin's lifecycle, written once: build the twin of a scenario's robot, put it in its initial state, make its
driver, and close it when the stage is done; between the two the stage runs the one loop
(:func:`pamtwin.run.loop.run_loop` or :func:`~pamtwin.run.loop.loop_steps`) over ``twin`` and ``driver``.

:func:`session` opens a :class:`Session` for any scenario of the package (the testbed's, the Delta's, a
joint-space robot's); :func:`twin_session` opens one on a twin a caller sets up itself (a replay from a
recording), :func:`open_twin` gives the twin alone to a stage that resets it itself (the Gymnasium
episodes, the loop analysis, a batch's members), :func:`open_robot_twin` a robot's twin from its parameters
(a replay of a robot's log).  Every stage that steps a twin goes through it: ``run``, ``render`` of a
scenario, ``replay``, the Gymnasium environment (and, through ``run``, campaigns and calibration).  A
session is a context manager: the twin is closed when it ends, whatever ends it.

Example
-------
>>> from pamtwin.run.loop import run_loop
>>> from pamtwin.run.scenario import load_scenario
>>> with session(load_scenario("open-loop-steps", duration_s=0.01)) as s:
...     run_loop(s.twin, s.driver, s.n_steps)
10
"""
from __future__ import annotations

import dataclasses
import pathlib
from typing import Any, Callable

__all__ = ["Session", "session"]


@dataclasses.dataclass
class Session:
    """A twin, its driver, the number of control periods of the run and the parameters the twin was built from.

    ``extra`` holds what a robot's own stage needs beside them (the Delta's plate path, a setup).
    """
    twin: Any
    driver: Any
    n_steps: int
    params: Any
    scenario: Any = None
    extra: dict = dataclasses.field(default_factory=dict)

    def close(self) -> None:
        self.twin.close()

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _testbed(sc, params) -> Session:
    from pamtwin.errors import ScenarioError
    from pamtwin.run.prepare import prepare, scenario_params, steps_of
    from pamtwin.twin.core import Twin
    p = scenario_params(sc, params)
    dt = p.sim.control_dt_s
    n = steps_of(sc.duration_s, dt)
    if n < 1:
        raise ScenarioError(f"duration_s = {sc.duration_s:g}: shorter than one control period "
                            f"(sim.control_dt_s = {dt:g} s), so the run would log no sample")
    # a bad scenario fails in prepare, before any file exists
    return _built(Twin(p), lambda twin: Session(twin, prepare(sc, twin, p), n, p, sc))


def _built(twin, build: Callable[[Any], Session]) -> Session:
    """``build(twin)``, the twin closed if it fails (a bad scenario)."""
    try:
        return build(twin)
    except BaseException:
        twin.close()
        raise


def _robot(sc, params) -> Session:
    """A robot's scenario (any robot but the testbed): its parameters, its twin, and its start by its code's
    ``prepare`` (the Delta's: its plate path in ``extra``) or as a joint-space robot's."""
    from pamtwin.robot.driver import own_stage, prepare_joints, scenario_setup
    setup = scenario_setup(sc, params)
    own = own_stage(setup.spec, "prepare")

    def build(twin):
        driver, n, extra = own(sc, twin) if own is not None else (*prepare_joints(sc, twin), {})
        return Session(twin, driver, n, setup.params, sc, {"setup": setup, **extra})
    return _built(open_robot_twin(setup), build)


def _opener(sc) -> Callable[[Any, Any], Session]:
    return _robot if getattr(sc, "robot", "testbed") != "testbed" else _testbed


def session(sc, params: Any | str | pathlib.Path | None = None) -> Session:
    """The session of scenario ``sc`` (testbed, Delta or joint-space robot): its robot's twin at the scenario's
    start, its driver and its number of control periods; ``params`` a parameter file or set (default the
    scenario's own)."""
    return _opener(sc)(sc, params)


def open_twin(params, model=None):
    """The testbed's (or a model's) twin for a stage that resets it itself (a replay from a recording, the
    episodes of a Gymnasium environment, a loop analysis): the one place a stage builds a twin beside
    :func:`session`."""
    from pamtwin.twin.core import Twin
    return Twin(params, model=model)


def open_robot_twin(setup):
    """The twin of a robot's parameters (a :class:`pamtwin.robot.setup.RobotSetup`, or a robot's own setup):
    its own twin class where it has one (its ``twin_class`` hook: the Delta's
    :class:`~pamtwin.robots.delta.twin.DeltaTwin`), else a :class:`pamtwin.robot.twin.RobotTwin`; for a
    stage that resets it itself (a replay of a robot's log) or a session; the caller closes it."""
    from pamtwin.robot.driver import own_stage
    from pamtwin.robot.twin import RobotTwin
    own = own_stage(setup.spec, "twin_class")
    return own(setup) if own is not None else RobotTwin(setup)


def robot_session(setup, prepare: Callable[[Any], tuple[Any, int]]) -> Session:
    """A session of the twin of a robot's parameters ``setup`` (:func:`open_robot_twin`), set up by
    ``prepare(twin) -> (driver, control periods)``; ``extra["setup"]`` is ``setup``."""
    def build(twin):
        driver, n = prepare(twin)
        return Session(twin, driver, n, setup.params, None, {"setup": setup})
    return _built(open_robot_twin(setup), build)


def twin_session(params, prepare: Callable[[Any], tuple[Any, int]], model=None) -> Session:
    """A session of a twin built from ``params`` and set up by ``prepare(twin) -> (driver, control periods)``."""
    def build(twin):
        driver, n = prepare(twin)
        return Session(twin, driver, n, params)
    return _built(open_twin(params, model), build)
