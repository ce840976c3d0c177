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
first PAM dyn callback sets to the force of the current evaluation (see
``PamPhysics.control``), which spares one Python call per actuator and
step.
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
from pamtwin.errors import ParameterError, SimulationDiverged
from pamtwin.params import MODELS_DIR, TestbedParams, load_params, with_overrides
from pamtwin.physics import LAMINAR_RATIO, RHO_ANR_KG_M3, T_ANR_K

DEFAULT_MODEL = MODELS_DIR / "scene.xml"
PAM_CLASS = "pam"
_INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
_STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION  # includes act, ctrl and qfrc_applied
_DSBL_SENSOR = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
#: Time constant of the pressure source used when pressures are prescribed (valves bypassed).
PRESSURE_SOURCE_TAU_S = 0.002
#: Rim sites sit this fraction outside the pulley radius so the wrap is well defined.
_RIM_EPS = 1e-4


def tube_volume_m3(length_m: float, diameter_m: float) -> float:
    """Volume of a tube, m^3."""
    return math.pi * diameter_m ** 2 / 4.0 * length_m


class PamPhysics:
    """Per-model PAM physics evaluated inside MuJoCo's callbacks.

    Everything is scalar Python on precomputed tuples: for one muscle per call
    that is several times faster than numpy on length-1 arrays.
    """

    def __init__(self, model: mujoco.MjModel, params: TestbedParams, actuator_names: Sequence[str]):
        g, mu, v = params.gas, params.muscle, params.valve
        self.names = tuple(actuator_names)
        # in model order, so slot 0 is the first PAM actuator MuJoCo visits
        self.ids = tuple(sorted(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in self.names))
        self.names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in self.ids)
        self.slot = {i: k for k, i in enumerate(self.ids)}
        self.actadr = tuple(int(model.actuator_actadr[i]) for i in self.ids)
        self.p0 = g.atmospheric_pa
        self.ps = v.supply_pa
        self.gamma = g.gamma
        self.rt = g.gas_constant_j_kg_k * g.temperature_k
        self.vc = tuple(mu.volume_coeffs)
        self.fc = tuple(mu.force_coeffs)
        self.iso = v.model == "iso6358"
        self.cond = v.sonic_conductance_m3_s_pa
        self.b = v.critical_pressure_ratio
        self.u0 = v.closed_voltage_v
        self.span = v.max_voltage_v - v.closed_voltage_v
        self.umax = v.max_voltage_v
        self.phi = tuple(v.phi_coeffs)
        self.psi = tuple(v.psi_coeffs)
        self.sqrt_t = math.sqrt(T_ANR_K / g.temperature_k)
        self.kflow = self.cond * RHO_ANR_KG_M3 * self.sqrt_t
        self.r_lam = LAMINAR_RATIO
        x_lam = (LAMINAR_RATIO - self.b) / (1.0 - self.b)
        self.f_lam = math.sqrt(1.0 - x_lam * x_lam)
        self.offset = tuple(params.muscles[n].length_offset_m for n in self.names)
        tubes = []
        for n in self.names:
            e = params.muscles[n]
            length = params.line.tube_length_m if e.tube_length_m is None else e.tube_length_m
            tubes.append(tube_volume_m3(length, params.line.tube_inner_diameter_m))
        self.tube_length_m = tuple(params.line.tube_length_m if params.muscles[n].tube_length_m is None
                                   else params.muscles[n].tube_length_m for n in self.names)
        ln = params.line
        self.two_node = tuple(ln.model == "two-node" and L > 0 for L in self.tube_length_m)
        # lumped: the whole tube volume joins the muscle; two-node: half of it
        # stays at the valve end (node A, own state), half joins the muscle (pi model)
        self.vtube = tuple(vt / 2 if two else vt for vt, two in zip(tubes, self.two_node))
        self.vnode = tuple(vt / 2 if two else 0.0 for vt, two in zip(tubes, self.two_node))
        self.vref = tuple(self._vol(mu.rest_length_m) + vt for vt in self.vtube)
        mu_air = ln.air_viscosity_pa_s
        self.k_lam, self.k_turb = [], []
        for L in self.tube_length_m:
            dd = ln.tube_inner_diameter_m
            area = math.pi * dd * dd / 4
            self.k_lam.append(256.0 * mu_air * L * self.rt / (math.pi * dd ** 4) if L > 0 else 0.0)
            self.k_turb.append(0.3164 * (math.pi * dd * mu_air / 4) ** 0.25 * L * self.rt / (dd * area * area) if L > 0 else 0.0)
        self.ginv = 1.0 / self.gamma
        # pressure source mode (valves bypassed): None = valve, else commanded Pa
        self.p_cmd: list[float | None] = [None] * len(self.ids)
        self._adot = [0.0] * len(self.ids)
        self._ndot = [0.0] * len(self.ids)
        # affine-bias mode: the force of this evaluation goes into biasprm[0] (see ``control``)
        affine = [int(model.actuator_biastype[i]) == int(mujoco.mjtBias.mjBIAS_AFFINE) for i in self.ids]
        if all(affine):
            self._bp = model.actuator_biasprm.reshape(-1)     # a view on the model's memory
            self._bp_idx = tuple(i * model.actuator_biasprm.shape[1] for i in self.ids)
        else:
            self._bp, self._bp_idx = None, ()
        self._fneg = [0.0] * len(self.ids)
        self.sensor_adr: list[tuple[int, int]] = []
        for k in range(model.nsensor):
            if model.sensor_type[k] == mujoco.mjtSensor.mjSENS_USER and \
                    model.sensor_objtype[k] == mujoco.mjtObj.mjOBJ_ACTUATOR and int(model.sensor_objid[k]) in self.slot:
                self.sensor_adr.append((int(model.sensor_adr[k]), self.slot[int(model.sensor_objid[k])]))

    # ---- laws (scalar) -------------------------------------------------
    def _vol(self, s):
        c = self.vc
        return ((c[3] * s + c[2]) * s + c[1]) * s + c[0]

    def _dvol(self, s):
        c = self.vc
        return (3.0 * c[3] * s + 2.0 * c[2]) * s + c[1]

    def _g(self, s):
        c = self.fc
        return ((((c[5] * s + c[4]) * s + c[3]) * s + c[2]) * s + c[1]) * s + c[0]

    def _iso(self, p_up, p_down, frac):
        """ISO 6358 flow with the laminar end, as :func:`pamtwin.physics.iso6358_mass_flow`."""
        r = p_down / p_up
        k = frac * self.kflow * p_up
        if r <= self.b:
            return k
        if r >= self.r_lam:
            return k * self.f_lam * (1.0 - r) / (1.0 - self.r_lam)
        x = (r - self.b) / (1.0 - self.b)
        return k * math.sqrt(1.0 - x * x)

    def flow(self, u, p):
        """Valve mass flow into the muscle, kg/s (ISO 6358 or eq. (5))."""
        if u > self.umax:
            u = self.umax
        elif u < 0.0:
            u = 0.0
        if not self.iso:
            pc, sc = self.phi, self.psi
            ph = ((((pc[5] * p + pc[4]) * p + pc[3]) * p + pc[2]) * p + pc[1]) * p + pc[0]
            ps = ((((sc[5] * p + sc[4]) * p + sc[3]) * p + sc[2]) * p + sc[1]) * p + sc[0]
            return ph + ps * u
        x = (u - self.u0) / self.span
        if x > 1.0:
            x = 1.0
        elif x < -1.0:
            x = -1.0
        if x == 0.0:
            return 0.0
        port = self.ps if x > 0.0 else self.p0
        frac = abs(x)
        if p < port:
            return self._iso(port, p, frac)
        if p > port:
            return -self._iso(p, port, frac)
        return 0.0

    def tube_flow(self, pa, pb, k):
        """Mass flow through the tube from the valve end (pa) to the muscle (pb), kg/s.

        Isothermal pipe flow, ``pa^2 - pb^2 = K q^n``: Hagen-Poiseuille
        (laminar, ``n = 1``) or Blasius (turbulent, ``n = 7/4``), whichever
        gives the smaller flow (they meet near Re = 1190).  Inertia of the gas
        column and choking at the tube's end are neglected.
        """
        dp2 = pa * pa - pb * pb
        if dp2 == 0.0:
            return 0.0
        x = abs(dp2)
        q = min(x / self.k_lam[k], (x / self.k_turb[k]) ** (4.0 / 7.0))
        return q if dp2 > 0 else -q

    def length(self, d, k):
        return d.actuator_length[self.ids[k]] - self.offset[k]

    def pressure_k(self, d, k):
        s = d.actuator_length[self.ids[k]] - self.offset[k]
        v = self._vol(s) + self.vtube[k]
        return d.act[self.actadr[k]] * (self.vref[k] / v) ** self.gamma

    def theta_for(self, p, s, k):
        v = self._vol(s) + self.vtube[k]
        return p * (v / self.vref[k]) ** self.gamma

    # ---- callbacks -----------------------------------------------------
    # ``control`` evaluates the muscle laws for every muscle at once, in plain
    # floats.  MuJoCo's actuation stage computes every actuator's dynamics
    # before any actuator's force, so the dyn callback of the first PAM
    # actuator runs ``control``, and hands each muscle's force of this very
    # evaluation to MuJoCo through its actuator's affine bias term
    # (``biasprm[0]``, with the length and velocity terms 0): the force law is
    # still evaluated in Python at every evaluation, and MuJoCo adds it as an
    # ordinary actuator force, without a Python call per actuator for it.
    # ``callbacks.dyn_runs_before_bias`` probes that order once per process;
    # where it does not hold, the actuators keep ``biastype="user"`` (the bias
    # callback returns the cached force) and ``control`` runs from
    # mjcb_control, which MuJoCo calls just before the actuation stage.
    eval_in_dyn = True

    def control(self, d):
        act = d.act.tolist()
        lengths = d.actuator_length.tolist()
        vel = d.actuator_velocity.tolist()
        ctrl = d.ctrl.tolist()
        gamma, rt, p0 = self.gamma, self.rt, self.p0
        adot, fneg = self._adot, self._fneg
        for k, i in enumerate(self.ids):
            theta = act[self.actadr[k]]
            s = lengths[i] - self.offset[k]
            v = self._vol(s) + self.vtube[k]
            p = theta * (self.vref[k] / v) ** gamma
            if not p > 0.0:
                adot[k] = 0.0
                fneg[k] = 0.0
                continue
            cmd = self.p_cmd[k]
            if self.two_node[k]:
                pa = act[self.actadr[k] + 1]
                q_line = self.tube_flow(pa, p, k)
                if cmd is None:
                    qa = self.flow(ctrl[i], pa) - q_line
                    self._ndot[k] = gamma * rt * qa / self.vnode[k]
                else:
                    self._ndot[k] = (cmd - pa) / PRESSURE_SOURCE_TAU_S
                adot[k] = gamma * rt * q_line * theta / (p * v)
            elif cmd is None:
                adot[k] = gamma * rt * self.flow(ctrl[i], p) * theta / (p * v)
            else:
                dp = (cmd - p) / PRESSURE_SOURCE_TAU_S
                adot[k] = theta / p * (dp + gamma * p * self._dvol(s) * vel[i] / v)
            f = (p - p0) * self._g(s)
            fneg[k] = -f if f > 0.0 else 0.0
            if self._bp is not None:
                self._bp[self._bp_idx[k]] = fneg[k]

    def act_dot(self, d, i):
        k = self.slot.get(i)
        if k is None:
            return 0.0
        if k == 0 and self.eval_in_dyn:
            self.control(d)
        if self.two_node[k]:
            # actdim 2: MuJoCo ignores the return value and reads act_dot
            adr = self.actadr[k]
            d.act_dot[adr] = self._adot[k]
            d.act_dot[adr + 1] = self._ndot[k]
        return self._adot[k]

    def bias(self, d, i):
        k = self.slot.get(i)
        return self._fneg[k] if k is not None else 0.0

    def sensor(self, d, stage):
        if stage != mujoco.mjtStage.mjSTAGE_POS or not self.sensor_adr:
            return
        act = d.act.tolist()
        lengths = d.actuator_length.tolist()
        for adr, k in self.sensor_adr:
            v = self._vol(lengths[self.ids[k]] - self.offset[k]) + self.vtube[k]
            d.sensordata[adr] = act[self.actadr[k]] * (self.vref[k] / v) ** self.gamma


@dataclasses.dataclass(frozen=True)
class TwinState:
    """A full snapshot: MuJoCo's integration state plus the twin's own clocks and buffers."""
    mj: np.ndarray
    step_count: int
    payload_kg: float
    payload_events: tuple
    delay: tuple
    p_cmd: tuple


def _testbed_mechanics(spec: mujoco.MjSpec, p: TestbedParams) -> None:
    """Write the parameter file's geometry and masses into the testbed's MJCF spec."""
    a = p.arm
    r = a.pulley_radius_m
    arm = spec.body("arm")
    hinge_z = arm.pos[2]
    stub = r * math.sqrt((1 + _RIM_EPS) ** 2 - 1.0)
    # tangent from the rim site (radius R(1+eps)) meets the pulley acos(1/(1+eps)) before it
    straight = a.length_at_zero_m - r * math.pi / 2 - stub + r * math.acos(1.0 / (1 + _RIM_EPS))
    if straight <= 0.01:
        raise ParameterError(f"arm.length_at_zero_m = {a.length_at_zero_m}: must exceed the pulley wrap "
                             f"pi/2 * R = {r * math.pi / 2:.4f} m by at least 0.01 m")
    spec.geom("pulley").size[0] = r
    for side, name in ((-1.0, "muscle_1"), (1.0, "muscle_2")):
        y = spec.site(f"{name}_rim").pos[1]
        spec.site(f"{name}_rim").pos = [0.0, y, r * (1 + _RIM_EPS)]
        spec.site(f"{name}_anchor").pos = [side * r, y, hinge_z - straight]
        spec.site(f"{name}_side").pos = [side * 1.4 * r * math.sqrt(0.5), y, hinge_z + 1.4 * r * math.sqrt(0.5)]
    m_tot = a.arm_mass_kg + a.pulley_mass_kg
    com = a.arm_mass_kg * a.arm_com_m / m_tot
    i_hinge = a.arm_inertia_kg_m2 + 0.5 * a.pulley_mass_kg * r * r
    i_com = i_hinge - m_tot * com * com
    if i_com <= 0:
        raise ParameterError(f"arm.arm_inertia_kg_m2 = {a.arm_inertia_kg_m2}: must be > arm_mass_kg * arm_com_m^2 "
                             f"= {a.arm_mass_kg * a.arm_com_m ** 2:.4g} (inertia about the hinge)")
    arm.explicitinertial = True
    arm.mass = m_tot
    arm.ipos = [com, 0.0, 0.0]
    arm.inertia = [i_com, i_com, i_com]
    link = spec.geom("link")
    link.size[0] = a.arm_length_m / 2
    link.pos[0] = a.arm_length_m / 2
    spec.body("payload").pos[0] = a.payload_distance_m
    spec.site("tip").pos[0] = a.arm_length_m
    j = spec.joint("hinge")
    j.damping[0] = a.viscous_friction_nm_s_rad
    j.frictionloss = a.coulomb_friction_nm
    j.range = [-a.angle_limit_rad, a.angle_limit_rad]
    spec.option.gravity = [0.0, 0.0, -a.gravity_m_s2]


def pam_actuators(spec: mujoco.MjSpec) -> list[str]:
    """Names of the actuators of the PAM class, in model order."""
    return [act.name for act in spec.actuators if act.classname.name == PAM_CLASS]


class Twin:
    """The PAM testbed twin: one MuJoCo model with its own pneumatic physics.

    Parameters
    ----------
    params : TestbedParams, str or Path, optional
        Parameters, or a YAML file; default ``models/testbed.yaml``.
    model : str or Path, optional
        MJCF file; default ``models/pam_arm.xml``.  Every actuator of class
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
                from pamtwin.config import nearest
                raise ParameterError(f"muscles.{n}: no PAM actuator of that name in {model_path.name}{nearest(n, names)}")
        self.is_testbed = _has(spec.body, "arm") and _has(spec.joint, "hinge") and _has(spec.body, "payload")
        if self.is_testbed:
            _testbed_mechanics(spec, params)
        ln = params.line
        dyn_first = callbacks.dyn_runs_before_bias()
        for act in spec.actuators:
            if act.name in names and dyn_first:
                act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
                act.biasprm = [0.0] * len(act.biasprm)
            if act.name in names:
                e = params.muscles[act.name]
                length = ln.tube_length_m if e.tube_length_m is None else e.tube_length_m
                act.actdim = 2 if (ln.model == "two-node" and length > 0) else 1
        spec.option.timestep = params.sim.physics_dt_s
        spec.option.integrator = _INTEGRATORS[params.sim.integrator]
        self.model = callbacks.compile_spec(spec)
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        self.physics = PamPhysics(self.model, params, names)
        callbacks.register(self.model, self.physics)
        self.physics.eval_in_dyn = dyn_first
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
        self.delays_s = tuple(0.0 if two else L / params.line.sound_speed_m_s
                              for L, two in zip(self.physics.tube_length_m, self.physics.two_node))
        self._closed = params.valve.closed_voltage_v
        self._umax = params.valve.max_voltage_v
        self._any_delay = any(self.delays_s)
        self.step_count = 0
        self._dirty = False
        self._cache = None
        self._cache_key = -1
        self.payload_kg = 0.0
        self._events: list[tuple[float, float]] = []
        self._delay: deque = deque()
        self._last_u = [self._closed] * self.n_muscles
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
        self._events = []
        self._delay.clear()
        self.physics.p_cmd = [None] * self.n_muscles
        d.ctrl[:] = 0.0
        for i in self.physics.ids:
            d.ctrl[i] = self._closed
        self._last_u = [self._closed] * self.n_muscles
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
            d.act[self.physics.actadr[k]] = self.physics.theta_for(float(p), self.physics.length(d, k), k)
            if self.physics.two_node[k]:
                d.act[self.physics.actadr[k] + 1] = float(p)
        mujoco.mj_forward(self.model, d)
        self._dirty = False
        self._cache = None

    def set_payload(self, mass_kg: float) -> None:
        """Change the payload mass now (0 = none), recomputing MuJoCo's derived constants.

        ``mj_setConst`` runs on a scratch ``MjData``: on the live one it would reset ``qpos``.
        """
        if not self.is_testbed:
            return
        if not (mass_kg >= 0 and math.isfinite(mass_kg)):
            raise ParameterError(f"payload_kg = {mass_kg!r}: must be >= 0")
        m = self.model
        b = self._payload_body
        mass = max(mass_kg, 1e-6)
        r = 0.03
        m.body_mass[b] = mass
        m.body_inertia[b] = [0.4 * mass * r * r] * 3
        rgba = self._payload_rgba.copy()
        rgba[3] = rgba[3] if mass_kg > 0 else 0.0
        m.geom_rgba[self._payload_geom] = rgba
        self._scratch.qpos[:] = m.qpos0
        mujoco.mj_setConst(m, self._scratch)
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
        first-order source of time constant ``PRESSURE_SOURCE_TAU_S``.
        With the lumped line model a tube delays the valve command by L/c, at
        physics-step resolution; the two-node model has its own dynamics.
        MuJoCo's sensor stage is skipped while stepping (nothing reads it
        between control periods); :meth:`sensors` evaluates it on demand.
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
            u_v = self._last_u
        elif len(u_v) != n:
            self._check_len(u_v, "u_v")
        umax = self._umax
        u = [umax if x > umax else (0.0 if not x > 0.0 else float(x)) for x in u_v]
        self._last_u = u
        ids = ph.ids
        ctrl = d.ctrl
        opt = self._opt
        flags = opt.disableflags
        opt.disableflags = flags | _DSBL_SENSOR
        try:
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
        ph = self.physics
        limit = 20.0 * ph.ps
        act = d.act.tolist()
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
        rho = ph.p0 / ph.rt
        out = []
        for k in range(self.n_muscles):
            m = rho * ph.vref[k] * (d.act[ph.actadr[k]] / ph.p0) ** ph.ginv
            if ph.two_node[k]:
                m += rho * ph.vnode[k] * (d.act[ph.actadr[k] + 1] / ph.p0) ** ph.ginv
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
        ph, d = self.physics, self.data
        act = d.act.tolist()
        lengths = d.actuator_length.tolist()
        ps, ss, fs = [], [], []
        for k, i in enumerate(ph.ids):
            s = lengths[i] - ph.offset[k]
            p = act[ph.actadr[k]] * (ph.vref[k] / (ph._vol(s) + ph.vtube[k])) ** ph.gamma
            f = (p - ph.p0) * ph._g(s)
            ps.append(p)
            ss.append(s)
            fs.append(f if f > 0.0 else 0.0)
        self._cache, self._cache_key = (ps, ss, fs), self.step_count
        return self._cache

    def valve_commands_v(self) -> list[float]:
        return list(self._last_u)

    # ---- state ---------------------------------------------------------------
    def get_state(self) -> TwinState:
        """A snapshot from which :meth:`set_state` resumes bit for bit."""
        m, d = self.model, self.data
        buf = np.empty(mujoco.mj_stateSize(m, _STATE_SPEC))
        mujoco.mj_getState(m, d, buf, _STATE_SPEC)
        return TwinState(buf, self.step_count, self.payload_kg, tuple(self._events),
                         tuple((t, tuple(u)) for t, u in self._delay), tuple(self.physics.p_cmd))

    def set_state(self, st: TwinState) -> None:
        m, d = self.model, self.data
        self.set_payload(st.payload_kg)
        mujoco.mj_setState(m, d, st.mj, _STATE_SPEC)
        self._dirty = False
        self._cache = None
        self.step_count = st.step_count
        self._events = list(st.payload_events)
        self._delay = deque((t, list(u)) for t, u in st.delay)
        self.physics.p_cmd = list(st.p_cmd)
        mujoco.mj_forward(m, d)


def _has(find, name) -> bool:
    try:
        return find(name) is not None
    except Exception:
        return False
