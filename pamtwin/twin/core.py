"""The digital twin: MJCF arm + PAM physics injected through MuJoCo callbacks.

State
-----
Each PAM actuator has one activation ``act``.  It holds the muscle's
*polytropic gas content* ``theta = p (V/V_ref)^gamma`` (Pa), from which the
pressure is ``p = theta (V_ref / V(s))^gamma``; ``V_ref`` is the muscle's
volume at rest length plus its tube.  Eq. (3) transformed to this variable
reads ``dtheta/dt = gamma r T q theta / (p V)``: the compression term
``p dV/ds sdot`` drops out, so with the valve closed theta is constant and
``p V^gamma`` is conserved exactly by any integrator, while pressure and
arm remain one MuJoCo state (``mj_getState`` captures both).  The pressure
itself is exposed as a user sensor and through :meth:`Twin.pressures_pa`.

Force
-----
The muscle tension of eq. (6) is the actuator's bias, negative because a
muscle pulls on its tendon.  The MJCF declares ``biastype="user"``; where
MuJoCo runs all actuator dynamics before any force (probed once), the twin
compiles the PAM actuators with an affine bias whose constant term the
first PAM dyn callback sets to the force of the current evaluation, which
spares one Python call per actuator and step.  Each twin therefore
compiles its own model and its physics serves only its own MjData (see
:mod:`pamtwin.twin.kernels`).

Layout: the laws live in :mod:`pamtwin.physics`, their fast scalar kernels
in :mod:`pamtwin.twin.kernels`, the MJCF edits in :mod:`pamtwin.twin.model`.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib
from collections import deque
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

import pamtwin.twin.callbacks as callbacks
from pamtwin.config import nearest
from pamtwin.errors import ParameterError, SimulationDiverged
from pamtwin.params import MODELS_DIR, TestbedParams, load_params, with_overrides
from pamtwin.physics import elements, line, muscle
from pamtwin.robot import robot_of_model
from pamtwin.twin.kernels import make_physics
from pamtwin.twin.model import PAM_CLASS, add_joint_friction, set_payload_mass, configure_pam_actuators, pam_actuators, testbed_mechanics

DEFAULT_MODEL = MODELS_DIR / "testbed" / "scene.xml"
_INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
_STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION  # includes act, ctrl and qfrc_applied
_DSBL_SENSOR = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
__all__ = ["DEFAULT_MODEL", "Twin", "TwinState"]


@dataclasses.dataclass(frozen=True)
class TwinState:
    """A full snapshot: MuJoCo's integration state plus the twin's own clocks and buffers."""
    mj: np.ndarray
    step_count: int
    payload_kg: float
    payload_events: tuple
    delay: tuple
    p_cmd: tuple
    play: tuple = ()


class Twin:
    """The PAM testbed twin: one MuJoCo model with its own pneumatic physics.

    Parameters
    ----------
    params : TestbedParams, str or Path, optional
        Parameters, or a YAML file; default ``models/testbed/params/bench.yaml``.
    model : str or Path, optional
        MJCF file; default ``models/testbed/testbed.xml``.  Every actuator of class
        ``pam`` gets the physics and needs an entry under ``muscles`` in the
        parameters.
    overrides : mapping, optional
        Dotted parameter overrides, e.g. ``{"arm.payload_kg": 1.0}``.

    Examples
    --------
    >>> from pamtwin import Twin
    >>> tw = Twin()
    >>> tw.reset(angle_rad=0.0, pressures_pa=[4e5, 4e5])
    >>> for _ in range(100):
    ...     tw.step([6.0, 4.0])
    >>> bool(tw.angle_rad > 0)
    True
    """

    def __init__(self, params: TestbedParams | str | pathlib.Path | None = None,
                 model: str | pathlib.Path | None = None, overrides: Mapping[str, Any] | None = None):
        if params is None or isinstance(params, (str, pathlib.Path)):
            params = load_params(params, overrides)
        elif overrides:
            params = with_overrides(params, overrides)
        self.params = params
        model_path = pathlib.Path(model or DEFAULT_MODEL)
        if not model_path.is_file():
            raise ParameterError(f"model {model_path}: file not found")
        try:
            spec = mujoco.MjSpec.from_file(str(model_path))
        except Exception as exc:  # MuJoCo reports XML errors as ValueError with a long text
            raise ParameterError(f"model {model_path}: {str(exc).splitlines()[0]}") from None
        names = pam_actuators(spec)
        if not names:
            raise ParameterError(f"model {model_path}: has no actuator of class '{PAM_CLASS}'")
        for n in names:
            if n not in params.muscles:
                raise ParameterError(f"muscles: no entry for PAM actuator '{n}' of {model_path.name}; "
                                     f"entries: {', '.join(params.muscles)}")
        for n in params.muscles:
            if n not in names:
                raise ParameterError(f"muscles.{n}: no PAM actuator of that name in {model_path.name}{nearest(n, names)}")
        #: the package's robot description of this model (:mod:`pamtwin.robot`), or None for a model of the user's
        self.robot = robot_of_model(model_path)
        self.is_testbed = _has(spec.body, "arm") and _has(spec.joint, "hinge") and _has(spec.body, "payload")
        if self.is_testbed:
            testbed_mechanics(spec, params)
        dyn_first = callbacks.dyn_runs_before_bias()
        # the kernel: the C one where asked for and built (pamtwin.twin.native), else the Python one
        self.kernel = params.sim.kernel
        if self.kernel == "native":
            from pamtwin.twin import native
            if not native.available():
                native.tell_unavailable()
                self.kernel = "python"
        is_native = self.kernel == "native"
        # the native kernel never writes the model: its forces go through the bias callback
        affine = dyn_first and not is_native
        configure_pam_actuators(spec, names, params, affine_bias=affine)
        if self.is_testbed and params.arm.friction_model == "lugre":
            add_joint_friction(spec, "hinge", affine_bias=affine)
        if is_native:
            udadr = spec.nuserdata       # the kernel's per-evaluation scratch follows the model's own user data
            spec.nuserdata = udadr + native.userdata_size(len(names))
        spec.option.timestep = params.sim.physics_dt_s
        spec.option.integrator = _INTEGRATORS[params.sim.integrator]
        # a private model per twin, and physics bound to this twin's MjData (see pamtwin.twin.kernels)
        self.model = callbacks.compile_spec(spec)
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)   # for mj_setConst only, which evaluates no actuation
        if is_native:
            from pamtwin.twin.native.physics import make_native_physics
            self.physics = make_native_physics(self.model, self.data, params, names, udadr)
        else:
            self.physics = make_physics(self.model, self.data, params, names)
        self.physics.eval_in_dyn = dyn_first
        callbacks.register(self.model, self.physics)
        self.n_muscles = len(names)
        self.substeps = int(round(params.sim.control_dt_s / params.sim.physics_dt_s))
        self._opt = self.model.opt   # a view on the model's options, looked up once
        self.control_dt_s = params.sim.control_dt_s
        m = self.model
        self._joint = 0
        self._payload_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload") if self.is_testbed else -1
        self._payload_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "payload") if self.is_testbed else -1
        self._payload_rgba = m.geom_rgba[self._payload_geom].copy() if self.is_testbed else None
        # the lumped line delays the valve command by L/c; the two-node line has its own dynamics
        self.delays_s = tuple(0.0 if two else line.transport_delay_s(L, params.line.sound_speed_m_s)
                              for L, two in zip(self.physics.tube_length_m, self.physics.two_node))
        self._closed = params.valve.closed_voltage_v
        self._umax = params.valve.max_voltage_v
        self._any_delay = any(self.delays_s)
        # the native kernel's twin leaves the model's options alone while stepping (the sensors then
        # run at every evaluation, in C, for less than toggling the flag costs); the Python kernel's
        # twin skips MuJoCo's sensor stage between control periods
        self._skip_sensors = not is_native
        self._limit = 20.0 * self.physics.ps
        self._check_adrs = tuple(adr + j for adr, two in zip(self.physics.actadr, self.physics.two_node)
                                 for j in ((0, 1) if two else (0,)))
        self._period = None
        if is_native and not self._any_delay and self._joint == 0:
            try:
                self._period = native.Period(self.model, self.data, self.substeps, self._limit, self.control_dt_s)
            except RuntimeError as exc:   # mj_step not found: the period runs in Python
                native.tell_unavailable(f"one C call per control period is unavailable ({exc})")
        self.step_count = 0
        self._dirty = False
        self._cache = None
        self._cache_key = -1
        self._sensed = None
        self.payload_kg = 0.0
        self._events: list[tuple[float, float]] = []
        self._delay: deque = deque()
        self._last_u = [self._closed] * self.n_muscles
        self._play_width = params.valve.hysteresis_v if params.valve.model == "iso6358" else 0.0
        self._play = [self._closed] * self.n_muscles
        self.reset()

    # ---- lifecycle --------------------------------------------------------
    def close(self) -> None:
        """Detach this twin's physics from the process-global callbacks."""
        callbacks.unregister(self.model)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            callbacks.unregister(self.model)
        except Exception:
            pass

    # ---- setup --------------------------------------------------------------
    def reset(self, angle_rad: float = 0.0, velocity_rad_s: float = 0.0,
              pressures_pa: Sequence[float] | None = None, payload_kg: float | None = None) -> None:
        """Reset to an initial state; pressures are absolute (default: atmospheric)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        if self.is_testbed or m.nq:
            d.qpos[self._joint] = angle_rad
            d.qvel[self._joint] = velocity_rad_s
        self.step_count = 0
        if self._period is not None:
            self._period.handle.count = 0       # its own copy, for the time check in C
        self._events = []
        self._delay.clear()
        self.physics.p_cmd = [None] * self.n_muscles
        d.ctrl[:] = 0.0
        for i in self.physics.ids:
            d.ctrl[i] = self._closed
        self._last_u = [self._closed] * self.n_muscles
        self._play = [self._closed] * self.n_muscles
        self.set_payload(self.params.arm.payload_kg if payload_kg is None else payload_kg)
        p = [self.params.gas.atmospheric_pa] * self.n_muscles if pressures_pa is None else list(pressures_pa)
        self._check_len(p, "pressures_pa")
        self.set_pressures(p)

    def set_pressures(self, pressures_pa: Sequence[float]) -> None:
        """Set the muscle pressures (absolute, Pa) at the current pose."""
        d = self.data
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_tendon(self.model, d)
        mujoco.mj_transmission(self.model, d)
        for k, p in enumerate(pressures_pa):
            if not (p > 0 and math.isfinite(p)):
                raise ParameterError(f"pressure of {self.physics.names[k]} = {p!r}: must be a finite absolute pressure > 0 Pa")
            if self.physics.nonideal:
                self._set_bench_states(k, float(p))
                continue
            d.act[self.physics.actadr[k]] = self.physics.content(float(p), self.physics.length(d, k), k)
            if self.physics.two_node[k]:
                d.act[self.physics.actadr[k] + 1] = float(p)
        with callbacks.LOCK:
            mujoco.mj_forward(self.model, d)
        self._dirty = False
        self._cache = None

    def _set_bench_states(self, k: int, p: float) -> None:
        """Muscle ``k`` at rest at pressure ``p`` with the non-idealities' states at equilibrium.

        The spool sits at the valve's command, the sensor reads ``p``, the
        braid's friction force is 0, the joint's bristles are relaxed, and an
        elastic attachment is stretched until it carries the muscle's tension
        (solved with :func:`scipy.optimize.brentq`).
        """
        ph, d = self.physics, self.data
        lay, a = ph.layout[k], ph.actadr[k]
        path = float(d.actuator_length[ph.ids[k]] - ph.offset[k])
        s = path
        if lay.length >= 0:
            from scipy.optimize import brentq

            def balance(x):
                f6 = ph.muscle_force(p, x, k)
                return ph.kt * (path - x) - (f6 if f6 > 0.0 else 0.0)
            lo = path - 0.05
            s = brentq(balance, lo, path, xtol=1e-15) if balance(lo) > 0.0 > balance(path) else path
            d.act[a + lay.length] = s
        d.act[a] = ph.content(p, s, k)
        if lay.node >= 0:
            d.act[a + lay.node] = p
        if lay.spool >= 0:
            d.act[a + lay.spool] = float(d.ctrl[ph.ids[k]])
            d.act[a + lay.spool + 1] = 0.0
        if lay.sensor >= 0:
            d.act[a + lay.sensor] = p
        if lay.braid >= 0:
            d.act[a + lay.braid] = 0.0
        if ph.lugre:
            d.act[ph.jf_adr] = 0.0

    def sensor_pressures_pa(self, at_valve: bool | None = None) -> list[float]:
        """What the pressure sensors read, Pa (absolute): at the valve end of the tube or at the muscle
        (default: ``line.pressure_sensor``), through their lag and with their offsets.

        Without a sensor lag or offset it is exactly :meth:`valve_end_pressures_pa` or :meth:`pressures_pa`.
        """
        ph = self.physics
        if at_valve is None:
            at_valve = ph.sensor_at_valve
        read, sensed = self._cache, self._sensed
        if read is not None and self._cache_key == self.step_count:
            # the closed loop's controller and the log's muscle topics both read the sensors of one state:
            # kept beside the readout of that state (the reference held keeps the tuple's identity unique)
            if sensed is not None and sensed[0] is read and sensed[1] == at_valve:
                return list(sensed[2])
        else:
            read = None
        p = self._sensor_pressures(ph, at_valve)
        if read is not None:
            self._sensed = (read, at_valve, p)
            return list(p)
        return p

    def _sensor_pressures(self, ph, at_valve: bool) -> list[float]:
        if ph.sensor_lag:
            act = self.data.act.tolist()
            p = [act[ph.actadr[k] + ph.layout[k].sensor] for k in range(self.n_muscles)]
        else:
            p = self.valve_end_pressures_pa() if at_valve else self.pressures_pa()
        if ph.any_sensor_offset:
            p = [x + o for x, o in zip(p, ph.sensor_offset)]
        return p

    def set_payload(self, mass_kg: float) -> None:
        """Change the payload mass now (0 = none), recomputing MuJoCo's derived constants.

        ``mj_setConst`` runs on a scratch ``MjData``: on the live one it would reset ``qpos``.
        """
        if not self.is_testbed:
            return
        set_payload_mass(self.model, self._scratch, self._payload_body,
                         [(self._payload_geom, self._payload_rgba)], mass_kg)
        self.payload_kg = float(mass_kg)

    def set_external_torque(self, torque_nm: float) -> None:
        """Apply an external torque to the joint (N m, positive lifts the arm) until changed.

        It is MuJoCo's ``qfrc_applied``, so it is part of the saved state.
        """
        if not math.isfinite(torque_nm):
            raise ParameterError(f"external torque = {torque_nm!r}: must be finite")
        self.data.qfrc_applied[self._joint] = float(torque_nm)

    def schedule_payload(self, t_s: float, mass_kg: float) -> None:
        """Change the payload mass when the simulated time reaches ``t_s``."""
        self._events.append((float(t_s), float(mass_kg)))
        self._events.sort()

    # ---- stepping -------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self.step_count * self.control_dt_s

    def step(self, u_v: Sequence[float] | None = None, pressures_pa: Sequence[float] | None = None) -> None:
        """Advance one control period with valve voltages ``u_v`` (V), or with prescribed pressures.

        Voltages are clipped to the valve's range.  With ``pressures_pa`` the
        valves are bypassed and each muscle follows its pressure through a
        first-order source of time constant ``pamtwin.twin.kernels.PRESSURE_SOURCE_TAU_S``.
        With the lumped line model a tube delays the valve command by L/c, at
        physics-step resolution; the two-node model has its own dynamics.
        On the Python kernel MuJoCo's sensor stage is skipped while stepping
        (nothing reads it between control periods; the flag is set and put
        back around the period); :meth:`sensors` evaluates it on demand.  On
        the native kernel nothing of the model is written while stepping.
        """
        m, d, ph = self.model, self.data, self.physics
        n = self.n_muscles
        if self._events and self._events[0][0] <= self.time_s + 1e-12:
            while self._events and self._events[0][0] <= self.time_s + 1e-12:
                self.set_payload(self._events.pop(0)[1])
        if pressures_pa is not None:
            self._check_len(pressures_pa, "pressures_pa")
            ph.p_cmd = [float(p) for p in pressures_pa]
            u_v = [self._closed] * n
        elif ph.p_cmd[0] is not None:
            ph.p_cmd = [None] * n
        if u_v is None:
            u_v = self._last_u if self._last_u is not None else self._period.u[:n]
        elif len(u_v) != n:
            self._check_len(u_v, "u_v")
        period = self._period
        if period is not None:
            # the native kernel's period in one C call: the saturation below into ctrl, the physics
            # steps and the checks of _check (pamtwin.twin.native.Period)
            if self._play_width:
                umax = self._umax
                self._last_u = [umax if x > umax else (0.0 if not x > 0.0 else float(x)) for x in u_v]
                self._play = u_v = [elements.play(y, x, self._play_width) for y, x in zip(self._play, self._last_u)]
            else:
                self._last_u = None        # the saturated commands held are the handle's
            period.u[0:n] = u_v
            with callbacks.LOCK:       # no compile may unhook the callbacks mid-step (see callbacks.LOCK)
                rc = period.run(period.ref)
            self.step_count += 1
            self._dirty = True
            self._cache = None
            if rc:
                if rc < 0:
                    raise RuntimeError("the native kernel has no physics registered for this twin's model")
                self._check(d)
            return
        umax = self._umax
        u = [umax if x > umax else (0.0 if not x > 0.0 else float(x)) for x in u_v]
        self._last_u = u
        if self._play_width:
            # the spool's play against its set-point (pamtwin.physics.elements.play), once per control period
            self._play = [elements.play(y, x, self._play_width) for y, x in zip(self._play, u)]
            u = self._play
        ids = ph.ids
        ctrl = d.ctrl
        opt = self._opt
        skip = self._skip_sensors
        if skip:
            flags = opt.disableflags
            opt.disableflags = flags | _DSBL_SENSOR
        try:
            with callbacks.LOCK:   # no compile may unhook the callbacks mid-step (see callbacks.LOCK)
                if self._any_delay:
                    t0 = self.time_s
                    self._delay.append((t0, u))
                    dt = m.opt.timestep
                    for sub in range(self.substeps):
                        t = t0 + sub * dt
                        for k, i in enumerate(ids):
                            ctrl[i] = self._delayed(t - self.delays_s[k], k)
                        mujoco.mj_step(m, d)
                else:
                    for k, i in enumerate(ids):
                        ctrl[i] = u[k]
                    mujoco.mj_step(m, d, self.substeps)
        finally:
            if skip:
                opt.disableflags = flags
        self.step_count += 1
        self._dirty = True
        self._cache = None
        self._check(d)

    def _sync(self) -> None:
        """Recompute position-dependent quantities (muscle lengths) after stepping.

        ``mj_step`` leaves ``actuator_length`` at the start of its last
        substep; readers need it at the current ``qpos``.
        """
        if self._dirty:
            # the chain actuator_length depends on, not the whole position stage (4x cheaper);
            # the next mj_step recomputes everything else anyway
            m, d = self.model, self.data
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_tendon(m, d)
            mujoco.mj_transmission(m, d)
            self._dirty = False

    def _delayed(self, t: float, k: int) -> float:
        """The command of muscle ``k`` issued at the latest control instant <= ``t``."""
        buf = self._delay
        horizon = self.time_s - max(self.delays_s) - self.control_dt_s
        while len(buf) > 1 and buf[1][0] <= horizon:
            buf.popleft()
        val = self._closed
        for ti, ui in buf:
            if ti > t + 1e-12:
                break
            val = ui[k]
        return val

    def _check(self, d) -> None:
        # MuJoCo answers a bad acceleration by resetting mjData, which sets time to 0
        if d.time < 0.5 * self.step_count * self.control_dt_s:
            raise SimulationDiverged(self.time_s, "MuJoCo reported a bad acceleration and reset the state")
        q, w = d.qpos.item(0), d.qvel.item(0)
        if not (math.isfinite(q) and math.isfinite(w)):
            raise SimulationDiverged(self.time_s, f"joint state is not finite (angle {q}, velocity {w})")
        limit = self._limit
        act = d.act.tolist()
        for adr in self._check_adrs:      # every content and valve-end pressure in range: nothing to say
            if not (0.0 < act[adr] < limit):
                break
        else:
            return
        ph = self.physics
        for k, adr in enumerate(ph.actadr):
            if ph.two_node[k] and not (0.0 < act[adr + 1] < limit):
                raise SimulationDiverged(self.time_s, f"pressure at the valve end of {ph.names[k]}'s tube "
                                                      f"= {act[adr + 1]:.4g} Pa is unphysical")
            th = act[adr]
            if not (0.0 < th < limit):
                p = ph.pressure_k(d, k)
                if not (0.0 < p < limit):
                    raise SimulationDiverged(self.time_s, f"pressure of {ph.names[k]} = {p:.4g} Pa is unphysical")


    def _check_len(self, x, name):
        if len(x) != self.n_muscles:
            raise ParameterError(f"{name}: expected {self.n_muscles} values (one per PAM actuator), got {len(x)}")

    # ---- reading --------------------------------------------------------------
    @property
    def angle_rad(self) -> float:
        return float(self.data.qpos[self._joint])

    @property
    def velocity_rad_s(self) -> float:
        return float(self.data.qvel[self._joint])

    def pressures_pa(self) -> list[float]:
        """Absolute muscle pressures at the current state, Pa."""
        return list(self._read()[0])

    def lengths_m(self) -> list[float]:
        """Muscle lengths at the current state, m."""
        return list(self._read()[1])

    def forces_n(self) -> list[float]:
        """Muscle tensions (>= 0) at the current state, eq. (6), N."""
        return list(self._read()[2])

    def gas_mass_kg(self) -> list[float]:
        """Gas mass of each muscle (and its tube), kg, consistent with the polytropic law.

        ``m = rho_ref V_ref (theta / p_ref)^(1/gamma)`` with the reference state
        at atmospheric pressure and the gas temperature: for gamma = 1 it is
        exactly the ideal-gas mass ``pV/(rT)`` of eq. (2).
        """
        ph, d = self.physics, self.data
        out = []
        for k in range(self.n_muscles):
            m = muscle.gas_mass_kg(float(d.act[ph.actadr[k]]), ph.vref[k], ph.p0, ph.rt, ph.gamma)
            if ph.two_node[k]:
                # the valve-end node is rigid: its content is its pressure
                m += muscle.gas_mass_kg(float(d.act[ph.actadr[k] + 1]), ph.vnode[k], ph.p0, ph.rt, ph.gamma)
            out.append(float(m))
        return out

    def valve_end_pressures_pa(self) -> list[float]:
        """Pressure at the valve end of each tube (= muscle pressure without a two-node tube), Pa."""
        ph, d = self.physics, self.data
        self._sync()
        return [float(d.act[ph.actadr[k] + 1]) if ph.two_node[k] else float(ph.pressure_k(d, k))
                for k in range(self.n_muscles)]

    def sensors(self) -> dict:
        """Named sensor readings at the current state, SI (pressures absolute, forces as MuJoCo signs them)."""
        m, d = self.model, self.data
        with callbacks.LOCK:
            mujoco.mj_forward(m, d)
        return {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, k): float(d.sensordata[m.sensor_adr[k]])
                for k in range(m.nsensor)}

    def readout(self) -> tuple[list[float], list[float], list[float]]:
        """Pressures (Pa, absolute), muscle lengths (m) and tensions (N) at the current state, in one pass."""
        ps, ss, fs = self._read()
        return list(ps), list(ss), list(fs)

    def _read(self):
        """The readout of the current state, computed once per state (step, reset or set_state)."""
        if self._cache is not None and self._cache_key == self.step_count:
            return self._cache
        self._sync()
        period = self._period
        if period is not None:
            # the native kernel's readout in one C call (pam_readout: the laws below, the same bits)
            period.read(period.ref)
            out = period.out[:3 * self.n_muscles]
            self._cache, self._cache_key = (out[0::3], out[1::3], out[2::3]), self.step_count
            return self._cache
        ph, d = self.physics, self.data
        act = d.act.tolist()
        lengths = d.actuator_length.tolist()
        ps, ss, fs = [], [], []
        if ph.nonideal:
            vel = d.actuator_velocity.tolist()
            for k, i in enumerate(ph.ids):
                p, s, _, t, _ = ph.muscle_state(act, lengths[i] - ph.offset[k], vel[i], k)
                ps.append(p)
                ss.append(s)
                fs.append(t)
            self._cache, self._cache_key = (ps, ss, fs), self.step_count
            return self._cache
        # PamPhysics.pressure and PamPhysics.tension, inlined: the two extra method calls per
        # muscle cost about as much as the rest of the readout (measured 1.7 -> 3.6 us per
        # control period); tests/test_kernels.py pins the readout to the laws
        for k, i in enumerate(ph.ids):
            s = lengths[i] - ph.offset[k]
            p = act[ph.actadr[k]] * (ph.vref[k] / (ph.volume(s) + ph.vtube[k])) ** ph.gamma
            f = (p - ph.p0) * ph.force_gain(s)
            ps.append(p)
            ss.append(s)
            fs.append(f if f > 0.0 else 0.0)
        self._cache, self._cache_key = (ps, ss, fs), self.step_count
        return self._cache

    # ---- state ---------------------------------------------------------------
    def get_state(self) -> TwinState:
        """A snapshot from which :meth:`set_state` resumes bit for bit."""
        m, d = self.model, self.data
        buf = np.empty(mujoco.mj_stateSize(m, _STATE_SPEC))
        mujoco.mj_getState(m, d, buf, _STATE_SPEC)
        return TwinState(buf, self.step_count, self.payload_kg, tuple(self._events),
                         tuple((t, tuple(u)) for t, u in self._delay), tuple(self.physics.p_cmd), tuple(self._play))

    def set_state(self, st: TwinState) -> None:
        m, d = self.model, self.data
        self.set_payload(st.payload_kg)
        mujoco.mj_setState(m, d, st.mj, _STATE_SPEC)
        self._dirty = False
        self._cache = None
        self.step_count = st.step_count
        if self._period is not None:
            self._period.handle.count = st.step_count
        self._events = list(st.payload_events)
        self._delay = deque((t, list(u)) for t, u in st.delay)
        self.physics.p_cmd = list(st.p_cmd)
        if st.play:
            self._play = list(st.play)
        with callbacks.LOCK:
            mujoco.mj_forward(m, d)


def _has(find, name) -> bool:
    try:
        return find(name) is not None
    except Exception:
        return False
