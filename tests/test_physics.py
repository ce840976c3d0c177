"""Model equations against independent computations: conservation, equilibrium, ODE, limits."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from pamtwin import Twin, load_params
from pamtwin.params import PROFILES
from pamtwin.physics import iso6358_mass_flow, polyval_asc, pressure_rate, valve_flow_iso, valve_flow_poly

P = load_params(PROFILES["ideal"])   # the laws of the ideal twin (the bench's: test_bench_physics.py)
P0, PS = P.gas.atmospheric_pa, P.valve.supply_pa


def test_closed_valves_conserve_gas_and_polytropic_invariant():
    """Valves at 5 V, arm swinging between its gas springs for 10 s."""
    tw = Twin(P)
    tw.reset(angle_rad=0.1, velocity_rad_s=2.0, pressures_pa=[3e5, 5e5])
    m0 = tw.gas_mass_kg()
    vol = lambda s: polyval_asc(P.muscle.volume_coeffs, s)  # noqa: E731
    inv0 = [p * vol(s) ** P.gas.gamma for p, s in zip(tw.pressures_pa(), tw.lengths_m())]
    angles = []
    for _ in range(10000):
        tw.step([5.0, 5.0])
        angles.append(tw.angle_rad)
    assert np.ptp(angles) > 0.05, "the arm must actually move for this test to mean anything"
    inv = [p * vol(s) ** P.gas.gamma for p, s in zip(tw.pressures_pa(), tw.lengths_m())]
    np.testing.assert_allclose(tw.gas_mass_kg(), m0, rtol=1e-6)
    np.testing.assert_allclose(inv, inv0, rtol=1e-6)


def test_isothermal_limit_conserves_ideal_gas_mass():
    """With gamma = 1 the conserved quantity is the ideal-gas mass pV/(rT) of eq. (2)."""
    tw = Twin(P, overrides={"gas.gamma": 1.0})
    tw.reset(angle_rad=-0.1, velocity_rad_s=-1.5, pressures_pa=[4e5, 2.5e5])
    rt = P.gas.gas_constant_j_kg_k * P.gas.temperature_k
    mass = lambda: [p * polyval_asc(P.muscle.volume_coeffs, s) / rt for p, s in zip(tw.pressures_pa(), tw.lengths_m())]  # noqa
    m0 = mass()
    for _ in range(5000):
        tw.step([5.0, 5.0])
    np.testing.assert_allclose(mass(), m0, rtol=1e-6)


def _gravity_moment(p, payload_kg=0.0):
    a = p.arm
    return a.gravity_m_s2 * (a.arm_mass_kg * a.arm_com_m + max(payload_kg, 1e-6) * a.payload_distance_m)


def _torque(alpha, p1, p2, p=P):
    g = lambda s: polyval_asc(p.muscle.force_coeffs, s)  # noqa: E731
    a = p.arm
    s1, s2 = a.length_at_zero_m - a.pulley_radius_m * alpha, a.length_at_zero_m + a.pulley_radius_m * alpha
    f1, f2 = max(0.0, (p1 - P0) * g(s1)), max(0.0, (p2 - P0) * g(s2))
    return a.pulley_radius_m * (f1 - f2)


@pytest.mark.parametrize("p1,p2,payload", [(4e5, 4e5, 0.0), (4.6e5, 3.4e5, 0.0), (3e5, 3.6e5, 2.0)])
def test_constant_pressures_settle_at_independent_torque_balance(p1, p2, payload):
    tw = Twin(P, overrides={"arm.coulomb_friction_nm": 0.0, "arm.viscous_friction_nm_s_rad": 1.0,
                         "arm.payload_kg": payload})
    tw.reset(angle_rad=0.0, pressures_pa=[p1, p2])
    for _ in range(12000):   # 12 s: the heavy pulley rings for a while before it rests
        tw.step(pressures_pa=[p1, p2])
    f = lambda al: _torque(al, p1, p2) - _gravity_moment(P, payload) * math.cos(al)  # noqa: E731
    alpha_eq = brentq(f, -0.69, 0.69, xtol=1e-12)
    assert abs(tw.velocity_rad_s) < 1e-4
    assert math.degrees(abs(tw.angle_rad - alpha_eq)) < 0.05


def _chirp(t):
    return 5.0 + 0.35 * math.sin(2 * math.pi * (0.3 * t + 0.5 * 0.4 * t * t))


def _twin_chirp(dt_s=None, seconds=5.0):
    ov = {"arm.coulomb_friction_nm": 0.0}
    if dt_s:
        ov["sim.physics_dt_s"] = dt_s
    tw = Twin(P, overrides=ov)
    tw.reset(angle_rad=0.0, pressures_pa=[3.5e5, 3.5e5])
    n = int(round(seconds / P.sim.control_dt_s))
    out = np.zeros((n + 1, 3))
    out[0] = [tw.angle_rad, *tw.pressures_pa()]
    for k in range(n):
        u = _chirp(k * P.sim.control_dt_s)
        tw.step([u, 10.0 - u])
        out[k + 1] = [tw.angle_rad, *tw.pressures_pa()]
    return out


def test_independent_ode_integration_matches_twin():
    """Eq. (3) in p, eq. (6), the rigid arm and an ISO 6358 valve, integrated by solve_ivp."""
    a, g = P.arm, P.gas
    vol = lambda s: polyval_asc(P.muscle.volume_coeffs, s)  # noqa: E731
    dvol = lambda s: P.muscle.volume_coeffs[1] + 2 * P.muscle.volume_coeffs[2] * s + 3 * P.muscle.volume_coeffs[3] * s * s  # noqa
    inertia = a.arm_inertia_kg_m2 + 0.5 * a.pulley_mass_kg * a.pulley_radius_m ** 2 + 1e-6 * a.payload_distance_m ** 2
    dt = P.sim.control_dt_s

    def rhs(t, x):
        al, w, p1, p2 = x
        u = _chirp(math.floor(t / dt + 1e-9) * dt)     # zero-order hold, like the twin
        s1, s2 = a.length_at_zero_m - a.pulley_radius_m * al, a.length_at_zero_m + a.pulley_radius_m * al
        sd1, sd2 = -a.pulley_radius_m * w, a.pulley_radius_m * w
        q1 = float(iso6358_flow(u, p1))
        q2 = float(iso6358_flow(10.0 - u, p2))
        dp1 = pressure_rate(p1, q1, vol(s1), dvol(s1), sd1, g.gas_constant_j_kg_k, g.temperature_k, g.gamma)
        dp2 = pressure_rate(p2, q2, vol(s2), dvol(s2), sd2, g.gas_constant_j_kg_k, g.temperature_k, g.gamma)
        acc = (_torque(al, p1, p2) - _gravity_moment(P) * math.cos(al) - a.viscous_friction_nm_s_rad * w) / inertia
        return [w, acc, dp1, dp2]

    def iso6358_flow(u, p):
        x = (u - 5.0) / 5.0
        if x > 0:
            return x * (iso6358_mass_flow(PS, p, P.valve.sonic_conductance_m3_s_pa, P.valve.critical_pressure_ratio,
                                          P.gas.temperature_k) if p < PS else -iso6358_mass_flow(p, PS, P.valve.sonic_conductance_m3_s_pa, P.valve.critical_pressure_ratio, P.gas.temperature_k))
        return -x * (-iso6358_mass_flow(p, P0, P.valve.sonic_conductance_m3_s_pa, P.valve.critical_pressure_ratio,
                                        P.gas.temperature_k) if p > P0 else iso6358_mass_flow(P0, p, P.valve.sonic_conductance_m3_s_pa, P.valve.critical_pressure_ratio, P.gas.temperature_k))

    n = 5000
    sol = solve_ivp(rhs, (0, n * dt), [0.0, 0.0, 3.5e5, 3.5e5], t_eval=np.arange(n + 1) * dt, method="RK45",
                    rtol=1e-9, atol=[1e-10, 1e-8, 1e-3, 1e-3], max_step=dt / 2)
    assert sol.success
    tw = _twin_chirp()
    assert np.ptp(tw[:, 0]) > math.radians(5), "the chirp must move the arm"
    assert math.degrees(np.max(np.abs(tw[:, 0] - sol.y[0]))) < 0.1
    assert np.max(np.abs(tw[:, 1] - sol.y[2])) < 500.0
    assert np.max(np.abs(tw[:, 2] - sol.y[3])) < 500.0


def test_halving_timestep_changes_trajectory_little():
    base = _twin_chirp()
    fine = _twin_chirp(dt_s=P.sim.physics_dt_s / 2)
    assert math.degrees(np.max(np.abs(base[:, 0] - fine[:, 0]))) < 0.05


@settings(max_examples=25, deadline=None)
@given(u1=st.floats(0, 10), u2=st.floats(0, 10), angle=st.floats(-0.4, 0.4),
       p1=st.floats(P0, PS), p2=st.floats(P0, PS))
def test_pressures_stay_between_atmosphere_and_supply(u1, u2, angle, p1, p2):
    """Any valve input and start state, arm held (no compression): p stays in [p0, ps].

    With the arm free, a closed valve and a moving arm compress or expand the
    gas past the ports, as a real muscle does: that is covered by the
    conservation test, not bounded here.  The held arm still creeps by about
    1e-8 m under the muscle and gravity torques, which moves the pressure by
    ~1e-4 Pa; the tolerance of 1 Pa covers that and nothing else.
    """
    tw = Twin(P, overrides={"arm.arm_inertia_kg_m2": 1e7, "arm.viscous_friction_nm_s_rad": 1e7})
    tw.reset(angle_rad=angle, pressures_pa=[p1, p2])
    for _ in range(150):
        tw.step([u1, u2])
        for p in tw.pressures_pa():
            assert P0 - 1.0 <= p <= PS + 1.0


def test_iso_valve_limits():
    c, b = P.valve.sonic_conductance_m3_s_pa, P.valve.critical_pressure_ratio
    assert valve_flow_iso(5.0, 3e5, PS, P0, c, b) == 0.0
    assert valve_flow_iso(10.0, PS, PS, P0, c, b) == 0.0
    assert valve_flow_iso(0.0, P0, PS, P0, c, b) == 0.0
    choked = valve_flow_iso(10.0, P0, PS, P0, c, b)   # ratio < b: sonic
    assert choked == pytest.approx(c * 1.185 * PS * math.sqrt(293.15 / 293.15), rel=1e-12)
    # flow is continuous at the critical ratio and monotone in the opening
    pc = b * PS
    assert valve_flow_iso(10.0, pc * (1 - 1e-9), PS, P0, c, b) == pytest.approx(valve_flow_iso(10.0, pc * (1 + 1e-9), PS, P0, c, b), rel=1e-6)
    qs = [valve_flow_iso(u, 3e5, PS, P0, c, b) for u in np.linspace(0, 10, 21)]
    assert np.all(np.diff(qs) >= 0)


def test_polynomial_valve_fit_is_closed_at_5V_and_is_the_mean_iso_slope():
    """Eq. (5) is linear in u, the ISO valve is piecewise linear (filling and
    exhausting slopes differ); the least-squares line over a symmetric u range
    has the mean of the two slopes: psi(p) = (q_iso(10, p) - q_iso(0, p)) / 10."""
    c, b = P.valve.sonic_conductance_m3_s_pa, P.valve.critical_pressure_ratio
    for p in np.linspace(1.3e5, 6.7e5, 10):
        assert abs(valve_flow_poly(5.0, p, P.valve.phi_coeffs, P.valve.psi_coeffs, supply_pa=PS, exhaust_pa=P0)) < 1e-12
        mean_slope = (valve_flow_iso(10.0, p, PS, P0, c, b) - valve_flow_iso(0.0, p, PS, P0, c, b)) / 10.0
        assert polyval_asc(P.valve.psi_coeffs, p) == pytest.approx(mean_slope, rel=0.05)


def test_pressure_rate_matches_finite_difference_of_ideal_gas():
    """eq. (3) with gamma = 1 is d/dt of p = m r T / V."""
    rt, v, dv, sd, q, p = 287.05 * 293.15, 2e-4, -1.5e-3, 0.05, 1e-3, 3e5
    m = p * v / rt
    h = 1e-7
    v2 = v + dv * sd * h
    p2 = (m + q * h) * rt / v2
    assert pressure_rate(p, q, v, dv, sd, 287.05, 293.15, 1.0) == pytest.approx((p2 - p) / h, rel=1e-5)


def test_polynomial_derivative_matches_finite_difference():
    from pamtwin.physics.poly import polyder_asc
    c = P.muscle.force_coeffs
    for s in (0.34, 0.4, 0.45):
        h = 1e-6
        fd = (polyval_asc(c, s + h) - polyval_asc(c, s - h)) / (2 * h)
        assert polyval_asc(polyder_asc(c), s) == pytest.approx(fd, rel=1e-7)
    assert polyder_asc((3.0,)) == (0.0,)


def test_content_is_the_polytropic_invariant_and_its_rate_is_eq3():
    """theta = p (V/V_ref)^gamma inverts to p; its rate, from eq. (3) written in p, is content_rate."""
    from pamtwin.physics import gas, muscle
    g = P.gas
    gamma, rt = g.gamma, g.gas_constant_j_kg_k * g.temperature_k
    vc = P.muscle.volume_coeffs
    vref = muscle.volume_m3(P.muscle.rest_length_m, vc)
    for p, s, sdot, q in ((3e5, 0.40, 0.1, 2e-3), (5e5, 0.36, -0.3, -1e-3), (1.5e5, 0.44, 0.0, 0.0)):
        v, dv = muscle.volume_m3(s, vc), muscle.volume_slope_m2(s, vc)
        theta = muscle.content_pa(p, v, vref, gamma)
        assert muscle.pressure_pa(theta, v, vref, gamma) == pytest.approx(p, rel=1e-14)
        dp = pressure_rate(p, q, v, dv, sdot, g.gas_constant_j_kg_k, g.temperature_k, gamma)
        # d/dt [p (V/V_ref)^gamma] by the chain rule, written out
        dtheta = (v / vref) ** gamma * (dp + gamma * p * dv * sdot / v)
        assert gas.content_rate(theta, p, v, q, rt, gamma) == pytest.approx(dtheta, rel=1e-9, abs=1e-9)
        assert gas.content_rate_for_pressure_rate(theta, p, dp, v, dv, sdot, gamma) == pytest.approx(dtheta, rel=1e-12,
                                                                                                    abs=1e-9)
    # a rigid volume: eq. (3) with dV/ds = 0
    assert gas.fixed_volume_pressure_rate(1e-3, 2e-4, rt, gamma) == pytest.approx(
        pressure_rate(3e5, 1e-3, 2e-4, 0.0, 0.0, g.gas_constant_j_kg_k, g.temperature_k, gamma), rel=1e-14)
    assert gas.pressure_source_rate(4e5, 3e5, 0.002) == pytest.approx(5e7)


def test_gas_mass_is_the_ideal_gas_mass_when_isothermal():
    from pamtwin.physics import muscle
    rt = 287.05 * 293.15
    # gamma = 1: m = p V / (r T) whatever the reference state
    assert muscle.gas_mass_kg(3e5, 2e-4, 101325.0, rt, 1.0) == pytest.approx(3e5 * 2e-4 / rt, rel=1e-14)
    # polytropic: compressing to V/2 at constant mass raises theta by nothing and p by 2^gamma
    m = muscle.gas_mass_kg(3e5, 2e-4, 101325.0, rt, 1.2)
    assert m == pytest.approx(101325.0 / rt * 2e-4 * (3e5 / 101325.0) ** (1 / 1.2), rel=1e-14)


def test_force_law_and_tension():
    from pamtwin.physics import muscle
    fc = P.muscle.force_coeffs
    s = 0.42
    assert muscle.force_n(4e5, s, P0, fc) == pytest.approx((4e5 - P0) * polyval_asc(fc, s), rel=1e-14)
    assert muscle.tension_n(4e5, s, P0, fc) == muscle.force_n(4e5, s, P0, fc) > 0
    assert muscle.tension_n(P0 - 1e4, s, P0, fc) == 0.0          # below atmosphere: a muscle does not push
    np.testing.assert_array_equal(muscle.tension_n(np.array([P0 - 1e4, 4e5]), s, P0, fc),
                                  [0.0, muscle.force_n(4e5, s, P0, fc)])


def test_spool_opening_and_saturation():
    from pamtwin.physics import valve
    assert [valve.spool_opening(u) for u in (0.0, 2.5, 5.0, 7.5, 10.0, 12.0, -3.0)] == [-1.0, -0.5, 0.0, 0.5, 1.0, 1.0, -1.0]
    assert valve.saturate_voltage(12.0, 0.0, 10.0) == 10.0 and valve.saturate_voltage(-1.0, 0.0, 10.0) == 0.0
    c, b = P.valve.sonic_conductance_m3_s_pa, P.valve.critical_pressure_ratio
    assert valve.sonic_flow_constant(c) == pytest.approx(c * 1.185, rel=1e-15)   # at the reference temperature
    assert valve.laminar_end_factor(b) == pytest.approx(math.sqrt(1 - ((0.999 - b) / (1 - b)) ** 2), rel=1e-15)


def test_lumped_arm_is_the_sum_of_its_parts():
    from pamtwin.physics import mechanics
    lump = mechanics.lumped_arm(0.8, 0.175, 0.0327, 5.3, 0.06, 2.0, 0.35)
    assert lump.mass_kg == pytest.approx(8.1)
    assert lump.com_distance_m == pytest.approx((0.8 * 0.175 + 2.0 * 0.35) / 8.1)
    assert lump.hinge_inertia_kg_m2 == pytest.approx(0.0327 + 0.5 * 5.3 * 0.06 ** 2 + 2.0 * 0.35 ** 2)
    assert mechanics.inertia_about_com(1.0, 2.0, 0.5) == pytest.approx(0.5)
