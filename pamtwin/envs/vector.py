"""``PamArmVectorEnv``: N ``pamtwin/PamArm-v0`` environments stepped as one batch.

``gymnasium.make_vec("pamtwin/PamArm-v0", num_envs=N, vectorization_mode="vector_entry_point")``
makes it.  Its N sub-environments are the members of one :class:`pamtwin.batch.Batch`: one
``step`` is one batch step of every member's physics substeps (``mujoco.batch``, MuJoCo's thread
pool, the native PAM kernel), between which the sensors, the observation, the reward and the ends
are computed for all members at once with numpy on the batch's state rows.

Per sub-environment the semantics are :class:`pamtwin.envs.env.PamArmEnv`'s, bit for bit: for the
same seed and actions, sub-environment ``i``'s observations, rewards, terminations and truncations
are those of a ``PamArmEnv`` of the same keywords (``tests/test_vector_env.py``).  What makes it so:
a member starts each episode from the state its twin reaches after the scenario's ``prepare`` (the
batch's members equal single runs, :mod:`pamtwin.batch.core`); the episode's random values, its
sensor-noise generator and their draws are the single environment's, in its order (the noise of
the coming periods drawn ahead in blocks, which gives the same numbers as one draw per period);
the sensors, the rate filter, the valve saturation and play, the reward and the ends are the same
float operations in the same order, on arrays.  The one difference is in words: a diverged
sub-environment's ``info["diverged"]`` may quote a pressure at another muscle length (see the batch).

Keywords: those of ``PamArmEnv`` (``scenario``, ``action``, ``sets``, ``randomize``, the
:class:`~pamtwin.envs.env.EnvSettings` fields) but ``log`` and ``render_mode`` (not supported:
use ``PamArmEnv``), and ``nthread`` (MuJoCo's pool, 0 = all CPUs; the results are the same at any
count) and ``autoreset_mode``: ``NEXT_STEP`` (Gymnasium's default: the step after an episode's
end resets that sub-environment, returns its first observation, reward 0 and no end, and does not
step it) or ``SAME_STEP`` (the ending step resets it and returns the new episode's first
observation; the last one is ``info["final_obs"]``, its info ``info["final_info"]``); ``DISABLED``
is refused.

Actions: ``(N,) + single_action_space.shape`` real numbers; finite ones outside the space are
clipped, any other shape or a NaN, an infinity or a non-real dtype is refused with the single
environment's :class:`~pamtwin.errors.ActionError`, naming the sub-environment (``actions[i]``),
and nothing is stepped.  In the voltage mode the commands are written to the batch for all members
at once; the pressure and residual modes run each member's inner loops (its cascade's H-infinity
loops, or the whole cascade) in Python, as the single environment does.

Infos are arrays, each key with its ``_key`` mask (Gymnasium's convention): a step's ``t_s``,
``angle_rad``, ``angle_ref_rad``, ``effort`` (the sub-environments stepped), ``diverged`` (those that
diverged); a reset's ``episode``, ``t_s``, ``randomized`` (a mapping of arrays) and ``log``.
"""
from __future__ import annotations

import pathlib
from typing import Any, Mapping, Sequence

import numpy as np

from pamtwin.batch.core import Batch
from pamtwin.config import build
from pamtwin.envs.driver import ActionDriver
from pamtwin.envs.env import EnvSettings, action_error, check_task
from pamtwin.envs.randomization import Randomization
from pamtwin.envs.reward import Reward
from pamtwin.errors import ScenarioError
from pamtwin.extras import require
from pamtwin.run.loop import steps_of

gymnasium = require("gymnasium", "gym", "pamtwin.envs")   # the 'gym' extra
from gymnasium import spaces  # noqa: E402
from gymnasium.utils import seeding  # noqa: E402
from gymnasium.vector import AutoresetMode, VectorEnv  # noqa: E402
from gymnasium.vector.utils import batch_space  # noqa: E402

#: The autoreset modes this vector environment runs.
AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)

#: Periods of sensor noise drawn ahead per member.
NOISE_BLOCK = 256

#: The most sub-environments one vector environment holds.
MAX_ENVS = 4096


class PamArmVectorEnv(VectorEnv):
    """N PAM testbed twins as one Gymnasium vector environment, stepped as one batch (see the module).

    Parameters
    ----------
    num_envs : int
        Number of sub-environments, 1 .. :data:`MAX_ENVS`.
    scenario, action, sets, randomize, **settings
        As :class:`pamtwin.envs.env.PamArmEnv`'s (``log`` is not supported).
    nthread : int
        Threads of MuJoCo's pool (0: all CPUs).
    autoreset_mode : AutoresetMode or its value
        ``NEXT_STEP`` (default) or ``SAME_STEP``.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, scenario: str | pathlib.Path = "square-4bar", action: str = "voltage", *,
                 sets: Mapping[str, Any] | None = None, randomize: Mapping[str, Any] | None = None,
                 render_mode: str | None = None, nthread: int = 0,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **settings: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or not 1 <= num_envs <= MAX_ENVS:
            raise ScenarioError(f"num_envs = {num_envs!r}: must be an integer in [1, {MAX_ENVS}]")
        if isinstance(nthread, bool) or not isinstance(nthread, (int, np.integer)) or nthread < 0:
            raise ScenarioError(f"nthread = {nthread!r}: must be an integer >= 0 (0: all CPUs)")
        if render_mode is not None:
            raise ScenarioError(f"render_mode = {render_mode!r}: the vector environment does not render; "
                                f"must be None (render a PamArmEnv)")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in AUTORESET_MODES:
            raise ScenarioError(f"autoreset_mode = {autoreset_mode!r}: must be one of "
                                f"{', '.join(m.name for m in AUTORESET_MODES)} (AutoresetMode or its value)")
        if settings.get("log") is not None:
            raise ScenarioError(f"log = {settings['log']!r}: the vector environment writes no episode logs; "
                                f"must be None (log a PamArmEnv's episodes)")
        self.settings = st = build(EnvSettings, {"action": action, **settings}, "", ScenarioError)
        if not isinstance(scenario, (str, pathlib.Path)):
            raise ScenarioError(f"scenario = {type(scenario).__name__}: must be a bundled scenario name or a scenario "
                                f"file (each episode is resolved from it, as a sweep point is)")
        self.num_envs = n = int(num_envs)
        self.render_mode = None
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self._rand = Randomization(scenario, sets, randomize, st.duration_s)
        self._sc, self._p = self._rand.resolve({})
        check_task(self._sc, self._p, st.action)
        for point in self._rand.extremes():
            check_task(*self._rand.resolve(point), st.action)
        self.batch = Batch([self._sc] * n, nthread=int(nthread), resolved=[self._p] * n)
        try:
            self._setup()
        except BaseException:
            self.batch.close()
            raise

    def _setup(self) -> None:
        st, p, n = self.settings, self._p, self.num_envs
        b = self.batch
        v = p.valve
        self.reward_spec = Reward(st.tracking_weight, st.effort_weight, v.closed_voltage_v, v.max_voltage_v,
                                  p.arm.angle_limit_rad, st.termination_penalty)
        first = ActionDriver(b.members[0].driver, st.action, st.preview_steps * st.preview_stride)
        if st.action == "voltage":
            space = spaces.Box(0.0, v.max_voltage_v, (2,), np.float64)
        elif st.action == "pressure":
            alloc = first.ctrl.torque_loop.allocator
            space = spaces.Box(alloc.p_min_pa, alloc.p_max_pa, (2,), np.float64)
        else:
            space = spaces.Box(-st.residual_limit_nm, st.residual_limit_nm, (1,), np.float64)
        self.single_action_space = space
        self.action_space = batch_space(space, n)
        n_obs = 4 + 1 + st.preview_steps
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float64)
        self.observation_space = batch_space(self.single_observation_space, n)
        #: what each observation entry is (SI units), as PamArmEnv's
        self.observation_names = (["angle_rad", "angle_rate_rad_s", "p1_pa", "p2_pa", "angle_ref_rad"]
                                  + [f"angle_ref_rad[+{(i + 1) * st.preview_stride}]" for i in range(st.preview_steps)])
        self._low, self._high = space.low.copy(), space.high.copy()
        self._n_act = space.shape[0]
        self._offsets = np.arange(st.preview_steps + 1) * st.preview_stride
        self._dt = b.control_dt_s
        m0 = b.members[0]
        ph = m0.physics
        self._ids = list(ph.ids)                     # the valves' actuators: the structure, every member's
        self._pcols = ([a + lay.sensor for a, lay in zip(ph.actadr, ph.layout)] if ph.sensor_lag else None)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._drivers: list[ActionDriver | None] = [None] * n
        self._fresh = [True] * n                      # the member as prepared, never stepped
        self._episode = np.full(n, -1, np.int64)
        self._k = np.zeros(n, np.int64)
        self._n = np.ones(n, np.int64)
        self._stop_at = np.zeros(n)
        self._obs = np.zeros((n, n_obs))
        self._ref = np.zeros((n, 1))
        self._prev = np.zeros(n)                      # the rate filter: the last measured angle, the rate
        self._rate = np.zeros(n)
        self._rate_a = np.zeros(n)
        self._rate_ts = np.ones(n)
        self._angle_std = np.zeros(n)
        self._p_std = np.zeros(n)
        self._quantum = np.zeros(n)
        self._noise = np.zeros((n, NOISE_BLOCK, 3))
        self._noise_at = np.zeros(n, np.int64)
        self._offset = np.zeros((n, 2))
        self._lagged = np.zeros(n, bool)              # pressures read from the sensor's state
        self._umax = np.zeros(n)
        self._play_w = np.zeros(n)
        self._play = np.zeros((n, len(self._ids)))
        self._scheduled: set[int] = set()             # members with payload changes to come
        self._done = np.zeros(n, bool)               # the episode ended: reset at the next step (NEXT_STEP)
        self._started = False
        self.closed = False

    # ---- episodes ----------------------------------------------------------------------
    def _new_episode(self, i: int) -> dict:
        """Sub-environment ``i``'s next episode, as ``PamArmEnv.reset`` starts it; its reset info."""
        st = self.settings
        rng = self._rngs[i]
        point = self._rand.sample(rng)
        sc, p = self._rand.resolve(point) if point else (self._sc, self._p)
        b = self.batch
        if self._fresh[i] and not point:
            m = b.members[i]               # as prepared for this scenario and never stepped
        else:
            m = b.replace(i, sc, p)
        self._fresh[i] = False
        drv = ActionDriver(m.driver, st.action, st.preview_steps * st.preview_stride)
        drv.inner.rng = np.random.default_rng(int(rng.integers(2 ** 63)))
        self._drivers[i] = drv
        self._episode[i] += 1
        self._n[i] = steps_of(sc.duration_s, p.sim.control_dt_s)
        self._k[i] = 0
        self._stop_at[i] = p.arm.angle_limit_rad - st.stop_margin_rad
        drv.reset(m)                       # as the loop: one measurement, the controller reset on it
        angle, omega, p1, p2 = drv.observe(m)
        self._prev[i], self._rate[i] = angle, omega
        self._rate_a[i], self._rate_ts[i] = drv.rate.a, drv.rate.sample_time_s
        inner = drv.inner
        self._angle_std[i], self._p_std[i], self._quantum[i] = inner.angle_std, inner.p_std, inner.quantum
        self._noise_at[i] = NOISE_BLOCK          # drawn at the first step
        ph = m.physics
        self._lagged[i] = bool(ph.sensor_lag) and self._pcols is not None
        self._offset[i] = ph.sensor_offset if ph.any_sensor_offset else (0.0, 0.0)
        self._umax[i] = p.valve.max_voltage_v
        self._play_w[i] = p.valve.hysteresis_v if p.valve.model == "iso6358" else 0.0   # as Twin's
        self._play[i] = p.valve.closed_voltage_v
        if m.payload_changes:
            self._scheduled.add(i)
        else:
            self._scheduled.discard(i)
        ref = drv.ref
        if len(ref) > self._ref.shape[1]:
            grown = np.empty((self.num_envs, len(ref)))
            grown[:, :self._ref.shape[1]] = self._ref
            grown[:, self._ref.shape[1]:] = self._ref[:, -1:]
            self._ref = grown
        self._ref[i, :len(ref)] = ref
        self._ref[i, len(ref):] = ref[-1]
        obs = self._obs[i]
        obs[:4] = (angle, omega, p1, p2)
        obs[4:] = ref[0:st.preview_steps * st.preview_stride + 1:st.preview_stride]
        self._done[i] = False
        return {"episode": int(self._episode[i]), "t_s": 0.0, "randomized": dict(point), "log": None}

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        """Start a new episode in every sub-environment; ``seed``: one int (sub-environment ``i`` gets
        ``seed + i``, as ``SyncVectorEnv``), a sequence of ``num_envs`` ints or Nones, or None."""
        self._check_open("reset")
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ScenarioError(f"seed = {seed!r}: must be an int, None or {n} seeds (one per sub-environment)")
        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i] = seeding.np_random(s)[0]
        infos = [self._new_episode(i) for i in range(n)]
        self._started = True
        return self._obs.copy(), _gather(infos, np.ones(n, bool), n)

    # ---- actions -------------------------------------------------------------------------
    def _actions(self, actions) -> np.ndarray:
        """``actions`` as an ``(N, n)`` float array clipped to the space, or the single env's ActionError."""
        n, k = self.num_envs, self._n_act
        lo, hi, mode = self._low.tolist(), self._high.tolist(), self.settings.action
        if isinstance(actions, (str, bytes, Mapping)):
            raise action_error(actions, f"a {type(actions).__name__}", lo, hi, mode, "actions")
        try:
            arr = actions if isinstance(actions, np.ndarray) else np.asarray(actions)
        except (TypeError, ValueError):
            raise action_error(actions, "not an array of numbers", lo, hi, mode, "actions") from None
        if arr.dtype.kind not in "fiu":
            raise action_error(actions, f"of dtype {arr.dtype}", lo, hi, mode, "actions")
        if arr.shape != (n, k) and not (k == 1 and arr.shape == (n,)):
            raise action_error(actions, f"of shape {arr.shape}, not ({n}, {k}) (one action per sub-environment)",
                               lo, hi, mode, "actions")
        a = arr.astype(np.float64).reshape(n, k)
        finite = np.isfinite(a)
        if not finite.all():
            i = int(np.flatnonzero(~finite.all(axis=1))[0])
            raise action_error(a[i].tolist(), "not finite", lo, hi, mode, f"actions[{i}]")
        return np.minimum(np.maximum(a, self._low), self._high)

    # ---- stepping --------------------------------------------------------------------------
    def step(self, actions):
        self._check_open("step")
        if not self._started:
            raise gymnasium.error.ResetNeeded("step(): call reset() first")
        a = self._actions(actions)
        n = self.num_envs
        rw = self.reward_spec
        rewards = np.zeros(n)
        terminated = np.zeros(n, bool)
        truncated = np.zeros(n, bool)
        reset_infos: dict[int, dict] = {}
        if self.autoreset_mode is AutoresetMode.NEXT_STEP and self._done.any():
            for i in np.flatnonzero(self._done).tolist():
                reset_infos[i] = self._new_episode(i)
        stepped = np.ones(n, bool)
        if reset_infos:
            stepped[list(reset_infos)] = False
        idx = np.flatnonzero(stepped)
        infos: dict[str, Any] = {}
        if len(idx):
            info = self._step(idx, a, rewards, terminated, truncated, rw)
            infos.update(info)
        if reset_infos:
            mask = ~stepped
            merged = _gather([reset_infos[i] for i in sorted(reset_infos)], mask, n)
            for key, val in merged.items():
                if key in infos and not key.startswith("_"):     # t_s: both
                    infos[key] = np.where(mask, val, infos[key])
                    infos["_" + key] = infos["_" + key] | mask
                elif key not in infos:
                    infos[key] = val
        ended = terminated | truncated
        if self.autoreset_mode is AutoresetMode.NEXT_STEP:
            self._done = ended.copy()
            obs = self._obs.copy()
        else:
            obs = self._obs.copy()
            if ended.any():
                ids = np.flatnonzero(ended)
                final_info = {k: v for k, v in infos.items()}
                infos = dict(infos)
                final_obs = np.full(n, None, dtype=object)
                for i in ids.tolist():
                    final_obs[i] = obs[i].copy()
                new = [self._new_episode(i) for i in ids.tolist()]
                for i in ids.tolist():
                    obs[i] = self._obs[i]
                infos.update({"final_obs": final_obs, "_final_obs": ended.copy(),
                              "final_info": final_info, "_final_info": ended.copy()})
                merged = _gather(new, ended, n)
                for key, val in merged.items():
                    if key in infos and not key.startswith("_") and key not in ("final_obs", "final_info"):
                        infos[key] = np.where(ended, val, infos[key])
                        infos["_" + key] = infos["_" + key] | ended
                    elif key not in infos:
                        infos[key] = val
        return obs, rewards, terminated, truncated, infos

    def _step(self, idx: np.ndarray, a: np.ndarray, rewards, terminated, truncated, rw: Reward) -> dict:
        """One period of the members ``idx`` with the clipped actions ``a``: their rewards, ends, infos."""
        b = self.batch
        members = b.members
        mode = self.settings.action
        k = self._k[idx]
        ai = a[idx]
        if self._scheduled:
            b.apply_payload_changes([members[i] for i in idx.tolist() if i in self._scheduled])
        if mode == "voltage":
            u = ai                                           # the command's valve voltages (effort) ...
            umax = self._umax[idx][:, None]
            x = np.where(u > umax, umax, np.where(u > 0.0, u, 0.0))   # ... saturated as Twin.step does
            w = self._play_w[idx]
            if w.any():
                y = self._play[idx]
                h = (0.5 * w)[:, None]
                y = np.where(x > y + h, x - h, np.where(x < y - h, x + h, y))
                y = np.where(w[:, None] > 0.0, y, x)
                self._play[idx] = y
                x = np.where(y > umax, umax, np.where(y > 0.0, y, 0.0))
            ctrl = b.batch.bind("ctrl")
            for j, c in enumerate(self._ids):
                ctrl[idx, c] = x[:, j]
        else:
            u = np.empty((len(idx), 2))
            dt = self._dt
            obs = self._obs
            for j, i in enumerate(idx.tolist()):
                drv = self._drivers[i]
                m = members[i]
                o = obs[i]
                drv.meas = (float(o[0]), float(o[1]), float(o[2]), float(o[3]))
                drv.action = ai[j].tolist()
                cmd = drv(int(k[j]) * dt, m)
                m.command(cmd)
                u[j] = cmd.u_v
        failed = b.step(idx)
        k1 = k + 1
        self._k[idx] = k1
        with np.errstate(invalid="ignore", over="ignore"):
            obs = self._observe(idx, k1)
            angle = b.batch.bind("qpos")[idx, 0]
            ref = self._ref[idx, k1]
            c, span = rw.closed_v, rw.span_v
            xs = (u - c) / span
            effort = xs[:, 0] * xs[:, 0]
            for j in range(1, xs.shape[1]):
                effort = effort + xs[:, j] * xs[:, j]
            effort = effort / xs.shape[1]
            e = ref - angle
            r = -(rw.tracking_weight * e * e + rw.effort_weight * effort)
            term = ~(np.abs(angle) < self._stop_at[idx])
        trunc = k1 >= self._n[idx]
        if rw.termination_penalty is not None:
            pen = np.full(len(idx), float(rw.termination_penalty))
        else:
            pen = rw.worst_step * (self._n[idx] - k1)
        r = np.where(term, r - pen, r)
        diverged = None
        if failed:
            diverged = np.full(self.num_envs, None, dtype=object)
            pos = {i: j for j, i in enumerate(idx.tolist())}
            for i, exc in failed.items():
                j = pos[i]
                r[j] = -rw.early_end(int(self._n[i] - k[j]))
                term[j], trunc[j] = True, False
                obs[j] = self._obs[i]                 # the last good observation
                diverged[i] = str(exc)
        self._obs[idx] = obs
        rewards[idx] = r
        terminated[idx] = term
        truncated[idx] = trunc
        n = self.num_envs
        mask = np.zeros(n, bool)
        mask[idx] = True
        t = np.zeros(n)
        t[idx] = k1 * self._dt
        infos = {"t_s": t, "_t_s": mask}
        for key, val in (("angle_rad", angle), ("angle_ref_rad", ref), ("effort", effort)):
            arr = np.zeros(n)
            arr[idx] = val
            infos[key], infos["_" + key] = arr, mask.copy()
        if diverged is not None:
            dmask = np.array([x is not None for x in diverged])
            for key in ("angle_rad", "angle_ref_rad", "effort"):
                infos["_" + key] &= ~dmask
            infos["diverged"], infos["_diverged"] = diverged, dmask
        return infos

    def _observe(self, idx: np.ndarray, k: np.ndarray) -> np.ndarray:
        """The observation of the members ``idx`` at period ``k``: ``ActionDriver.observe`` and the preview."""
        b = self.batch
        angle = b.batch.bind("qpos")[idx, 0].copy()
        if self._pcols is not None and self._lagged[idx].all():
            p = b.batch.bind("act")[idx][:, self._pcols]
        else:
            p = np.empty((len(idx), 2))
            for j, i in enumerate(idx.tolist()):
                m = self.batch.members[i]
                p[j] = m.sensor_pressures_pa(self._drivers[i].inner.sensor_at_valve)
        off = self._offset[idx]
        if off.any():
            p = np.where(off != 0.0, p + off, p)
        a_std, p_std, q = self._angle_std[idx], self._p_std[idx], self._quantum[idx]
        if a_std.any() or p_std.any():
            z = self._draw(idx)
            angle = np.where(a_std != 0.0, angle + a_std * z[:, 0], angle)
        if q.any():
            safe = np.where(q != 0.0, q, 1.0)
            angle = np.where(q != 0.0, q * np.floor(angle / safe + 0.5), angle)
        if p_std.any():
            p = np.where((p_std != 0.0)[:, None], p + p_std[:, None] * z[:, 1:], p)
        raw = (angle - self._prev[idx]) / self._rate_ts[idx]
        self._prev[idx] = angle
        rate = self._rate[idx]
        rate = rate + self._rate_a[idx] * (raw - rate)
        self._rate[idx] = rate
        obs = np.empty((len(idx), self._obs.shape[1]))
        obs[:, 0] = angle
        obs[:, 1] = rate
        obs[:, 2:4] = p
        obs[:, 4:] = self._ref[idx[:, None], k[:, None] + self._offsets]
        return obs

    def _draw(self, idx: np.ndarray) -> np.ndarray:
        """This period's sensor noise of the members ``idx`` (angle, p1, p2), from each one's generator in
        ``ClosedLoopDriver.measure``'s order; blocks of :data:`NOISE_BLOCK` periods drawn ahead."""
        at = self._noise_at[idx]
        if (at >= NOISE_BLOCK).any():
            for i in idx[at >= NOISE_BLOCK].tolist():
                cols = ([0] if self._angle_std[i] else []) + ([1, 2] if self._p_std[i] else [])
                block = np.zeros((NOISE_BLOCK, 3))
                block[:, cols] = self._drivers[i].inner.rng.standard_normal(NOISE_BLOCK * len(cols)).reshape(
                    NOISE_BLOCK, len(cols))
                self._noise[i] = block
            self._noise_at[idx[at >= NOISE_BLOCK]] = 0
            at = self._noise_at[idx]
        z = self._noise[idx, at]
        self._noise_at[idx] = at + 1
        return z

    # ---- closing --------------------------------------------------------------------------
    def _check_open(self, what: str) -> None:
        if self.closed:
            raise gymnasium.error.ClosedEnvironmentError(f"{what}(): the environment was closed; make a new one")

    def close_extras(self, **kwargs: Any) -> None:
        self.batch.close()

    def __del__(self):
        try:
            if not getattr(self, "closed", True):
                self.close()
        except Exception:
            pass


def _gather(infos: Sequence[dict], mask: np.ndarray, n: int) -> dict:
    """Per-sub-environment info dicts (of the members where ``mask``, in order) as Gymnasium's arrays."""
    out: dict[str, Any] = {}
    where = np.flatnonzero(mask)
    keys: list[str] = []
    for info in infos:
        keys += [k for k in info if k not in keys]
    for key in keys:
        vals = [info.get(key) for info in infos]
        present = np.zeros(n, bool)
        present[where] = [key in info for info in infos]
        if all(isinstance(v, dict) or v is None for v in vals) and any(isinstance(v, dict) for v in vals):
            out[key] = _gather([v or {} for v in vals], mask, n)
        else:
            kinds = {type(v) for v in vals if key}
            if kinds <= {int}:
                arr = np.zeros(n, np.int64)
            elif kinds <= {int, float}:
                arr = np.zeros(n)
            else:
                arr = np.full(n, None, dtype=object)
            for i, v in zip(where.tolist(), vals):
                arr[i] = v
            out[key] = arr
        out["_" + key] = present
    return out
