"""Physics tests that fail on real bugs of the valve and gas laws, and the polynomial valve in every mode.

Three mutations of the physics used to survive the suite; each is killed
here twice, in the law (pamtwin.physics) and in the twin's kernel
(pamtwin.twin.kernels), so that a consistent change of both (which
tests/test_kernels.py cannot see) fails too:

(a) no back-flow to the supply when the muscle pressure exceeds it (the
    ``p > port`` branch of ``valve_flow_iso`` / ``PamPhysics.flow`` with the
    spool open to the supply): ``test_valve_open_to_supply_rests_at_the_supply_from_either_side`` (law),
    ``test_twin_vents_a_muscle_above_supply_like_an_independent_integration`` (kernel);
(b) the sign of psi in eq. (5) (``valve_flow_eq5`` / the kernel's polynomial branch):
    ``test_eq5_valve_fills_above_and_vents_below_the_closed_voltage`` (law),
    ``test_polynomial_valve_twin_matches_an_independent_integration`` (kernel);
(c) the sign of the compression compensation in prescribed-pressure mode
    (``gas.content_rate_for_pressure_rate`` / ``PamPhysics.control``):
    ``test_content_rate_holds_a_prescribed_pressure_path_under_compression`` (law),
    ``test_prescribed_pressure_tracks_its_first_order_source_while_the_arm_moves`` (kernel).

The references are computed here, independently of the code under test:
ISO 6358 and eq. (5) written out again, equilibria by ``brentq``, and the
same equations integrated by ``solve_ivp``.
"""
import math

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from pamtwin import Twin, load_params
from pamtwin.params import PROFILES
from pamtwin.physics import gas, muscle, valve
from pamtwin.run.loop import run_scenario
from pamtwin.run.scenario import load_scenario
from pamtwin.twin.kernels import PRESSURE_SOURCE_TAU_S

#: the one parameter set every twin and every reference of this file is built from
P = load_params(PROFILES["ideal"])   # the laws of the ideal twin (the bench's: test_bench_physics.py)
P0, PS = P.gas.atmospheric_pa, P.valve.supply_pa
GAMMA, T = P.gas.gamma, P.gas.temperature_k
RT = P.gas.gas_constant_j_kg_k * T
C, B = P.valve.sonic_conductance_m3_s_pa, P.valve.critical_pressure_ratio
DT = P.sim.control_dt_s
#: the arm held still (huge inertia and damping): the muscle volumes stay put
HELD = {"arm.arm_inertia_kg_m2": 1e7, "arm.viscous_friction_nm_s_rad": 1e7}
TUBES = {"no-tube": {}, "lumped-10m": {"line.model": "lumped", "line.tube_length_m": 10.0},
         "two-node-10m": {"line.model": "two-node", "line.tube_length_m": 10.0}}


# ---- independent references -----------------------------------------------------------
def iso_flow(p_up, p_down, conductance):
    """ISO 6358 mass flow from ``p_up`` to ``p_down`` (>= 0), written out again: choked below the critical
    ratio b, the subsonic ellipse above it, linear in the pressure difference above the laminar ratio."""
    r = p_down / p_up
    k = conductance * valve.RHO_ANR_KG_M3 * math.sqrt(valve.T_ANR_K / T) * p_up
    if r <= B:
        return k
    rl = valve.LAMINAR_RATIO
    if r >= rl:
        return k * math.sqrt(1.0 - ((rl - B) / (1.0 - B)) ** 2) * (1.0 - r) / (1.0 - rl)
    return k * math.sqrt(1.0 - ((r - B) / (1.0 - B)) ** 2)


def iso_valve(u, p):
    """The 5/3 valve: opening x = (u - 5)/5 of the conductance, to the supply (x > 0) or the exhaust (x < 0);
    gas flows from the higher pressure to the lower, kg/s into the muscle."""
    x = max(-1.0, min(1.0, (u - 5.0) / 5.0))
    if x == 0.0:
        return 0.0
    port = PS if x > 0 else P0
    return iso_flow(port, p, abs(x) * C) if p < port else -iso_flow(p, port, abs(x) * C)


def eq5_valve(u, p):
    """Eq. (5), q = phi(p) + psi(p) u (numpy's polyval), u in [0, 10] V, no flow past the port it points to."""
    u = max(0.0, min(10.0, u))
    q = npoly.polyval(p, P.valve.phi_coeffs) + npoly.polyval(p, P.valve.psi_coeffs) * u
    return 0.0 if (q < 0.0 and p <= P0) or (q > 0.0 and p >= PS) else q


def volume(s):
    return npoly.polyval(s, P.muscle.volume_coeffs)


def volume_slope(s):
    return npoly.polyval(s, npoly.polyder(P.muscle.volume_coeffs))


def lengths(alpha):
    a = P.arm
    return a.length_at_zero_m - a.pulley_radius_m * alpha, a.length_at_zero_m + a.pulley_radius_m * alpha


def arm_acceleration(alpha, omega, p1, p2):
    """The rigid arm with both muscles, eq. (6) limited to tension, gravity and viscous friction (rad/s^2)."""
    a = P.arm
    g = lambda s: npoly.polyval(s, P.muscle.force_coeffs)  # noqa: E731
    s1, s2 = lengths(alpha)
    f1, f2 = max(0.0, (p1 - P0) * g(s1)), max(0.0, (p2 - P0) * g(s2))
    inertia = a.arm_inertia_kg_m2 + 0.5 * a.pulley_mass_kg * a.pulley_radius_m ** 2 + 1e-6 * a.payload_distance_m ** 2
    moment = a.gravity_m_s2 * (a.arm_mass_kg * a.arm_com_m + 1e-6 * a.payload_distance_m)
    return (a.pulley_radius_m * (f1 - f2) - moment * math.cos(alpha) - a.viscous_friction_nm_s_rad * omega) / inertia


def one_step_bound(valve_volume_m3, dt_s):
    """The most an explicit step can carry the pressure past a port: the largest eq. (5) flow over the
    valve's range, for one physics step, into the smallest volume the valve fills (eq. (3) at rest), Pa."""
    grid = np.linspace(P0, PS, 201)
    q = max(abs(npoly.polyval(p, P.valve.phi_coeffs) + npoly.polyval(p, P.valve.psi_coeffs) * u)
            for p in grid for u in (0.0, 10.0))
    return GAMMA * RT * q * dt_s / valve_volume_m3


# ---- (a) back-flow to the supply ---------------------------------------------------------------
@pytest.mark.parametrize("u", [6.0, 7.5, 10.0])
def test_valve_open_to_supply_rests_at_the_supply_from_either_side(u):
    """Kills (a) in the law: the valve open to the supply is a restriction between muscle and supply, so the
    supply pressure is its one equilibrium, approached from below (filling) and from above (venting back).

    Eq. (3) of a rigid muscle with ``valve_flow_iso``, integrated by solve_ivp from 8.5 bar and from 3 bar abs.
    """
    law = lambda p: valve.valve_flow_iso(u, p, PS, P0, C, B, T)  # noqa: E731
    assert brentq(law, 2.0 * P0, 1.5 * PS, xtol=1e-6) == pytest.approx(PS, abs=1e-3)
    assert law(1.2 * PS) < 0.0 < law(0.8 * PS)
    v = volume(0.405)
    for p_start in (8.5e5, 3.0e5):
        sol = solve_ivp(lambda t, p: [gas.fixed_volume_pressure_rate(law(p[0]), v, RT, GAMMA)], (0.0, 0.5),
                        [p_start], method="LSODA", rtol=1e-10, atol=1e-6, dense_output=True)
        assert sol.success
        path = sol.sol(np.linspace(0.0, 0.5, 501))[0]
        assert np.all(np.diff(path) * np.sign(PS - p_start) > -1e-6), "a monotone approach"
        assert abs(path[-1] - PS) < 1e-3 * abs(p_start - PS)


def test_twin_vents_a_muscle_above_supply_like_an_independent_integration():
    """Kills (a) in the kernel: muscles above the supply pressure (8.5 bar abs), valves open to the supply
    (10 V and 7.5 V), arm held.  The pressures fall to the supply as eq. (3) of the rigid muscle with the ISO
    valve, integrated by solve_ivp, says (RK4 twin: within 0.1 % of the fall), and the Euler twin rests at the
    valve's equilibrium (brentq of the ISO valve written out here).
    """
    u, p_start, n = (10.0, 7.5), 8.5e5, 200
    tw = Twin(P, overrides={**HELD, "sim.integrator": "rk4"})
    tw.reset(pressures_pa=[p_start, p_start])
    vols = [volume(s) for s in tw.lengths_m()]
    got = [tw.pressures_pa()]
    for _ in range(n):
        tw.step(list(u))
        got.append(tw.pressures_pa())
    got = np.array(got)
    rhs = lambda t, p: [GAMMA * RT * iso_valve(u[k], p[k]) / vols[k] for k in range(2)]  # noqa: E731
    sol = solve_ivp(rhs, (0.0, n * DT), [p_start, p_start], t_eval=np.arange(n + 1) * DT, method="LSODA",
                    rtol=1e-10, atol=1e-6)
    assert sol.success
    fall = p_start - PS
    assert np.all(sol.y[:, -1] - PS < 1e-3 * fall), "the reference must reach the supply within the run"
    assert np.max(np.abs(got - sol.y.T)) < 1e-3 * fall

    tw = Twin(P, overrides=HELD)       # the default integrator
    tw.reset(pressures_pa=[p_start, p_start])
    for _ in range(n):
        tw.step(list(u))
    for k in range(2):
        p_eq = brentq(lambda p: iso_valve(u[k], p), 2.0 * P0, 1.5 * PS, xtol=1e-6)
        assert abs(tw.pressures_pa()[k] - p_eq) < 1.0


# ---- (b) the sign of psi in eq. (5) -------------------------------------------------------------
def test_eq5_valve_fills_above_and_vents_below_the_closed_voltage():
    """Kills (b) in the law: eq. (5) is fitted to the ISO valve, which fills the muscle above the closed
    voltage and vents it below; between the ports the fitted flow must have the ISO valve's direction and
    grow with the voltage (psi > 0: more voltage, more opening to the supply)."""
    phi, psi = P.valve.phi_coeffs, P.valve.psi_coeffs
    for p in np.linspace(P0 + 0.2e5, PS - 0.2e5, 12).tolist():
        qs = []
        for u in np.linspace(0.0, 10.0, 21).tolist():
            q = valve.valve_flow_poly(u, p, phi, psi, supply_pa=PS, exhaust_pa=P0)
            q_iso = iso_valve(u, p)
            if abs(u - 5.0) > 0.2:
                assert np.sign(q) == np.sign(q_iso) == np.sign(u - 5.0), (u, p, q, q_iso)
            qs.append(q)
        assert np.all(np.diff(qs) > 0.0)


def test_polynomial_valve_twin_matches_an_independent_integration():
    """Kills (b) in the kernel: with ``valve.model: polynomial`` and a voltage chirp around the closed
    voltage, the twin (RK4) follows eq. (3), eq. (5), eq. (6) and the rigid arm integrated by solve_ivp.

    The chirp keeps the arm off its stops (which the reference does not model).  RK4 at 0.5 ms against a
    1e-9 reference agrees to about 0.003 deg and 15 Pa; a flipped psi vents both muscles at any voltage.
    """
    chirp = lambda t: 5.0 + 0.2 * math.sin(2 * math.pi * (0.3 * t + 0.2 * t * t))  # noqa: E731
    tw = Twin(P, overrides={"valve.model": "polynomial", "arm.coulomb_friction_nm": 0.0, "sim.integrator": "rk4"})
    tw.reset(angle_rad=0.0, pressures_pa=[3.5e5, 3.5e5])
    n = 2000
    got = [[tw.angle_rad, *tw.pressures_pa()]]
    for k in range(n):
        u = chirp(k * DT)
        tw.step([u, 10.0 - u])
        got.append([tw.angle_rad, *tw.pressures_pa()])
    got = np.array(got)

    def rhs(t, x):
        alpha, omega, p1, p2 = x
        u = chirp(math.floor(t / DT + 1e-9) * DT)       # held over the control period, as the twin does
        (s1, s2), r = lengths(alpha), P.arm.pulley_radius_m
        dp1 = gas.pressure_rate(p1, eq5_valve(u, p1), volume(s1), volume_slope(s1), -r * omega,
                                P.gas.gas_constant_j_kg_k, T, GAMMA)
        dp2 = gas.pressure_rate(p2, eq5_valve(10.0 - u, p2), volume(s2), volume_slope(s2), r * omega,
                                P.gas.gas_constant_j_kg_k, T, GAMMA)
        return [omega, arm_acceleration(alpha, omega, p1, p2), dp1, dp2]

    sol = solve_ivp(rhs, (0.0, n * DT), [0.0, 0.0, 3.5e5, 3.5e5], t_eval=np.arange(n + 1) * DT, method="RK45",
                    rtol=1e-9, atol=[1e-10, 1e-8, 1e-3, 1e-3], max_step=DT / 2)
    assert sol.success
    ref_angle = sol.y[0]
    assert math.radians(10) < np.ptp(ref_angle) and np.max(np.abs(ref_angle)) < P.arm.angle_limit_rad - 0.1
    assert np.ptp(sol.y[2]) > 0.5e5, "the chirp must move the pressures"
    assert math.degrees(np.max(np.abs(got[:, 0] - sol.y[0]))) < 0.01
    assert np.max(np.abs(got[:, 1:] - sol.y[2:].T)) < 50.0


# ---- (c) the compression compensation of prescribed pressures ------------------------------------
def test_content_rate_holds_a_prescribed_pressure_path_under_compression():
    """Kills (c) in the law: the content rate that gives a pressure rate at a moving length
    (``gas.content_rate_for_pressure_rate``), integrated by solve_ivp along a prescribed length and pressure
    path, must reproduce that pressure path: the compression by the moving length is compensated exactly."""
    vc, w = P.muscle.volume_coeffs, 2 * math.pi * 2.0
    vref = muscle.volume_m3(P.muscle.rest_length_m, vc)
    s_of = lambda t: 0.40 + 0.04 * math.sin(w * t)  # noqa: E731
    sdot_of = lambda t: 0.04 * w * math.cos(w * t)  # noqa: E731
    p_of = lambda t: 4e5 + 1.5e5 * math.sin(1.3 * w * t)  # noqa: E731
    pdot_of = lambda t: 1.5e5 * 1.3 * w * math.cos(1.3 * w * t)  # noqa: E731

    def rhs(t, th):
        s = s_of(t)
        v = muscle.volume_m3(s, vc)
        p = muscle.pressure_pa(th[0], v, vref, GAMMA)
        return [gas.content_rate_for_pressure_rate(th[0], p, pdot_of(t), v, muscle.volume_slope_m2(s, vc),
                                                   sdot_of(t), GAMMA)]

    theta0 = muscle.content_pa(p_of(0.0), muscle.volume_m3(s_of(0.0), vc), vref, GAMMA)
    ts = np.linspace(0.0, 1.0, 401)
    sol = solve_ivp(rhs, (0.0, 1.0), [theta0], t_eval=ts, rtol=1e-11, atol=1e-6)
    assert sol.success
    p = [muscle.pressure_pa(th, muscle.volume_m3(s_of(t), vc), vref, GAMMA) for t, th in zip(ts, sol.y[0])]
    # the compression alone would move the pressure by tens of kPa over this path
    compression = max(abs(GAMMA * p_of(t) * muscle.volume_slope_m2(s_of(t), vc) * sdot_of(t)
                          / muscle.volume_m3(s_of(t), vc)) for t in ts) / w
    assert compression > 5e4
    assert np.max(np.abs(np.array(p) - [p_of(t) for t in ts])) < 1e-6 * compression


def test_prescribed_pressure_tracks_its_first_order_source_while_the_arm_moves():
    """Kills (c) in the kernel: a 2 Hz +/-1.5 bar antagonistic prescribed sine around 3 bar swings the arm
    from stop to stop; each muscle pressure must follow its first-order source dp/dt = (p_cmd - p)/tau
    (the command held over the control period), integrated here by solve_ivp, whatever the arm does.

    Tolerance, from the source's own lag L = max |p_cmd - p_source|: the twin runs RK4, whose error on the
    source alone is about (h/tau)^4/120 = 3e-5 of L (h = 0.5 ms, tau = 2 ms); 2 % of L leaves room for the
    compensation's own truncation.  A compensation of the wrong sign adds twice the compression rate
    gamma p |dV/ds| |sdot| / V, a pressure error of about tau times that; the test checks that this is many
    times the tolerance on the motion the twin actually made.
    """
    tau, n, pm, amp, w = PRESSURE_SOURCE_TAU_S, 2000, P0 + 3e5, 1.5e5, 2 * math.pi * 2.0
    cmd = lambda t: np.array([pm + amp * math.sin(w * t), pm - amp * math.sin(w * t)])  # noqa: E731
    tw = Twin(P, overrides={"sim.integrator": "rk4"})
    tw.reset(pressures_pa=list(cmd(0.0)))
    got, motion, angles = [tw.pressures_pa()], [], []
    for k in range(n):
        tw.step(pressures_pa=list(cmd(k * DT)))
        got.append(tw.pressures_pa())
        motion.append((tw.velocity_rad_s, *tw.pressures_pa(), *tw.lengths_m()))
        angles.append(tw.angle_rad)
    got = np.array(got)
    sol = solve_ivp(lambda t, p: (cmd(math.floor(t / DT + 1e-9) * DT) - p) / tau, (0.0, n * DT), cmd(0.0),
                    t_eval=np.arange(n + 1) * DT, method="RK45", rtol=1e-10, atol=1e-4, max_step=DT / 4)
    assert sol.success
    src = sol.y.T
    held = np.array([cmd(k * DT) for k in range(n)])
    lag = np.max(np.abs(held - src[1:]))
    tol = 0.02 * lag
    r = P.arm.pulley_radius_m
    rate = max(abs(GAMMA * p * volume_slope(s) * r * om / volume(s))
               for om, p1, p2, s1, s2 in motion for p, s in ((p1, s1), (p2, s2)))
    assert math.degrees(np.ptp(angles)) > 60.0 and rate * tau > 20 * tol, "the arm must compress the muscles"
    assert np.max(np.abs(got - src)) < tol


# ---- the polynomial valve in every mode ---------------------------------------------------------
def _filled_volume(ov):
    """The smallest volume a valve fills: the muscle at rest length plus the joined tube, or the valve-end
    node of a two-node tube (half the tube)."""
    L = ov.get("line.tube_length_m", 0.0)
    vt = math.pi / 4 * P.line.tube_inner_diameter_m ** 2 * L
    if ov.get("line.model") == "two-node" and L > 0:
        return vt / 2
    return volume(P.muscle.rest_length_m) + vt


@pytest.mark.parametrize("tube", list(TUBES))
def test_polynomial_valve_sustained_exhaust_rests_at_the_ports(tube):
    """8 V / 2 V held from 3 bar: one muscle fills to the supply, the other vents to the atmosphere, and no
    pressure (muscle or valve end) passes a port by more than one explicit step's flow.  Eq. (5) alone does
    not vanish at the ports and drove the venting muscle to a negative pressure in 0.1 s."""
    ov = {"valve.model": "polynomial", **TUBES[tube]}
    tw = Twin(P, overrides=ov)
    tw.reset(pressures_pa=[P0 + 3e5, P0 + 3e5])
    delta = one_step_bound(_filled_volume(ov), P.sim.physics_dt_s)
    lo, hi = [], []
    for _ in range(1500):
        tw.step([8.0, 2.0])
        both = tw.pressures_pa() + tw.valve_end_pressures_pa()
        lo.append(min(both))
        hi.append(max(both))
    assert min(lo) >= P0 - delta and max(hi) <= PS + delta
    p1, p2 = tw.pressures_pa()
    assert abs(p1 - PS) <= delta and abs(p2 - P0) <= delta
    assert tw.angle_rad > P.arm.angle_limit_rad - 0.01, "the filled muscle pulls the arm to its stop"


@pytest.mark.parametrize("tube", list(TUBES))
def test_polynomial_valve_twin_takes_prescribed_pressures(tube):
    """Prescribed pressures bypass the valves: 5 bar / 1 bar gauge held from 3 bar (arm held) settle at
    the commands, the fixed point of the first-order source (at the valve end, and in the muscle once the
    tube has equalized)."""
    tw = Twin(P, overrides={"valve.model": "polynomial", **TUBES[tube], **HELD})
    tw.reset(pressures_pa=[P0 + 3e5, P0 + 3e5])
    target = [P0 + 5e5, P0 + 1e5]
    for _ in range(1000):
        tw.step(pressures_pa=target)
    np.testing.assert_allclose(tw.valve_end_pressures_pa(), target, rtol=1e-9)
    np.testing.assert_allclose(tw.pressures_pa(), target, rtol=1e-6)


@pytest.mark.parametrize("name,sets", [
    ("square-4bar", []),
    ("square-4bar", ["params.line.model=lumped", "params.line.tube_length_m=1.0"]),
    ("square-4bar", ["params.line.model=two-node", "params.line.tube_length_m=1.0"]),
    ("tube-10m", []),
], ids=["no-tube", "lumped-1m", "two-node-1m", "tube-10m"])
def test_polynomial_valve_twin_under_the_cascade(name, sets, ideal_as_measured):
    """The closed-loop cascade on the twin with the valve of eq. (5), the controller's own valve model:
    the 20 deg step of square-4bar (at 0.5 s) is inside its 5 % settling band (1 deg) 0.4 s later and stays
    there (a 1 m tube changes little), and the 10 m tube's sine tracks within the paper's 1 deg (claim 13)
    once its start-up transient (0.5 s) is over."""
    # the ideal twin's settings these bands were measured with (conftest.ideal_as_measured)
    sc = load_scenario(name, sets=["params.valve.model=polynomial", *ideal_as_measured(name), *sets],
                       duration_s=1.5)
    rows = []
    res = run_scenario(sc, None, P, on_sample=lambda s: rows.append((s["t_s"], s["angle_rad"], s["angle_ref_rad"])))
    assert res.status == "complete"
    t, err = np.array([r[0] for r in rows]), np.degrees([r[1] - r[2] for r in rows])
    if name == "tube-10m":
        assert np.max(np.abs(err[t >= 0.5])) < 1.0
    else:
        assert np.max(np.abs(err[t >= 0.9])) < 1.0
