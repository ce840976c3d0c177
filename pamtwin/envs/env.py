"""``PamArmEnv``: the twin as a Gymnasium environment (``gymnasium.make("pamtwin/PamArm-v0")``).

An episode is a run of the task scenario through the one loop
(:func:`pamtwin.run.loop.loop_steps`, paused before each control period):
the same twin, scenario, sensors, sinks and log as ``pamtwin run``; the
agent's action replaces part of the cascade (:mod:`pamtwin.envs.driver`).
One ``step`` is one control period (1 ms with the shipped parameters).

Observation (``float64``, SI, :attr:`PamArmEnv.observation_names`)
    ``[angle, angle_rate, p1, p2, ref_0, ref_1, ..., ref_n]``: the sensors
    the controller has (the measured angle in rad, with the scenario's
    noise and encoder quantization; its rate estimate in rad/s, the
    cascade's filtered backward difference; both measured absolute
    pressures in Pa, at the muscle or the valve end as the parameters
    say), then the angle reference (rad) now and every ``preview_stride``
    periods ahead, ``preview_steps`` values: a short window of what the
    paper's GPC previews.  The sensors are unbounded (noise is); wrap with
    ``gymnasium.wrappers.NormalizeObservation`` for a learning agent.

Action (``float64``; clipped to the space)
    ``voltage``: ``Box(0, u_max, (2,))``, the valve voltages, V;
    ``pressure``: ``Box(p_min, p_max, (2,))``, the absolute pressure
    references of the cascade's H-infinity loops, Pa, within the
    allocation's limits; ``residual``: ``Box(-residual_limit_nm,
    residual_limit_nm, (1,))``, N m added to the cascade's computed torque.
    ``gymnasium.wrappers.RescaleAction`` maps any of them onto [-1, 1].
    What ``step`` takes: an array or sequence of real numbers (integer or
    float dtype) of exactly the space's shape (a plain number where the
    shape is ``(1,)``).  A finite value outside the bounds is clipped to
    them (what a Gaussian policy's samples need; ``Box.contains`` would
    refuse it); anything else is refused with :class:`pamtwin.errors.ActionError`
    (a ``ValueError``, one line naming the action and what is allowed), the
    episode left as it was: another shape or size, NaN or an infinity, a
    complex, boolean, string or object value, a mapping.
    ``reset``, ``step`` and ``render`` after ``close`` raise
    ``gymnasium.error.ClosedEnvironmentError``.

Reward: :mod:`pamtwin.envs.reward`.  Termination: the arm within
``stop_margin_rad`` of a mechanical stop, or the simulation diverged
(:class:`pamtwin.errors.SimulationDiverged`; ``info["diverged"]`` says
why; the observation is the last good one).  Truncation: the scenario's
duration (``duration_s`` overrides it).

Info: ``reset`` gives ``episode`` (its number), ``t_s``, ``randomized``
(the episode's random values) and ``log`` (its file or None); ``step``
gives ``t_s``, ``angle_rad`` (the true angle), ``angle_ref_rad`` and
``effort`` (the reward's terms); :attr:`PamArmEnv.command` is the last
period's command (valve voltages, references).

Randomness: ``reset(seed=s)`` seeds the episode's random values (domain
randomization, :mod:`pamtwin.envs.randomization`) and its sensor noise
(the scenario's noise settings with a generator drawn per episode, so that
episodes differ; the scenario's ``noise.seed`` is not used), so the same
seed and actions give the same episode, bit for bit.

Log: with ``log="dir/ep-{episode:04d}.mcap"`` each episode is a run log
(the run-log contract, with its 3D view) that ``pamtwin metrics``,
``compare``, ``render`` and ``replay`` read; an episode that ends at a stop
is finalized ``complete`` with the reason, one reset or closed before its
end ``interrupted``, a diverged one ``diverged``; an episode reset before
its first step leaves no file.
"""
from __future__ import annotations

import atexit
import dataclasses
import math
import pathlib
import weakref
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

from pamtwin.config import build, field
from pamtwin.envs.driver import ACTIONS, ActionDriver, check_mode
from pamtwin.envs.randomization import Randomization
from pamtwin.envs.reward import Reward
from pamtwin.errors import ActionError, ScenarioError, SimulationDiverged, short_repr
from pamtwin.extras import require
from pamtwin.log.scene import scene_for
from pamtwin.outputs import check_log_output
from pamtwin.run.drivers import ClosedLoopDriver
from pamtwin.run.loop import LogSink, StopLoop, loop_steps, prepare, steps_of
from pamtwin.run.scenario import resolved
from pamtwin.run.session import open_twin
from pamtwin.units import rad_to_deg

gymnasium = require("gymnasium", "gym", "pamtwin.envs")   # the 'gym' extra
from gymnasium import spaces  # noqa: E402

RENDER_MODES = ("rgb_array",)


class EpisodeLog:
    """A sink of the loop: the episode's run log (:class:`LogSink`), opened at its first sample.

    An episode reset before its first step (``check_env`` makes many) leaves no file.
    """

    def __init__(self, path: str, scenario: Mapping[str, Any], params: Mapping[str, Any], scene):
        self.args = (path, scenario, params, scene)
        self.sink: LogSink | None = None

    def write(self, sample: dict) -> None:
        if self.sink is None:
            self.sink = LogSink(*self.args)
        self.sink.write(sample)

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        if self.sink is not None:
            self.sink.close(status, reason, t_end_s)


@dataclasses.dataclass(frozen=True)
class TaskSettings:
    """What every environment's episode and reward take (the testbed's and the other robots')."""
    duration_s: float | None = field("s", lo=0, lo_open=True, hi=36000, default=None,
                                     doc="episode length; default: the scenario's duration")
    tracking_weight: float = field("1/rad^2", lo=0, default=100.0, doc="reward: weight of the squared angle error")
    effort_weight: float = field("-", lo=0, default=0.1, doc="reward: weight of the valve effort (0..1)")
    termination_penalty: float | None = field("-", lo=0, default=None,
                                              doc="paid once on an early end; default: see pamtwin.envs.reward")
    preview_steps: int = field("-", lo=0, hi=2000, default=10, doc="future reference values in the observation")
    preview_stride: int = field("-", lo=1, hi=10000, default=10, doc="control periods between two of them")
    stop_margin_rad: float = field("rad", lo=0, default=0.01, doc="terminate this close to a mechanical stop")


@dataclasses.dataclass(frozen=True)
class EnvSettings(TaskSettings):
    """The environment's keyword arguments (besides the scenario, its sets and randomization)."""
    action: str = field(choices=ACTIONS, default="voltage", doc="what the agent's action is")
    residual_limit_nm: float = field("N m", lo=0, lo_open=True, default=10.0, doc="residual mode: the action's bound")
    log: str | None = field(default=None, doc="MCAP log per episode: a path, {episode} = its number")
    render_width: int = field("px", lo=16, hi=4096, default=640)
    render_height: int = field("px", lo=16, hi=4096, default=360)
    camera: str = field(default="front", doc="a camera of the MJCF model")


def check_view(m, st) -> None:
    """The camera and the frame size of settings ``st`` fit model ``m`` (before any frame is asked for)."""
    cams = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(m.ncam)]
    if st.camera not in cams:
        raise ScenarioError(f"camera = {st.camera!r}: the model has no such camera; cameras: {', '.join(cams)}")
    ow, oh = m.vis.global_.offwidth, m.vis.global_.offheight
    if st.render_width > ow or st.render_height > oh:
        raise ScenarioError(f"render_width x render_height = {st.render_width}x{st.render_height}: larger than "
                            f"the model's off-screen buffer {ow}x{oh}; use at most {ow}x{oh}")


def check_task(sc, p, mode: str) -> None:
    """A closed-loop scenario of at least one control period, whose controller the action ``mode`` can use."""
    if sc.kind != "closed-loop":
        raise ScenarioError(f"scenario {sc.name!r}: is {sc.kind}; the environment needs a closed-loop scenario "
                            f"(its reference is the task)")
    dt = p.sim.control_dt_s
    if steps_of(sc.duration_s, dt) < 1:
        raise ScenarioError(f"duration_s = {sc.duration_s:g}: shorter than one control period "
                            f"(sim.control_dt_s = {dt:g} s)")
    check_mode(mode, str(sc.controller.get("type", "cascade")))


def action_error(action, why: str, low: Sequence[float], high: Sequence[float], mode: str,
                 name: str = "action") -> ActionError:
    """The one-line :class:`ActionError` of a refused action (``name`` = the value as quoted)."""
    n = len(low)
    bounds = ", ".join(f"{lo:g}..{hi:g}" for lo, hi in zip(low, high))
    return ActionError(f"{name} = {short_repr(action)}: {why}; must be {n} finite real number"
                       f"{'s' if n > 1 else ''}, shape ({n},), within [{bounds}] ({mode} mode; finite values "
                       f"outside are clipped)")


def checked_action(action, low: Sequence[float], high: Sequence[float], mode: str) -> list:
    """``action`` as a list of floats within ``[low, high]`` (a finite value outside is clipped), or the one-line
    :class:`ActionError` of :func:`action_error`: a string, mapping, ragged or non-numeric value, another shape
    (a plain number stands for a space of one), NaN or an infinity."""
    n = len(low)
    bad = lambda value, why: action_error(value, why, low, high, mode)  # noqa: E731
    if isinstance(action, (str, bytes, Mapping)):
        raise bad(action, f"a {type(action).__name__}")
    try:
        arr = action if isinstance(action, np.ndarray) else np.asarray(action)
    except (TypeError, ValueError):   # a ragged sequence
        raise bad(action, "not an array of numbers") from None
    if arr.dtype.kind not in "fiu":
        raise bad(action, f"of dtype {arr.dtype}")
    if arr.shape != (n,) and not (arr.shape == () and n == 1):
        raise bad(action, f"of shape {arr.shape}")
    a = arr.astype(np.float64).reshape(n).tolist()
    for i, (x, lo, hi) in enumerate(zip(a, low, high)):   # clipped to the space, in floats
        if not lo <= x <= hi:
            if x != x or x in (math.inf, -math.inf):
                raise bad(a, "not finite")
            a[i] = lo if x < lo else hi
    return a


class PamArmEnv(gymnasium.Env):
    """The PAM testbed twin as a Gymnasium environment (see the module docstring).

    Parameters
    ----------
    scenario : str or Path
        The task: a bundled scenario name or a closed-loop scenario file (its
        reference is what the arm tracks; its controller is the cascade the
        pressure and residual modes use).
    action : {'voltage', 'pressure', 'residual'}
    sets : mapping, optional
        Fixed sweep-style overrides (``{"params.arm.payload_kg": 1.0}``, ``mismatch.force_pct``...).
    randomize : mapping, optional
        Per-episode random values: a sweep's ``random.keys`` (``{"payload.mass_kg": {"uniform": [0, 4]}}``).
    render_mode : None or 'rgb_array'
    **settings
        :class:`EnvSettings` fields (weights, preview, log, ...).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 30}

    def __init__(self, scenario: str | pathlib.Path = "square-4bar", action: str = "voltage", *,
                 sets: Mapping[str, Any] | None = None, randomize: Mapping[str, Any] | None = None,
                 render_mode: str | None = None, **settings: Any):
        super().__init__()
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ScenarioError(f"render_mode = {render_mode!r}: must be None or one of {', '.join(RENDER_MODES)}")
        self.render_mode = render_mode
        self.settings = build(EnvSettings, {"action": action, **settings}, "", ScenarioError)
        st = self.settings
        if not isinstance(scenario, (str, pathlib.Path)):
            raise ScenarioError(f"scenario = {type(scenario).__name__}: must be a bundled scenario name or a scenario "
                                f"file (each episode is resolved from it, as a sweep point is)")
        self._rand = Randomization(scenario, sets, randomize, st.duration_s)
        self._sc, self._p = self._rand.resolve({})
        self._check_task(self._sc, self._p)
        for point in self._rand.extremes():      # a bad range fails here, not in the thousandth episode
            self._check_task(*self._rand.resolve(point))
        self._log = st.log
        if st.log is not None:
            check_log_output(self._log_path(0), flag="log")
        self._twin = open_twin(self._p)       # episodes reset it themselves (reset())
        _OPEN.add(self)
        self._check_view()
        self._driver = self._make_driver(self._sc, self._p)   # its allocation bounds the pressure mode
        p = self._p
        v = p.valve
        self.reward_spec = Reward(st.tracking_weight, st.effort_weight, v.closed_voltage_v, v.max_voltage_v,
                                  p.arm.angle_limit_rad, st.termination_penalty)
        if st.action == "voltage":
            self.action_space = spaces.Box(0.0, v.max_voltage_v, (2,), np.float64)
        elif st.action == "pressure":
            alloc = self._driver.ctrl.torque_loop.allocator
            self.action_space = spaces.Box(alloc.p_min_pa, alloc.p_max_pa, (2,), np.float64)
        else:
            self.action_space = spaces.Box(-st.residual_limit_nm, st.residual_limit_nm, (1,), np.float64)
        self._low, self._high = self.action_space.low.tolist(), self.action_space.high.tolist()
        self._dt = p.sim.control_dt_s
        self._stop_at = p.arm.angle_limit_rad - st.stop_margin_rad
        n_obs = 4 + 1 + st.preview_steps
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float64)
        #: what each observation entry is (SI units)
        self.observation_names = (["angle_rad", "angle_rate_rad_s", "p1_pa", "p2_pa", "angle_ref_rad"]
                                  + [f"angle_ref_rad[+{(i + 1) * st.preview_stride}]" for i in range(st.preview_steps)])
        self.episode = -1                  # the number of the current episode (0 = the first)
        self._steps = None                 # the paused loop of the running episode
        self._k = 0
        self._n = 0
        self._obs = np.zeros(n_obs)
        self._point: dict = {}
        self._view = None

    def _check_task(self, sc, p) -> None:
        check_task(sc, p, self.settings.action)

    def _check_view(self) -> None:
        check_view(self._twin.model, self.settings)

    # ---- episodes ----------------------------------------------------------------------
    def _log_path(self, episode: int) -> str:
        try:
            return self._log.format(episode=episode)
        except (KeyError, IndexError, ValueError) as exc:
            raise ScenarioError(f"log = {self._log!r}: a path with at most {{episode}} in it ({exc})") from None

    def _make_driver(self, sc, p) -> ActionDriver:
        inner = prepare(sc, self._twin, p)   # the twin in the scenario's initial state; its closed-loop driver
        if not isinstance(inner, ClosedLoopDriver):
            raise ScenarioError(f"scenario {sc.name!r}: the environment needs a closed-loop scenario")
        st = self.settings
        return ActionDriver(inner, st.action, st.preview_steps * st.preview_stride)

    def _stop(self, status: str, reason: str) -> None:
        """End the running episode's loop (its log finalized with ``status``)."""
        steps, self._steps = self._steps, None
        if steps is not None:
            try:
                steps.throw(StopLoop(status, reason))
            except StopLoop:
                pass

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._closed("reset")
        super().reset(seed=seed)
        if self._steps is not None:
            self._stop("interrupted", f"the environment was reset at t = {self._k * self._dt:g} s, "
                                      f"before the episode's end")
        rng = self.np_random
        self._point = self._rand.sample(rng)
        sc, p = self._rand.resolve(self._point) if self._point else (self._sc, self._p)
        if p != self._twin.params:       # randomized parameters of the twin itself: a twin of this episode's
            self._close_view()
            self._twin.close()
            self._twin = open_twin(p)
        self.episode += 1
        self._driver = self._make_driver(sc, p)
        self._driver.inner.rng = np.random.default_rng(int(rng.integers(2 ** 63)))   # this episode's sensor noise
        sinks = []
        log = None
        if self._log is not None:
            log = self._log_path(self.episode)
            atm = p.gas.atmospheric_pa
            scene = scene_for(self._twin, atm, p.valve.supply_pa - atm)
            sinks.append(EpisodeLog(log, resolved(sc), p.to_dict(), scene))
        self._n = steps_of(sc.duration_s, p.sim.control_dt_s)
        self._dt = p.sim.control_dt_s
        self._stop_at = p.arm.angle_limit_rad - self.settings.stop_margin_rad   # this episode's stops
        self._steps = loop_steps(self._twin, self._driver, self._n, sinks, pause=True)
        self._k = next(self._steps)      # the driver reset, the twin at t = 0
        obs = self._observe()
        return obs, {"episode": self.episode, "t_s": 0.0, "randomized": dict(self._point), "log": log}

    def _observe(self) -> np.ndarray:
        st = self.settings
        obs = np.empty(self._obs.shape)
        obs[:4] = self._driver.observe(self._twin)
        k = self._k
        obs[4:] = self._driver.ref[k:k + st.preview_steps * st.preview_stride + 1:st.preview_stride]
        self._obs = obs
        return obs.copy()

    def _closed(self, what: str) -> None:
        if self._twin is None:
            raise gymnasium.error.ClosedEnvironmentError(f"{what}(): the environment was closed; make a new one")

    def _action(self, action) -> list:
        """``action`` as a list of floats within the space (see the module docstring), or :class:`ActionError`."""
        return checked_action(action, self._low, self._high, self.settings.action)

    def step(self, action):
        self._closed("step")
        if self._steps is None:
            raise gymnasium.error.ResetNeeded("step(): the episode has ended (or none began); call reset() first")
        a = self._action(action)
        driver = self._driver
        driver.action = a
        k = self._k
        rw = self.reward_spec
        truncated = False
        try:
            self._k = next(self._steps)
        except StopIteration:
            self._k, self._steps, truncated = self._n, None, True
        except SimulationDiverged as exc:
            self._steps = None
            self._k = k + 1
            reward = -rw.early_end(self._n - k)
            return self._obs.copy(), reward, True, False, {"t_s": self._k * self._dt, "diverged": str(exc)}
        except BaseException:
            self._steps = None           # the loop has ended (its sinks closed with the fault): reset() to go on
            raise
        obs = self._observe()
        angle = self._twin.angle_rad
        ref = driver.ref_list[self._k]
        u = driver.last.u_v
        effort = rw.effort(u)
        reward = rw.step(ref - angle, effort)
        terminated = not abs(angle) < self._stop_at
        t = self._k * self._dt
        if terminated:
            reward -= rw.early_end(self._n - self._k)
            self._stop("complete", f"episode terminated at t = {t:g} s: the arm reached the mechanical stop "
                                   f"(angle {rad_to_deg(angle):+.2f} deg)")
        # four floats: a vector env gathers each info key of each step into arrays, at a cost per key
        return obs, reward, terminated, truncated, {"t_s": t, "angle_rad": angle, "angle_ref_rad": ref,
                                                    "effort": effort}

    # ---- rendering and closing ------------------------------------------------------------
    def render(self):
        self._closed("render")
        if self.render_mode is None:
            gymnasium.logger.warn("render(): the environment was made without render_mode; "
                                  "pass render_mode='rgb_array'")
            return None
        if self._view is None:
            from pamtwin.render.view import ArmView
            p = self._twin.params
            atm = p.gas.atmospheric_pa
            st = self.settings
            self._view = ArmView(self._twin.model, st.render_width, st.render_height, st.camera, atm,
                                 p.valve.supply_pa - atm, caption_lines=0)
        tw = self._twin
        ref = self._driver.ref_list[min(self._k, len(self._driver.ref_list) - 1)]
        return self._view.draw(tw.data, tw.pressures_pa(), ref).copy()

    def _close_view(self) -> None:
        if self._view is not None:
            self._view.close()
            self._view = None

    def close(self) -> None:
        _OPEN.discard(self)
        if self._twin is None:
            return
        if self._steps is not None:
            self._stop("interrupted", f"the environment was closed at t = {self._k * self._dt:g} s, "
                                      f"before the episode's end")
        self._close_view()
        self._twin.close()
        self._twin = None
        super().close()

    @property
    def command(self):
        """The command of the last control period (:class:`pamtwin.run.drivers.Command`: valve voltages, references)."""
        return self._driver.last

    @property
    def twin(self):
        """The twin of the current episode (read it; stepping it outside the environment breaks the episode)."""
        return self._twin

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


#: The environments not closed yet: closed at interpreter exit, so that an episode's log is finalized even
#: where the environment is still referenced (a cycle is not collected at exit; ``__del__`` may never run).
_OPEN: "weakref.WeakSet[PamArmEnv]" = weakref.WeakSet()


@atexit.register
def _close_open_envs() -> None:
    for env in list(_OPEN):
        try:
            env.close()
        except Exception:   # noqa: BLE001 - at exit, a failure to close one must not stop the others
            pass

