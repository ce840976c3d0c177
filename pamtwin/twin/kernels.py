"""The twin's per-model fast scalar kernels: the laws of :mod:`pamtwin.physics` inside MuJoCo's callbacks.

They run at every physics evaluation, so they are scalar Python on
precomputed tuples, with the polynomials unrolled: for one muscle per call
that is several times faster than numpy on length-1 arrays, and faster than
calling the generic law functions.  Each method names the law it
implements; its constants are computed by the law functions at
construction; ``tests/test_kernels.py`` evaluates every kernel against its
law at random states (to 1e-12), so a kernel cannot drift from the physics.

Force through the affine bias, and why the model may be written
-------------------------------------------------------------------
Where MuJoCo computes every actuator's dynamics before any actuator's force
(probed once per process, :func:`pamtwin.twin.callbacks.dyn_runs_before_bias`),
the PAM actuators are compiled with an affine bias and the dyn callback of
the first PAM actuator evaluates all muscles (:meth:`PamPhysics.control`)
and writes each force into its actuator's ``biasprm[0]``; MuJoCo adds it as
an ordinary actuator force, without a Python bias call per actuator.  That
writes the *model* at every evaluation, which is safe only while one MjData
at a time is evaluated on it: the write and MuJoCo's read of it happen in
the same evaluation, with nothing of another evaluation in between.  So:

* every :class:`~pamtwin.twin.core.Twin` compiles its own private MjModel
  (two twins never share one, whatever threads they run in), and
* the kernel is bound to its twin's own MjData: evaluated with any other
  MjData (a second MjData on the twin's model, ``mujoco.rollout`` threads),
  it raises :class:`ForeignDataError` instead of computing a force that
  another evaluation could overwrite before MuJoCo reads it.  The same
  holds on the fallback path (bias callbacks), whose per-evaluation cache
  lives in this object too.

Alternatives measured against: a second, gain-only actuator per muscle whose
``ctrl`` the dyn callback sets does not work, because MuJoCo copies (and
clamps) ``ctrl`` before it calls the dyn callbacks; setting it from
``mjcb_control`` instead costs one more Python call per evaluation, changes
the actuator count and moves the force off the PAM actuators' own
``actuator_force`` (and its sensors).
"""
from __future__ import annotations

import bisect
import math
from typing import NamedTuple, Sequence

import mujoco

from pamtwin.params import TestbedParams
from pamtwin.physics import line, muscle, tendon, valve

#: Time constant of the pressure source used when pressures are prescribed (valves bypassed).
PRESSURE_SOURCE_TAU_S = 0.002


class ForeignDataError(RuntimeError):
    """The twin's physics was evaluated with an MjData that is not its twin's own."""


def foreign_data() -> ForeignDataError:
    """The error of an evaluation with an MjData that is not the twin's own (see the module docstring)."""
    return ForeignDataError(
        "the PAM physics of this twin's model was evaluated with an MjData other than the twin's own "
        "(the force goes through the model's biasprm, so one model serves one MjData); "
        "build one Twin per simulation instead")


#: Name of the actuator that carries the joint's LuGre friction (added by the twin, see ``pamtwin.twin.model``).
JOINT_FRICTION = "joint_friction"


class StateLayout(NamedTuple):
    """Offsets of a muscle's states in its activation block (-1: absent), and the block's size."""
    node: int
    spool: int
    sensor: int
    braid: int
    length: int
    size: int


def _padded(coeffs, n: int) -> tuple[float, ...]:
    return tuple(float(c) for c in coeffs) + (0.0,) * (n - len(coeffs))


def nonideal_flags(params: TestbedParams) -> tuple[bool, bool, bool, bool]:
    """Which per-muscle states the parameters switch on: (spool, sensor lag, braid friction, elastic attachment)."""
    return (params.valve.model == "iso6358" and params.valve.spool_bandwidth_hz > 0,
            params.sensors.pressure_time_constant_s > 0, params.muscle.friction_n > 0, params.tendon.stiffness_n_m > 0)


def state_layout(two_node: bool, spool: bool, sensor_lag: bool, braid: bool, elastic: bool) -> StateLayout:
    """The activation block of one muscle: content, then each state that is on, in a fixed order."""
    off, n = [], 1
    for on, width in ((two_node, 1), (spool, 2), (sensor_lag, 1), (braid, 1), (elastic, 1)):
        off.append(n if on else -1)
        n += width if on else 0
    return StateLayout(*off, n)


class PamPhysics:
    """Per-model PAM physics evaluated inside MuJoCo's callbacks.

    ``data`` is the twin's own MjData, the only one it evaluates (see the
    module docstring).  ``k`` indexes the PAM actuators in model order.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, params: TestbedParams,
                 actuator_names: Sequence[str]):
        g, mu, v, ln = params.gas, params.muscle, params.valve, params.line
        self.data = data
        # in model order, so slot 0 is the first PAM actuator MuJoCo visits
        self.ids = tuple(sorted(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in actuator_names))
        self.names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in self.ids)
        self.slot = {i: k for k, i in enumerate(self.ids)}
        self.actadr = tuple(int(model.actuator_actadr[i]) for i in self.ids)
        self.p0 = g.atmospheric_pa
        self.ps = v.supply_pa
        self.gamma = g.gamma
        self.ginv = 1.0 / self.gamma
        self.rt = g.gas_constant_j_kg_k * g.temperature_k
        self.vc = tuple(mu.volume_coeffs)
        self.fc = tuple(mu.force_coeffs)
        # each muscle's own force law, (p - p0) G_k(s) + H_k(s) (physics.muscle.map_force_n with its
        # tolerances; eq. (6) is G_k = force_coeffs, H_k = 0), padded to a quintic and a quadratic
        entries = [params.muscles[n] for n in self.names]
        self.own_law = mu.force_law == "map"
        if self.own_law:
            self.fck = tuple(_padded(muscle.shifted_coeffs(mu.map_pressure_coeffs, e.force_length_offset_m,
                                                           e.force_gain), 6) for e in entries)
            self.hck = tuple(_padded(muscle.shifted_coeffs(mu.map_offset_coeffs, e.force_length_offset_m,
                                                           e.force_gain), 3) for e in entries)
        else:
            self.fck = tuple(_padded(self.fc, 6) for _ in entries)
            self.hck = tuple((0.0, 0.0, 0.0) for _ in entries)
        self.iso = v.model == "iso6358"
        self.b = v.critical_pressure_ratio
        self.u0 = v.closed_voltage_v
        self.span = v.max_voltage_v - v.closed_voltage_v
        self.umax = v.max_voltage_v
        self.phi = tuple(v.phi_coeffs)
        self.psi = tuple(v.psi_coeffs)
        self.kflow = valve.sonic_flow_constant(v.sonic_conductance_m3_s_pa, g.temperature_k)
        self.r_lam = valve.LAMINAR_RATIO
        self.f_lam = valve.laminar_end_factor(self.b, self.r_lam)
        self.offset = tuple(params.muscles[n].length_offset_m for n in self.names)
        self.tube_length_m = tuple(ln.tube_length_m if params.muscles[n].tube_length_m is None
                                   else params.muscles[n].tube_length_m for n in self.names)
        self.two_node = tuple(ln.model == "two-node" and L > 0 for L in self.tube_length_m)
        # lumped: the whole tube volume joins the muscle; two-node: half of it
        # stays at the valve end (node A, own state), half joins the muscle (pi model)
        vtube, vnode = [], []
        for L, two in zip(self.tube_length_m, self.two_node):
            vt = line.tube_volume_m3(L, ln.tube_inner_diameter_m)
            joined, node = line.two_node_volumes(vt) if two else (vt, 0.0)
            vtube.append(joined)
            vnode.append(node)
        self.vtube, self.vnode = tuple(vtube), tuple(vnode)
        self.vref = tuple(muscle.volume_m3(mu.rest_length_m, self.vc, vt) for vt in self.vtube)
        self.k_lam = tuple(line.laminar_flow_coefficient(L, ln.tube_inner_diameter_m, ln.air_viscosity_pa_s, self.rt)
                           for L in self.tube_length_m)
        self.k_turb = tuple(line.turbulent_flow_coefficient(L, ln.tube_inner_diameter_m, ln.air_viscosity_pa_s, self.rt)
                            for L in self.tube_length_m)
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
        self._init_nonideal(model, params)

    # ---- the bench's non-idealities (all off in the ideal profile) ---------
    def _init_nonideal(self, model: mujoco.MjModel, params: TestbedParams) -> None:
        """The extra states and constants of the non-idealities, and whether any is on.

        Each muscle's activation holds, after its content (and its tube's
        valve-end pressure): the spool position and rate (V, V/s) if the
        spool has a bandwidth, the pressure sensor's reading (Pa) if it has
        a lag, the braid's Dahl friction force (N) if it has friction, the
        muscle length (m) if the attachment is elastic; :func:`state_layout`
        gives the offsets.  The joint's LuGre bristle state is the
        activation of an actuator of its own (``joint_friction``).
        """
        v, mu, td, a = params.valve, params.muscle, params.tendon, params.arm
        self.h = float(model.opt.timestep)
        self.spool = self.iso and v.spool_bandwidth_hz > 0
        self.wn = 2.0 * math.pi * v.spool_bandwidth_hz
        self.zeta = v.spool_damping_ratio
        self.kleak = valve.sonic_flow_constant(v.leak_conductance_m3_s_pa, params.gas.temperature_k) \
            if self.iso else 0.0
        # the measured flow-versus-set-point curve (soft centre) in place of the linear opening
        self.curve = bool(self.iso and v.opening_curve_v)
        self.curve_v = tuple(v.opening_curve_v)
        self.curve_x = tuple(v.opening_curve)
        self.curve_slope = tuple((x1 - x0) / (u1 - u0) for u0, u1, x0, x1 in
                                 zip(self.curve_v, self.curve_v[1:], self.curve_x, self.curve_x[1:]))
        self.leak = self.kleak > 0.0
        self.tau_sensor = params.sensors.pressure_time_constant_s
        self.sensor_lag = self.tau_sensor > 0
        self.sensor_at_valve = params.line.pressure_sensor == "valve"
        self.sensor_offset = tuple(params.muscles[n].pressure_offset_pa for n in self.names)
        self.any_sensor_offset = any(self.sensor_offset)
        self.braid = mu.friction_n > 0
        self.f0, self.f1, self.kh, self.cv = mu.friction_n, mu.friction_n_per_pa, mu.friction_stiffness_n_m, mu.damping_n_s_m
        self.elastic = td.stiffness_n_m > 0
        self.kt, self.ct = td.stiffness_n_m, td.damping_n_s_m
        assert (self.spool, self.sensor_lag, self.braid, self.elastic) == nonideal_flags(params)
        self.layout = tuple(state_layout(two, self.spool, self.sensor_lag, self.braid, self.elastic)
                            for two in self.two_node)
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)]
        self.jf_id = names.index(JOINT_FRICTION) if JOINT_FRICTION in names else -1
        self.lugre = self.jf_id >= 0
        if self.lugre:
            self.jf_adr = int(model.actuator_actadr[self.jf_id])
            self.tc, self.ts, self.vs = a.coulomb_friction_nm, a.stiction_nm, a.stribeck_velocity_rad_s
            self.s0, self.s1, self.s2 = a.bristle_stiffness_nm_rad, a.bristle_damping_nm_s_rad, a.viscous_friction_nm_s_rad
            self._jf_bp = self.jf_id * model.actuator_biasprm.shape[1] if self._bp is not None else -1
        self._zdot = 0.0
        self._jf_force = 0.0
        self._rates = [[0.0] * n for n in (lay.size for lay in self.layout)]
        self.nonideal = (self.spool or self.leak or self.sensor_lag or self.braid or self.elastic or self.lugre
                         or self.cv > 0 or self.curve or self.own_law)
        if self.nonideal and not isinstance(self, BenchPhysics):
            raise ValueError("these parameters switch non-idealities on: build the physics with make_physics")

    # ---- laws (scalar) -------------------------------------------------
    def volume(self, s):
        """Muscle volume, eq. (4): :func:`pamtwin.physics.muscle.volume_m3` (cubic unrolled), m^3."""
        c = self.vc
        return ((c[3] * s + c[2]) * s + c[1]) * s + c[0]

    def volume_slope(self, s):
        """``dV/ds`` of eq. (4): :func:`pamtwin.physics.muscle.volume_slope_m2`, m^2."""
        c = self.vc
        return (3.0 * c[3] * s + 2.0 * c[2]) * s + c[1]

    def force_gain(self, s):
        """``g(s)`` of eq. (6): :func:`pamtwin.physics.muscle.force_gain_m2` (quintic unrolled), N/Pa."""
        c = self.fc
        return ((((c[5] * s + c[4]) * s + c[3]) * s + c[2]) * s + c[1]) * s + c[0]

    def muscle_force(self, p, s, k):
        """Muscle ``k``'s force law at ``p``, ``s`` (any sign), N: :func:`pamtwin.physics.muscle.map_force_n`
        with its tolerances, or eq. (6)."""
        c, h = self.fck[k], self.hck[k]
        return ((p - self.p0) * (((((c[5] * s + c[4]) * s + c[3]) * s + c[2]) * s + c[1]) * s + c[0])
                + ((h[2] * s + h[1]) * s + h[0]))

    def muscle_stiffness(self, p, s, k):
        """``dF/ds`` of :meth:`muscle_force`, N/m: :func:`pamtwin.physics.muscle.map_stiffness_n_m`."""
        c, h = self.fck[k], self.hck[k]
        return ((p - self.p0) * ((((5.0 * c[5] * s + 4.0 * c[4]) * s + 3.0 * c[3]) * s + 2.0 * c[2]) * s + c[1])
                + (2.0 * h[2] * s + h[1]))

    def tension(self, p, s):
        """Muscle tension, eq. (6) with ``F >= 0``: :func:`pamtwin.physics.muscle.tension_n`, N."""
        f = (p - self.p0) * self.force_gain(s)
        return f if f > 0.0 else 0.0

    def pressure(self, theta, s, k):
        """Pressure of muscle ``k`` from its content: :func:`pamtwin.physics.muscle.pressure_pa`
        with ``V = V(s) + V_tube``, Pa."""
        return theta * (self.vref[k] / (self.volume(s) + self.vtube[k])) ** self.gamma

    def content(self, p, s, k):
        """Content of muscle ``k`` at pressure ``p``: :func:`pamtwin.physics.muscle.content_pa`, Pa."""
        v = self.volume(s) + self.vtube[k]
        return p * (v / self.vref[k]) ** self.gamma

    def iso_flow(self, p_up, p_down, frac):
        """ISO 6358 flow with the laminar end at the opening ``frac`` of the conductance:
        :func:`pamtwin.physics.valve.iso6358_mass_flow`, kg/s (``p_up > p_down``)."""
        r = p_down / p_up
        k = frac * self.kflow * p_up
        if r <= self.b:
            return k
        if r >= self.r_lam:
            return k * self.f_lam * (1.0 - r) / (1.0 - self.r_lam)
        x = (r - self.b) / (1.0 - self.b)
        return k * math.sqrt(1.0 - x * x)

    def flow(self, u, p):
        """Valve mass flow into the muscle, kg/s, with ``u`` saturated to the valve's range
        (:func:`pamtwin.physics.valve.saturate_voltage`): :func:`pamtwin.physics.valve.valve_flow_iso`
        (ISO 6358) or :func:`pamtwin.physics.valve.valve_flow_poly` (eq. (5), quintics unrolled)."""
        if u > self.umax:
            u = self.umax
        elif u < 0.0:
            u = 0.0
        if not self.iso:
            pc, sc = self.phi, self.psi
            ph = ((((pc[5] * p + pc[4]) * p + pc[3]) * p + pc[2]) * p + pc[1]) * p + pc[0]
            ps = ((((sc[5] * p + sc[4]) * p + sc[3]) * p + sc[2]) * p + sc[1]) * p + sc[0]
            q = ph + ps * u
            # valve_flow_poly's port limits: no outflow at or below the exhaust, no inflow at or above the supply
            if (q < 0.0 and p <= self.p0) or (q > 0.0 and p >= self.ps):
                return 0.0
            return q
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
            return self.iso_flow(port, p, frac)
        if p > port:
            return -self.iso_flow(p, port, frac)
        return 0.0

    def tube_flow(self, pa, pb, k):
        """Mass flow through tube ``k`` from the valve end (pa) to the muscle (pb):
        :func:`pamtwin.physics.line.tube_mass_flow`, kg/s."""
        dp2 = pa * pa - pb * pb
        if dp2 == 0.0:
            return 0.0
        x = abs(dp2)
        q = min(x / self.k_lam[k], (x / self.k_turb[k]) ** (4.0 / 7.0))
        return q if dp2 > 0 else -q

    def length(self, d, k):
        """Length of muscle ``k``: its actuator's length less the offset (or its own state with an
        elastic attachment), m."""
        if self.elastic:
            return float(d.act[self.actadr[k] + self.layout[k].length])
        return d.actuator_length[self.ids[k]] - self.offset[k]

    def pressure_k(self, d, k):
        """Pressure of muscle ``k`` in ``d``, Pa (see :meth:`pressure`)."""
        return self.pressure(d.act[self.actadr[k]], self.length(d, k), k)

    # ---- callbacks -----------------------------------------------------
    # ``control`` evaluates the muscle laws for every muscle at once, in plain
    # floats (inlined: it runs at every physics evaluation).  MuJoCo's
    # actuation stage computes every actuator's dynamics before any
    # actuator's force, so the dyn callback of the first PAM actuator runs
    # ``control``, and hands each muscle's force of this very evaluation to
    # MuJoCo through its actuator's affine bias term (``biasprm[0]``, with the
    # length and velocity terms 0; see the module docstring for why that
    # write is safe).  ``callbacks.dyn_runs_before_bias`` probes that order
    # once per process; where it does not hold, the actuators keep
    # ``biastype="user"`` (the bias callback returns the cached force) and
    # ``control`` runs from mjcb_control, which MuJoCo calls just before the
    # actuation stage.
    eval_in_dyn = True

    def control(self, d):
        """Evaluate every muscle in ``d`` (the twin's own MjData): content rates, valve-end
        pressure rates and forces.

        Per muscle: the pressure (:meth:`pressure`); with the valve, the content rate of
        eq. (3) (:func:`pamtwin.physics.gas.content_rate`) from the valve flow (:meth:`flow`),
        or, on a two-node line, from the tube flow (:meth:`tube_flow`) with the valve end a
        rigid volume (:func:`pamtwin.physics.gas.fixed_volume_pressure_rate`); with prescribed
        pressures, the first-order source (:func:`pamtwin.physics.gas.pressure_source_rate`,
        :func:`pamtwin.physics.gas.content_rate_for_pressure_rate`); the tension (:meth:`tension`).
        """
        if d is not self.data:
            raise foreign_data()
        act = d.act.tolist()
        lengths = d.actuator_length.tolist()
        vel = d.actuator_velocity.tolist()
        ctrl = d.ctrl.tolist()
        gamma, rt, p0 = self.gamma, self.rt, self.p0
        adot, fneg = self._adot, self._fneg
        for k, i in enumerate(self.ids):
            theta = act[self.actadr[k]]
            s = lengths[i] - self.offset[k]
            v = self.volume(s) + self.vtube[k]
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
                adot[k] = theta / p * (dp + gamma * p * self.volume_slope(s) * vel[i] / v)
            f = (p - p0) * self.force_gain(s)
            fneg[k] = -f if f > 0.0 else 0.0
            if self._bp is not None:
                self._bp[self._bp_idx[k]] = fneg[k]

    def opening(self, u):
        """Spool opening at the (saturated) voltage ``u``: :func:`pamtwin.physics.valve.curve_opening` on the
        measured curve, else :func:`pamtwin.physics.valve.spool_opening` (linear)."""
        if self.curve:
            cv = self.curve_v
            i = bisect.bisect_right(cv, u) - 1
            i = 0 if i < 0 else (len(cv) - 2 if i > len(cv) - 2 else i)
            return self.curve_x[i] + (u - cv[i]) * self.curve_slope[i]
        x = (u - self.u0) / self.span
        return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)

    def flow_bench(self, u, p):
        """Valve mass flow into the muscle with the real valve's centre leakage, kg/s:
        :func:`pamtwin.physics.valve.valve_flow_leaky` (ISO 6358 edges; ``u`` is the spool's voltage)."""
        if u > self.umax:
            u = self.umax
        elif u < 0.0:
            u = 0.0
        x = self.opening(u)
        q = 0.0
        for port, frac in ((self.ps, x if x > 0.0 else 0.0), (self.p0, -x if x < 0.0 else 0.0)):
            k = frac * self.kflow + self.kleak
            if k == 0.0 or p == port:
                continue
            if p < port:
                q += self.iso_flow(port, p, k / self.kflow)
            else:
                q -= self.iso_flow(p, port, k / self.kflow)
        return q

    def muscle_state(self, act, length, length_rate, k):
        """Pressure, muscle length, its rate and tension of muscle ``k`` with the non-idealities.

        ``length`` and ``length_rate`` are the tendon path's less the offset.
        Tension: :func:`pamtwin.physics.tendon.cable_tension_n` with an elastic
        attachment, else eq. (6) (``>= 0``) plus the braid's Dahl force and
        viscous term, never below 0.  Returns ``(p, s, sdot, tension, f_muscle)``
        with ``f_muscle`` the muscle's own force less its viscous term.
        """
        lay = self.layout[k]
        a = self.actadr[k]
        s = act[a + lay.length] if lay.length >= 0 else length
        v = self.volume(s) + self.vtube[k]
        p = act[a] * (self.vref[k] / v) ** self.gamma
        f6 = self.muscle_force(p, s, k)
        fm = (f6 if f6 > 0.0 else 0.0) + (act[a + lay.braid] if lay.braid >= 0 else 0.0)
        if lay.length >= 0:
            sdot = tendon.muscle_length_rate(length - s, length_rate, fm, self.kt, self.ct, self.cv)
            t = tendon.cable_tension_n(length - s, length_rate, sdot, self.kt, self.ct)
        else:
            sdot = length_rate
            t = fm + self.cv * sdot
            t = t if t > 0.0 else 0.0
        return p, s, sdot, t, fm

    def control_bench(self, d):
        """:meth:`control` with the non-idealities: every state's rate and every force of ``d``.

        Per muscle, after :meth:`muscle_state`: the spool's 2nd-order lag
        (:func:`pamtwin.physics.elements.second_order_rates`) between the
        command and the voltage the flow sees; the flow with leakage
        (:meth:`flow_bench`); the content (and valve-end) rates as in
        :meth:`control`; the sensor's lag (:func:`pamtwin.physics.elements.first_order_rate`);
        the Dahl rate of the braid force (:func:`pamtwin.physics.friction.dahl_target`
        with the exact step :func:`pamtwin.physics.elements.relaxation_rate`); the
        muscle length rate.  The joint's LuGre torque
        (:func:`pamtwin.physics.friction.lugre_torque_nm`) goes to its own actuator.
        """
        if d is not self.data:
            raise foreign_data()
        # the laws named in the docstring, inlined in the same order of operations (bit for bit what
        # the law functions and muscle_state give; tests/test_bench_physics.py pins them): the calls
        # were half the cost of a bench evaluation
        act = d.act.tolist()
        lengths = d.actuator_length.tolist()
        vel = d.actuator_velocity.tolist()
        ctrl = d.ctrl.tolist()
        gamma, rt, h, p0 = self.gamma, self.rt, self.h, self.p0
        vc, fck, hck = self.vc, self.fck, self.hck
        kt, ct, cv = self.kt, self.ct, self.cv
        umax, u0, span, ps, kflow, kleak = self.umax, self.u0, self.span, self.ps, self.kflow, self.kleak
        b_crit, r_lam, f_lam = self.b, self.r_lam, self.f_lam
        expm1 = math.expm1
        curve, opening = self.curve, self.opening
        for k, i in enumerate(self.ids):
            lay = self.layout[k]
            a = self.actadr[k]
            rates = self._rates[k]
            length = lengths[i] - self.offset[k]
            length_rate = vel[i]
            s = act[a + lay.length] if lay.length >= 0 else length
            v = (((vc[3] * s + vc[2]) * s + vc[1]) * s + vc[0]) + self.vtube[k]
            theta = act[a]
            p = theta * (self.vref[k] / v) ** gamma
            if not p > 0.0:
                for j in range(lay.size):
                    rates[j] = 0.0
                self._fneg[k] = 0.0
                if self._bp is not None:
                    self._bp[self._bp_idx[k]] = 0.0
                continue
            fc, hc = fck[k], hck[k]
            f6 = ((p - p0) * (((((fc[5] * s + fc[4]) * s + fc[3]) * s + fc[2]) * s + fc[1]) * s + fc[0])
                  + ((hc[2] * s + hc[1]) * s + hc[0]))
            fm = (f6 if f6 > 0.0 else 0.0) + (act[a + lay.braid] if lay.braid >= 0 else 0.0)
            if lay.length >= 0:
                e = length - s
                sdot = (kt * e + ct * length_rate - fm) / (cv + ct)
                km = ((p - p0) * ((((5.0 * fc[5] * s + 4.0 * fc[4]) * s + 3.0 * fc[3]) * s + 2.0 * fc[2]) * s + fc[1])
                      + (2.0 * hc[2] * s + hc[1])) if f6 > 0.0 else 0.0
                km = km if km > 0.0 else 0.0
                if kt * e + ct * (length_rate - sdot) > 0.0:
                    lam = (kt + km) / (cv + ct)
                    r_eq = length_rate * kt / (kt + km)
                else:
                    sdot = -fm / cv          # slack
                    lam = km / cv
                    r_eq = 0.0
                t = kt * e + ct * (length_rate - sdot)
                t = t if t > 0.0 else 0.0
                a_s = lam * h            # the length's exact relaxation step (physics.tendon.muscle_length_step_rate)
                if a_s < 1e-9:
                    s_rate = sdot
                else:
                    phi = -expm1(-a_s) / a_s
                    s_rate = phi * sdot + (1.0 - phi) * r_eq
            else:
                sdot = length_rate
                t = fm + cv * sdot
                t = t if t > 0.0 else 0.0
            u = ctrl[i]
            if lay.spool >= 0:
                x, xd = act[a + lay.spool], act[a + lay.spool + 1]
                wn = self.wn
                rates[lay.spool] = xd
                rates[lay.spool + 1] = wn * wn * (u - x) - 2.0 * self.zeta * wn * xd
                u = x
            cmd = self.p_cmd[k]
            if lay.node >= 0:
                pa = act[a + lay.node]
                q_line = self.tube_flow(pa, p, k)
                if cmd is None:
                    rates[lay.node] = gamma * rt * (self.flow_bench(u, pa) - q_line) / self.vnode[k]
                else:
                    rates[lay.node] = (cmd - pa) / PRESSURE_SOURCE_TAU_S
                rates[0] = gamma * rt * q_line * theta / (p * v)
                p_sensed = pa if self.sensor_at_valve else p
            elif cmd is None:
                # flow_bench, inlined (the same operations): both metering edges of the leaky valve
                if u > umax:
                    u = umax
                elif u < 0.0:
                    u = 0.0
                if curve:
                    x = opening(u)
                else:
                    x = (u - u0) / span
                    if x > 1.0:
                        x = 1.0
                    elif x < -1.0:
                        x = -1.0
                q = 0.0
                for port, frac in ((ps, x if x > 0.0 else 0.0), (p0, -x if x < 0.0 else 0.0)):
                    kq = frac * kflow + kleak
                    if kq == 0.0 or p == port:
                        continue
                    up, down = (port, p) if p < port else (p, port)
                    r = down / up
                    kk = kq / kflow * kflow * up
                    if r <= b_crit:
                        f = kk
                    elif r >= r_lam:
                        f = kk * f_lam * (1.0 - r) / (1.0 - r_lam)
                    else:
                        xx = (r - b_crit) / (1.0 - b_crit)
                        f = kk * math.sqrt(1.0 - xx * xx)
                    q = q + f if p < port else q - f
                rates[0] = gamma * rt * q * theta / (p * v)
                p_sensed = p
            else:
                dp = (cmd - p) / PRESSURE_SOURCE_TAU_S
                rates[0] = theta / p * (dp + gamma * p * self.volume_slope(s) * sdot / v)
                p_sensed = p
            if lay.sensor >= 0:
                rates[lay.sensor] = (p_sensed - act[a + lay.sensor]) / self.tau_sensor
            if lay.braid >= 0:
                if sdot == 0.0:
                    rates[lay.braid] = 0.0
                else:
                    g = p - p0
                    limit = self.f0 + self.f1 * (g if g > 0.0 else 0.0)
                    target = limit if sdot > 0.0 else -limit
                    r = self.kh * abs(sdot) / limit
                    ar = r * h
                    fh = act[a + lay.braid]
                    rates[lay.braid] = r * (target - fh) if ar < 1e-9 else (target - fh) * (-expm1(-ar)) / h
            if lay.length >= 0:
                rates[lay.length] = s_rate
            self._fneg[k] = -t
            if self._bp is not None:
                self._bp[self._bp_idx[k]] = -t
        if self.lugre:
            jv = vel[self.jf_id]
            z = act[self.jf_adr]
            if jv == 0.0:
                zdot = 0.0
            else:
                rv = jv / self.vs
                g = self.tc + (self.ts - self.tc) * math.exp(-rv * rv)
                target = (g if jv > 0.0 else -g) / self.s0
                r = self.s0 * abs(jv) / g
                ar = r * h
                zdot = r * (target - z) if ar < 1e-9 else (target - z) * (-expm1(-ar)) / h
            self._zdot = zdot
            self._jf_force = -(self.s0 * z + self.s1 * zdot + self.s2 * jv)
            if self._bp is not None:
                self._bp[self._jf_bp] = self._jf_force

    def act_dot_bench(self, d, i):
        """mjcb_act_dyn with the non-idealities: the rates of actuator ``i``'s whole activation block."""
        if i == self.jf_id:
            return self._zdot
        k = self.slot.get(i)
        if k is None:
            return 0.0
        if k == 0 and self.eval_in_dyn:
            self.control_bench(d)
        rates = self._rates[k]
        if len(rates) > 1:
            adr = self.actadr[k]
            d.act_dot[adr:adr + len(rates)] = rates
        return rates[0]

    def bias_bench(self, d, i):
        """mjcb_act_bias with the non-idealities (fallback path)."""
        if i == self.jf_id:
            return self._jf_force
        k = self.slot.get(i)
        return self._fneg[k] if k is not None else 0.0

    def act_dot(self, d, i):
        """mjcb_act_dyn: the content rate of actuator ``i`` (and its valve-end node's pressure rate)."""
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
        """mjcb_act_bias (fallback path): the force of actuator ``i`` from this evaluation, N (negative: pulls)."""
        k = self.slot.get(i)
        return self._fneg[k] if k is not None else 0.0

    def sensor(self, d, stage):
        """mjcb_sensor: the pressure sensors (:meth:`pressure`) at the position stage."""
        if stage != mujoco.mjtStage.mjSTAGE_POS or not self.sensor_adr:
            return
        if self.nonideal:
            for adr, k in self.sensor_adr:
                d.sensordata[adr] = self.pressure_k(d, k)
            return
        act = d.act.tolist()
        lengths = d.actuator_length.tolist()
        for adr, k in self.sensor_adr:
            d.sensordata[adr] = self.pressure(act[self.actadr[k]], lengths[self.ids[k]] - self.offset[k], k)


class BenchPhysics(PamPhysics):
    """:class:`PamPhysics` with the bench's non-idealities: the callbacks are the ``*_bench`` kernels.

    A class of its own (not methods rebound on the instance), so the ideal
    twin runs exactly the ideal code and a twin is freed, and its hooks
    removed, as soon as its last reference goes.
    """
    control = PamPhysics.control_bench
    act_dot = PamPhysics.act_dot_bench
    bias = PamPhysics.bias_bench


def physics_class(model: mujoco.MjModel, params: TestbedParams) -> type:
    """:class:`BenchPhysics` where the parameters switch a non-ideality on, else :class:`PamPhysics`."""
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)]
    # braid damping alone needs the bench kernel too: the ideal kernel's tension is eq. (6) only
    bench = (any(nonideal_flags(params)) or JOINT_FRICTION in names or params.muscle.damping_n_s_m > 0
             or params.muscle.force_law == "map"
             or (params.valve.model == "iso6358" and (params.valve.leak_conductance_m3_s_pa > 0
                                                      or len(params.valve.opening_curve_v) > 0)))
    return BenchPhysics if bench else PamPhysics


def make_physics(model: mujoco.MjModel, data: mujoco.MjData, params: TestbedParams,
                 actuator_names: Sequence[str]) -> PamPhysics:
    """The physics for a twin's model: an instance of :func:`physics_class`."""
    return physics_class(model, params)(model, data, params, actuator_names)
