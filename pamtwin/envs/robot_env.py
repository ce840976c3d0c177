"""``PamRobotEnv``: any robot of the package but the testbed as a Gymnasium environment (``pamtwin/PamDelta-v0``).

An episode is a run of the task scenario (a Delta or a joint-space robot's, closed loop: its joint
references are the task) through the one loop (:func:`pamtwin.run.loop.loop_steps`, paused before
each control period), on the twin :func:`pamtwin.run.session.session` builds for it, as ``pamtwin run``
builds it.  One ``step`` is one control period.

Observation (``float64``, SI, :attr:`PamRobotEnv.observation_names`)
    per joint its angle (rad, what the controller reads), then per joint the angle's backward
    difference over the last period (rad/s, 0 after a reset), then per muscle its pressure sensor
    (Pa absolute, the twin's sensor model), then per joint its reference now and every
    ``preview_stride`` periods ahead (``preview_steps`` values each).

Action (``float64``; a finite value outside the space is clipped to it)
    ``voltage``: ``Box(0, u_max, (n_muscles,))``, the valve voltages (V), in the robot's muscle order;
    ``pressure``: ``Box(p_min, p_max, (n_muscles,))``, the absolute pressure references (Pa) of each
    joint's H-infinity pressure loops, whose feedback linearization gives the voltages (the GPC, the
    computed torque and the allocation are out);
    ``residual``: ``Box(-residual_limit_nm, residual_limit_nm, (n_joints,))``, N m added to each joint's
    computed torque before the allocation (action 0 is the scenario's cascade itself; needs
    ``controller.type: cascade``).
    Anything but an array of exactly that shape of finite real numbers is refused with
    :class:`pamtwin.errors.ActionError`, the episode left as it was.

Reward: :class:`pamtwin.envs.reward.Reward` with the error the norm of the joints' errors after the
period (true angles against the references), the effort the valves' mean squared opening.
Termination: a joint within ``stop_margin_rad`` of one of its stops, or the simulation diverged
(``info["diverged"]`` says why).  Truncation: the scenario's duration (``duration_s`` overrides it).
A carried part's pick-ups and releases (the Delta's ``carry``) happen at the scenario's steps.
Episodes are deterministic: the robots' scenarios draw no random numbers.
Log: with ``log="dir/ep-{episode:04d}.mcap"`` each episode is a robot's run log (the run's topics, the
robot's own: ``pamtwin metrics``, ``compare``, ``render`` and ``play`` read it), opened at the episode's
first step and finalized when it ends (``complete``), or ``interrupted`` when the environment is reset or
closed before; ``reset``'s info names the file.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Any

import numpy as np

from pamtwin.config import build, field
from pamtwin.envs.randomization import RobotRandomization
from pamtwin.envs.reward import Reward
from pamtwin.envs.driver import ACTIONS, check_mode
from pamtwin.envs.env import RENDER_MODES, TaskSettings, check_view, checked_action
from pamtwin.errors import ScenarioError, SimulationDiverged
from pamtwin.extras import require
from pamtwin.run.drivers import Command
from pamtwin.run.loop import StopLoop, loop_steps

gymnasium = require("gymnasium", "gym", "pamtwin.envs")   # the 'gym' extra
from gymnasium import spaces  # noqa: E402

__all__ = ["PamRobotEnv", "RobotEnvSettings"]


@dataclasses.dataclass(frozen=True)
class RobotEnvSettings(TaskSettings):
    """The robot environment's keyword arguments (besides the scenario): the episode's and reward's, and the action."""
    action: str = field(choices=ACTIONS, default="voltage", doc="what the agent's action is")
    residual_limit_nm: float = field("N m", lo=0, lo_open=True, default=10.0,
                                     doc="residual mode: the action's bound, per joint")
    log: str | None = field(default=None, doc="MCAP log per episode: a path, {episode} = its number")
    render_width: int = field("px", lo=16, hi=4096, default=640)
    render_height: int = field("px", lo=16, hi=4096, default=360)
    camera: str = field(default="front", doc="a camera of the robot's scene")


class _EpisodeLog:
    """A sink of the loop: the episode's robot log (the run's topics, the robot's own task topics), opened at
    its first sample: an episode reset before its first step (``check_env`` makes many) leaves no file."""

    def __init__(self, path: str, s, references):
        self.args, self.sinks = (path, s, references), None

    def write(self, smp: dict) -> None:
        if self.sinks is None:
            from pamtwin.robot.driver import own_stage
            from pamtwin.robot.run import robot_log_sinks
            path, s, refs = self.args
            self.sinks = robot_log_sinks(path, s.scenario.resolved(), s.extra["setup"], s.twin, refs)
            task = own_stage(s.twin.spec, "run_task")
            if task is not None:
                self.sinks += task(s).sinks(self.sinks[0].writer)
        for sink in self.sinks:
            sink.write(smp)

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        for sink in self.sinks or ():
            sink.close(status, reason, t_end_s)


class _Action:
    """The loop's driver of an episode: the action as the valve voltages, the pressure loops' references or
    torques added to the cascade's; the scenario's driver (``inner``) does the rest of its period (a carried
    part's pick-ups and releases, the controller where the mode keeps it)."""

    def __init__(self, inner, mode: str, action):
        self.inner, self.mode, self.action = inner, mode, action
        self.events = list(getattr(inner, "events", ()))     # (control step, payload kg): a carried part
        self.dt, self.last = inner.dt, None

    def reset(self, twin) -> None:
        self.inner.reset(twin)
        self.last = None

    def __call__(self, t: float, twin) -> Command:
        inner = self.inner
        if self.mode == "residual":
            inner.tau_extra_nm = self.action
            self.last = inner(t, twin)
            return self.last
        k = min(int(round(t / self.dt)), inner.n - 1)
        inner.period(k, twin)
        if self.mode == "voltage":
            self.last = Command(list(self.action))
        else:
            axes = inner.ctrl.axes
            theta = twin.angles_rad()
            u = axes.pressure_valves(self.action, theta, axes.rate(theta), twin.sensor_pressures_pa())
            self.last = Command(list(u), None, float(inner.refs[k][0]), list(self.action))
        return self.last


class PamRobotEnv(gymnasium.Env):
    """A robot's twin as a Gymnasium environment (see the module docstring).

    Parameters
    ----------
    scenario : str or Path
        The task: a bundled scenario of a robot other than the testbed (``delta-pick-place``,
        ``arm2-square``) or such a scenario file, closed loop.
    action : {'voltage', 'pressure', 'residual'}
    sets : mapping, optional
        Fixed ``--set`` keys of the scenario (``params.*`` a parameter override), e.g. ``{"payload_kg": 0.3}``.
    randomize : mapping, optional
        Per episode, ``--set`` key -> ``{uniform: [lo, hi]}`` or ``{choice: [...]}``, drawn from the
        environment's ``np_random`` (``reset(seed=...)``); ``reset``'s info gives them (``randomized``).
    **settings
        :class:`RobotEnvSettings` fields (weights, preview, margin, duration, log, render).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 30}

    def __init__(self, scenario: str | pathlib.Path = "delta-pick-place", action: str = "voltage",
                 render_mode: str | None = None, sets: dict[str, Any] | None = None,
                 randomize: dict[str, Any] | None = None, **settings: Any):
        super().__init__()
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ScenarioError(f"render_mode = {render_mode!r}: must be None or one of {', '.join(RENDER_MODES)}")
        self.render_mode, self._view = render_mode, None
        from pamtwin.robot.scenario import scenario_robot
        self.settings = st = build(RobotEnvSettings, {"action": action, **settings}, "", ScenarioError)
        spec = scenario_robot(scenario)
        if spec is None or spec.name == "testbed":
            from pamtwin.config import nearest
            from pamtwin.robot import robots
            names = [n for r in robots().values() if r.name != "testbed" for n in r.bundled()]
            raise ScenarioError(f"scenario = {scenario!r}: not a scenario of a robot other than the testbed (the "
                                f"testbed's environment is pamtwin/PamArm-v0){nearest(str(scenario), names)}")
        self._rand = RobotRandomization(scenario, sets, randomize, st.duration_s)
        self._sc = self._rand.resolve({})
        for point in self._rand.extremes():      # every random key's range, checked now
            self._rand.resolve(point)
        if getattr(self._sc, "kind", "closed-loop") != "closed-loop":
            raise ScenarioError(f"scenario {self._sc.name!r}: is {self._sc.kind}; the environment needs a "
                                f"closed-loop scenario (its references are the task)")
        self.spec_robot = spec
        if st.log is not None:
            from pamtwin.outputs import check_log_output
            check_log_output(self._log_path(0), flag="log")
        self._session = None
        s = self._open()
        tw, p = s.twin, s.params
        check_view(tw.model, st)
        self._nj, self._nm = len(spec.joints), tw.n_muscles
        limits = getattr(tw, "limits", None)
        self._limits = (np.asarray(limits, float) if limits is not None else
                        np.array([[-p.arm.angle_limit_rad, p.arm.angle_limit_rad]] * self._nj))
        half = float(np.max(self._limits[:, 1] - self._limits[:, 0])) / 2
        v = p.valve
        self.reward_spec = Reward(st.tracking_weight, st.effort_weight, v.closed_voltage_v, v.max_voltage_v,
                                  half * math.sqrt(self._nj), st.termination_penalty)
        check_mode(st.action, str(getattr(self._sc.controller, "type", "cascade")))
        if st.action == "voltage":
            self.action_space = spaces.Box(0.0, v.max_voltage_v, (self._nm,), np.float64)
            self._rest = [v.closed_voltage_v] * self._nm
        elif st.action == "pressure":
            alloc = s.driver.ctrl.axes.loops[0].allocator
            self.action_space = spaces.Box(alloc.p_min_pa, alloc.p_max_pa, (self._nm,), np.float64)
            self._rest = list(tw.sensor_pressures_pa())
        else:
            self.action_space = spaces.Box(-st.residual_limit_nm, st.residual_limit_nm, (self._nj,), np.float64)
            self._rest = [0.0] * self._nj
        self._low, self._high = self.action_space.low.tolist(), self.action_space.high.tolist()
        joints, muscles = list(spec.joints), list(spec.muscles)
        self.observation_names = ([f"{j}_angle_rad" for j in joints] + [f"{j}_rate_rad_s" for j in joints]
                                  + [f"{m}_p_pa" for m in muscles] + [f"{j}_ref_rad[+{i * st.preview_stride}]"
                                                                      for i in range(st.preview_steps + 1)
                                                                      for j in joints])
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(self.observation_names),), np.float64)
        self._steps, self._k, self._n, self.episode = None, 0, 0, -1
        self._driver = _Action(s.driver, st.action, list(self._rest))
        self._prev = np.zeros(self._nj)
        self._obs = np.zeros(len(self.observation_names))

    def _open(self, sc=None):
        """The episode's session (the twin at the start of ``sc``, default the task's, and its driver)."""
        from pamtwin.run.session import session
        if self._view is not None:      # a new session's twin has a model of its own
            self._view.close()
            self._view = None
        if self._session is not None:
            self._session.close()
        self._session = None
        self._session = session(sc or self._sc)
        return self._session

    def _closed(self, what: str) -> None:
        if self._session is None:
            raise gymnasium.error.ClosedEnvironmentError(f"{what}(): the environment was closed; make a new one")

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._closed("reset")
        super().reset(seed=seed)
        self._end()
        point = self._rand.sample(self.np_random)
        s = self._open(self._rand.resolve(point) if point else None) if self.episode >= 0 or point else self._session
        self.episode += 1
        self._driver = _Action(s.driver, self.settings.action, list(self._rest))
        self._refs = np.asarray(s.driver.refs, float)
        self._dt, self._n = s.twin.control_dt_s, s.n_steps
        log = None if self.settings.log is None else self._log_path(self.episode)
        sinks = [] if log is None else [_EpisodeLog(log, s, self._references)]
        self._steps = loop_steps(s.twin, self._driver, self._n, sinks, pause=True)
        self._k = next(self._steps)
        self._prev = s.twin.angles_rad()
        return self._observe(), {"episode": self.episode, "t_s": 0.0, "randomized": point, "log": log}

    def _log_path(self, episode: int) -> str:
        try:
            return self.settings.log.format(episode=episode)
        except (KeyError, IndexError, ValueError) as exc:
            raise ScenarioError(f"log = {self.settings.log!r}: a path with at most {{episode}} in it ({exc})") from None

    def _references(self, smp: dict):
        """The log's joint references of a sample: the task's, and the cascade's torques in residual mode."""
        k = min(int(round(smp["t_s"] / self._dt)), len(self._refs) - 1)
        last = self._session.driver.last if self.settings.action == "residual" else None
        return self._refs[k].tolist(), None if last is None else last[1]

    def _observe(self) -> np.ndarray:
        tw, st = self._session.twin, self.settings
        q = tw.angles_rad()
        rate = (q - self._prev) / self._dt
        self._prev = q
        idx = np.minimum(self._k + st.preview_stride * np.arange(st.preview_steps + 1), len(self._refs) - 1)
        self._obs = np.concatenate([q, rate, tw.sensor_pressures_pa(), self._refs[idx].ravel()])
        return self._obs.copy()

    def step(self, action):
        self._closed("step")
        if self._steps is None:
            raise gymnasium.error.ResetNeeded("step(): the episode has ended (or none began); call reset() first")
        self._driver.action = checked_action(action, self._low, self._high, self.settings.action)
        k, rw = self._k, self.reward_spec
        truncated = False
        try:
            self._k = next(self._steps)
        except StopIteration:
            self._k, self._steps, truncated = self._n, None, True
        except SimulationDiverged as exc:
            self._steps, self._k = None, k + 1
            return self._obs.copy(), -rw.early_end(self._n - k), True, False, {"t_s": self._k * self._dt,
                                                                                "diverged": str(exc)}
        except BaseException:
            self._steps = None
            raise
        obs = self._observe()
        q = obs[:self._nj]
        err = float(np.linalg.norm(self._refs[min(self._k, len(self._refs) - 1)] - q))
        effort = rw.effort(self._driver.last.u_v)      # the valves' opening, whatever the action's mode
        reward = rw.step(err, effort)
        m = self.settings.stop_margin_rad
        terminated = bool(np.any(q <= self._limits[:, 0] + m) or np.any(q >= self._limits[:, 1] - m))
        if terminated:
            reward -= rw.early_end(self._n - self._k)
            self._end("complete", "a joint reached its stop: the episode ended")
        return obs, reward, terminated, truncated, {"t_s": self._k * self._dt, "error_rad": err, "effort": effort}

    def _end(self, status: str = "interrupted", reason: str = "") -> None:
        """End the running episode's loop (its log finalized with ``status``)."""
        steps, self._steps = self._steps, None
        if steps is not None:
            try:
                steps.throw(StopLoop(status, reason or f"the environment was reset or closed at t = "
                                                       f"{self._k * self._dt:g} s, before the episode's end"))
            except (StopLoop, StopIteration):
                pass

    @property
    def twin(self):
        """The twin of the current episode (read it; stepping it outside the environment breaks the episode)."""
        return None if self._session is None else self._session.twin

    @property
    def limits_rad(self) -> np.ndarray:
        """Each joint's stops, rad: one row (low, high) per joint."""
        return self._limits.copy()

    @property
    def payload_events(self) -> list:
        """The episode's payload changes: (control period, kg) (a carried part's pick-ups and releases)."""
        return list(self._driver.events) if self._steps is not None or self.episode >= 0 else []

    @property
    def last_action(self) -> list[float]:
        """The valve voltages of the last period (the action as clipped), V."""
        return list(self._driver.action)

    def render(self):
        """The twin now, as an RGB frame (``render_mode='rgb_array'``): the muscles coloured and widened by
        pressure, as in a log's render."""
        self._closed("render")
        if self.render_mode is None:
            gymnasium.logger.warn("render(): the environment was made without render_mode; "
                                  "pass render_mode='rgb_array'")
            return None
        tw = self._session.twin
        if self._view is None:
            from pamtwin.robot.render import RobotView
            p, st = tw.setup.params, self.settings
            atm = p.gas.atmospheric_pa
            self._view = RobotView(tw.model, st.render_width, st.render_height, st.camera, atm,
                                   p.valve.supply_pa - atm, list(self.spec_robot.muscles), caption=False)
        return self._view.draw(tw.data, tw.pressures_pa()).copy()

    def close(self) -> None:
        if self._view is not None:
            self._view.close()
            self._view = None
        if self._session is None:
            return
        self._end()
        self._session.close()
        self._session = None
        super().close()
