"""The bench's non-idealities against independent computations: limit cases, identities, an independent ODE.

The parameters are the bench profile's (``models/testbed-bench.yaml``): every
component on.  The independent integration writes the whole model out again
in plain numpy (eq. (3) in the pressure, not the twin's polytropic content;
the spool, sensor, Dahl, tendon and LuGre laws from their stated equations)
and integrates it with LSODA (scipy), the valve commands held over each control period.
"""
import math
import pathlib

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from pamtwin import Twin, load_params
from pamtwin.config import load_yaml
from pamtwin.errors import ParameterError
from pamtwin.params import MODELS_DIR
from pamtwin.physics import elements, friction, muscle, tendon, valve
from pamtwin.physics.poly import polyval_asc

BENCH = MODELS_DIR / "testbed" / "params" / "bench.yaml"
PB = load_params(BENCH)


# ---- laws -----------------------------------------------------------------------
def test_play_operator_band_and_loop_width():
    w = 0.04
    assert elements.play(5.0, 5.3, 0.0) == 5.3            # no play: the output is the input
    y = 5.0
    assert elements.play(y, 5.015, w) == y                # inside the band: holds
    ups, downs = [], []
    for u in np.linspace(4.0, 6.0, 201):
        y = elements.play(y, u, w)
        ups.append(y - u)
    for u in np.linspace(6.0, 4.0, 201):
        y = elements.play(y, u, w)
        downs.append(y - u)
    # sweeping, the output trails the input by half the width, on opposite sides: a loop w wide
    assert np.allclose(ups[50:], -w / 2) and np.allclose(downs[50:], w / 2)


@pytest.mark.parametrize("rate,h", [(10.0, 5e-4), (4000.0, 5e-4), (1e6, 5e-4)])
def test_relaxation_rate_steps_onto_the_exact_solution(rate, h):
    x, target = 1.0, -0.5
    for _ in range(7):
        x += h * elements.relaxation_rate(x, target, rate, h)
    exact = target + (1.0 - target) * math.exp(-rate * 7 * h)
    assert x == pytest.approx(exact, rel=1e-12, abs=1e-15)
    # and it is the ODE's own right-hand side for a vanishing step
    assert elements.relaxation_rate(0.3, 0.7, rate, 1e-14) == pytest.approx(rate * 0.4, rel=1e-6)


def test_dahl_is_rate_independent_and_saturates_at_its_limit():
    k, fc = 2e5, 13.0

    def loop(omega):
        sol = solve_ivp(lambda t, f: [friction.dahl_rate(f[0], 0.01 * omega * math.cos(omega * t), k, fc)],
                        (0, 4 * math.pi / omega), [0.0], dense_output=True, rtol=1e-10, atol=1e-10, max_step=0.01 / omega)
        th = np.linspace(2 * math.pi, 4 * math.pi, 400)      # the second cycle, against the phase
        return sol.sol(th / omega)[0]
    slow, fast = loop(1.0), loop(30.0)
    assert np.max(np.abs(slow - fast)) < 1e-4 * fc           # a function of the path, not the speed
    assert slow.max() == pytest.approx(fc, rel=1e-3) and slow.min() == pytest.approx(-fc, rel=1e-3)
    # its exact-step form is the same law
    target, a = friction.dahl_target(0.02, k, fc)
    assert a * (target - 3.0) == pytest.approx(friction.dahl_rate(3.0, 0.02, k, fc), rel=1e-12)


def test_lugre_sticks_below_breakaway_and_slides_above():
    a = PB.arm
    tc, ts, vs, s0, s1, s2 = (a.coulomb_friction_nm, a.stiction_nm, a.stribeck_velocity_rad_s,
                              a.bristle_stiffness_nm_rad, a.bristle_damping_nm_s_rad, a.viscous_friction_nm_s_rad)
    inertia = 2.2e-3

    def run(torque):
        # the torque ramps up over 0.5 s (a step would ring the bristles past breakaway), then holds
        def rhs(t, x):
            th, w, z = x
            g = friction.lugre_g(w, tc, ts, vs)
            zd = friction.lugre_z_rate(z, w, s0, g)
            return [w, (torque * min(1.0, 2 * t) + friction.lugre_torque_nm(z, zd, w, s0, s1, s2)) / inertia, zd]
        return solve_ivp(rhs, (0, 1.0), [0, 0, 0], method="Radau", rtol=1e-8, atol=1e-12).y[:, -1]
    assert tc < 0.9 * ts, "the held torque must lie between the running and the breakaway torque"
    th, w, _ = run(0.9 * ts)
    # stuck above the running torque: the bristles hold it, at LuGre's quasi-static pre-sliding
    # displacement d(theta) = dz / (1 - sigma0 z / tau_s), i.e. theta = -(tau_s/sigma0) ln(1 - F/tau_s)
    assert abs(w) < 1e-4
    assert th == pytest.approx(-ts / s0 * math.log(1 - 0.9), rel=0.2)
    th, w, _ = run(1.2 * ts)
    assert w > 0.1                                              # broken away: it slides
    # sliding steadily the torque is g(v) + sigma2 v
    assert friction.lugre_g(10.0, tc, ts, vs) == pytest.approx(tc)
    assert friction.lugre_g(0.0, tc, ts, vs) == pytest.approx(ts)


def test_leaky_valve_is_the_iso_valve_without_leak_and_balances_at_the_centre():
    v, g = PB.valve, PB.gas
    rng = np.random.default_rng(3)
    for u, p in zip(rng.uniform(-1, 11, 300), rng.uniform(0.9 * g.atmospheric_pa, 1.1 * v.supply_pa, 300)):
        assert valve.valve_flow_leaky(u, p, v.supply_pa, g.atmospheric_pa, v.sonic_conductance_m3_s_pa,
                                      v.critical_pressure_ratio, 0.0, g.temperature_k) == pytest.approx(
            valve.valve_flow_iso(min(10.0, max(0.0, u)), p, v.supply_pa, g.atmospheric_pa, v.sonic_conductance_m3_s_pa,
                                 v.critical_pressure_ratio, g.temperature_k), rel=1e-12, abs=1e-18)
    q = lambda p: valve.valve_flow_leaky(5.0, p, v.supply_pa, g.atmospheric_pa, v.sonic_conductance_m3_s_pa,  # noqa
                                         v.critical_pressure_ratio, v.leak_conductance_m3_s_pa, g.temperature_k)
    assert q(g.atmospheric_pa * 1.01) > 0 > q(v.supply_pa * 0.99)
    p_star = brentq(q, g.atmospheric_pa * 1.01, v.supply_pa * 0.99, xtol=1e-6)
    # a closed, leaky valve on a blocked muscle drifts to where its two leaks balance
    tw = Twin(BENCH, overrides={"tendon.stiffness_n_m": 0.0, "tendon.damping_n_s_m": 0.0})
    tw.reset(pressures_pa=[2e5, 6e5])
    for _ in range(4000):
        tw.step([5.0, 5.0])
    assert tw.pressures_pa()[0] < p_star and tw.pressures_pa()[1] > p_star      # both drift toward it
    for _ in range(60000):
        tw.step([5.0, 5.0])
    np.testing.assert_allclose(tw.pressures_pa(), [p_star, p_star], rtol=2e-3)


def test_tendon_force_balance_and_slack():
    k, c, cv = 3e5, 20.0, 100.0
    for e, ld, fm in ((1e-3, 0.05, 200.0), (2e-4, -0.1, 80.0), (1e-3, 0.0, 50.0)):
        sd = tendon.muscle_length_rate(e, ld, fm, k, c, cv)
        assert tendon.cable_tension_n(e, ld, sd, k, c) == pytest.approx(fm + cv * sd, rel=1e-12)
    # slack cable: the muscle contracts freely against its own damping
    assert tendon.muscle_length_rate(-1e-3, 0.0, 50.0, k, c, cv) == pytest.approx(-0.5)
    assert tendon.cable_tension_n(-1e-3, 0.0, -0.5, k, c) == 0.0


def test_bench_geometry_and_ranges():
    a = PB.arm
    lo, hi = load_yaml(BENCH, ParameterError)["arm"]["pulley_mass_kg"]["range"]
    assert lo == pytest.approx(math.pi * 0.06 ** 2 * 0.04 * 2700, rel=1e-4)   # Al disc R 60 x 40 mm
    assert hi == pytest.approx(math.pi * 0.06 ** 2 * 0.06 * 7850, rel=1e-3)   # steel disc R 60 x 60 mm
    assert lo <= a.pulley_mass_kg <= hi
    assert a.arm_mass_kg == pytest.approx(0.35 * 0.04 * 0.02 * 2700, rel=1e-9)             # Al bar 350 x 40 x 20
    assert a.arm_inertia_kg_m2 == pytest.approx(a.arm_mass_kg * a.arm_length_m ** 2 / 3, rel=1e-4)
    with pytest.raises(ParameterError, match="outside its plausible range"):
        load_params(BENCH, {"valve.hysteresis_v": 0.1})


def test_elastic_attachment_carries_the_muscle_force_at_rest():
    tw = Twin(BENCH)
    tw.reset(pressures_pa=[4e5, 4e5])
    ph = tw.physics
    p0 = PB.gas.atmospheric_pa
    for k in range(2):
        path = float(tw.data.actuator_length[ph.ids[k]] - ph.offset[k])
        s = tw.lengths_m()[k]
        f = muscle.map_force_n(4e5, s, p0, PB.muscle.map_pressure_coeffs, PB.muscle.map_offset_coeffs)
        assert PB.tendon.stiffness_n_m * (path - s) == pytest.approx(f, rel=1e-9)
        assert tw.forces_n()[k] == pytest.approx(f, rel=1e-9)


def test_sensor_reads_its_lag_and_offset():
    tw = Twin(BENCH, overrides={"muscles.muscle_1.pressure_offset_pa": 1500.0})
    tw.reset(pressures_pa=[3e5, 3e5])
    assert tw.sensor_pressures_pa() == pytest.approx([3e5 + 1500.0, 3e5])
    tw.step([10.0, 5.0])
    # filling fast: the lagging sensor reads below the true pressure
    assert tw.sensor_pressures_pa()[0] - 1500.0 < tw.pressures_pa()[0]


# ---- the whole twin against an independent integration ----------------------------
def _independent(p, u_rows, x0, dt_ctrl):
    """LSODA of the bench model, every law written out here from its equation (see the module docstring)."""
    g_, mu, v, a, td = p.gas, p.muscle, p.valve, p.arm, p.tendon
    p0, ps, gam, rt = g_.atmospheric_pa, v.supply_pa, g_.gamma, g_.gas_constant_j_kg_k * g_.temperature_k
    R, L0 = a.pulley_radius_m, a.length_at_zero_m
    J = a.arm_inertia_kg_m2 + 0.5 * a.pulley_mass_kg * R * R + 1e-6 * a.payload_distance_m ** 2
    mgd = a.gravity_m_s2 * (a.arm_mass_kg * a.arm_com_m + 1e-6 * a.payload_distance_m)
    wn, ze = 2 * math.pi * v.spool_bandwidth_hz, v.spool_damping_ratio
    kflow = v.sonic_conductance_m3_s_pa * 1.185 * math.sqrt(293.15 / g_.temperature_k)
    kleak = v.leak_conductance_m3_s_pa * 1.185 * math.sqrt(293.15 / g_.temperature_k)
    b, tau = v.critical_pressure_ratio, p.sensors.pressure_time_constant_s
    atol = np.array([1e-8, 1e-6, 1e-9] + [1.0, 1e-6, 1e-4, 1.0, 1e-5, 1e-10] * 2)
    V = lambda s: np.polyval(mu.volume_coeffs[::-1], s)            # noqa: E731
    dV = lambda s: np.polyval(np.polyder(mu.volume_coeffs[::-1]), s)  # noqa: E731
    G = lambda s: np.polyval(mu.map_pressure_coeffs[::-1], s)       # noqa: E731  the map law's G and H
    H = lambda s: np.polyval(mu.map_offset_coeffs[::-1], s)         # noqa: E731

    def iso(pu, pd, k):             # ISO 6358 with the laminar end at r = 0.999
        r = pd / pu
        if r <= b:
            return k * pu
        if r >= 0.999:
            return k * pu * math.sqrt(1 - ((0.999 - b) / (1 - b)) ** 2) * (1 - r) / 0.001
        return k * pu * math.sqrt(1 - ((r - b) / (1 - b)) ** 2)

    def flow(uv, pm):              # the opening read off the datasheet's flow curve (ref. V4)
        xo = float(np.interp(min(10.0, max(0.0, uv)), v.opening_curve_v, v.opening_curve))
        q = 0.0
        for port, k in ((ps, max(xo, 0) * kflow + kleak), (p0, max(-xo, 0) * kflow + kleak)):
            if k > 0 and pm != port:
                q += iso(port, pm, k) if pm < port else -iso(pm, port, k)
        return q

    def rhs(x, u):
        al, w, z = x[0], x[1], x[2]
        dx = np.zeros_like(x)
        dx[0] = w
        torque = 0.0
        for i, sgn in ((0, -1.0), (1, 1.0)):
            pm, xs, vs, y, fh, s = x[3 + 6 * i:9 + 6 * i]
            L, Ld = L0 + sgn * R * al, sgn * R * w
            f6 = max(0.0, (pm - p0) * G(s) + H(s))
            fm = f6 + fh
            sd = (td.stiffness_n_m * (L - s) + td.damping_n_s_m * Ld - fm) / (mu.damping_n_s_m + td.damping_n_s_m)
            tension = td.stiffness_n_m * (L - s) + td.damping_n_s_m * (Ld - sd)
            assert tension > 0, "the test's scenarios keep the cables taut"
            fc = mu.friction_n + mu.friction_n_per_pa * max(0.0, pm - p0)
            dx[3 + 6 * i:9 + 6 * i] = [
                gam / V(s) * (rt * flow(xs if wn else u[i], pm) - pm * dV(s) * sd),  # eq. (3)
                vs, wn * wn * (u[i] - xs) - 2 * ze * wn * vs,                        # spool
                (pm - y) / tau,                                                      # sensor
                mu.friction_stiffness_n_m * sd * (1 - fh / fc * np.sign(sd)) if fc else 0.0,   # Dahl
                sd]                                                                  # muscle length
            torque -= sgn * R * tension
        gl = a.coulomb_friction_nm + (a.stiction_nm - a.coulomb_friction_nm) * math.exp(-(w / a.stribeck_velocity_rad_s) ** 2)
        zd = w - a.bristle_stiffness_nm_rad * abs(w) * z / gl
        dx[2] = zd
        tf = -(a.bristle_stiffness_nm_rad * z + a.bristle_damping_nm_s_rad * zd + a.viscous_friction_nm_s_rad * w)
        dx[1] = (torque + tf - mgd * math.cos(al)) / J
        return dx
    # LSODA over the run, the valve command held over each control period: it switches to its stiff
    # method where the friction states relax fast (classical RK4 needed a 25 us step to converge)
    n = len(u_rows)
    u_of = lambda t: u_rows[min(n - 1, int(t / dt_ctrl + 1e-9))]   # noqa: E731  zero-order hold
    sol = solve_ivp(lambda t, y: rhs(y, u_of(t)), (0.0, n * dt_ctrl), np.array(x0, float), method="LSODA",
                    t_eval=np.arange(n + 1) * dt_ctrl, rtol=1e-8, atol=atol, max_step=dt_ctrl)
    assert sol.success, sol.message
    return sol.y.T


@pytest.mark.parametrize("scenario", ["open-loop-steps", "open-loop-chirp"])
def test_twin_with_every_component_matches_an_independent_integration(scenario):
    from pamtwin.run.drivers import OpenLoopDriver
    from pamtwin.run.scenario import load_scenario
    seconds = 2.5
    sc = load_scenario(scenario, [f"params_file={BENCH}"], duration_s=seconds)
    tw = Twin(BENCH)
    p_init = [PB.gas.atmospheric_pa + x * 1e5 for x in sc.initial.pressures_bar_gauge]
    tw.reset(angle_rad=math.radians(sc.initial.angle_deg), pressures_pa=p_init)
    drv = OpenLoopDriver(sc, tw)
    dt = PB.sim.control_dt_s
    n = int(round(seconds / dt))
    twin_rows, u_played = [[tw.angle_rad, *tw.pressures_pa()]], []
    y = [5.0, 5.0]
    for k in range(n):
        u = drv(k * dt, tw).u_v
        y = [elements.play(yi, min(10.0, max(0.0, ui)), PB.valve.hysteresis_v) for yi, ui in zip(y, u)]
        u_played.append(y)
        tw.step(u)
        twin_rows.append([tw.angle_rad, *tw.pressures_pa()])
    twin_rows = np.array(twin_rows)
    # initial state: the twin's own equilibrium of the attachments (checked in the test above)
    x0 = [tw_init := math.radians(sc.initial.angle_deg), 0.0, 0.0]
    tw0 = Twin(BENCH)
    tw0.reset(angle_rad=tw_init, pressures_pa=p_init)
    for i in range(2):
        x0 += [p_init[i], 5.0, 0.0, p_init[i], 0.0, tw0.lengths_m()[i]]
    ref = _independent(PB, u_played, x0, dt)
    assert np.ptp(ref[:, 0]) > math.radians(2), "the arm must move for this test to mean anything"
    assert math.degrees(np.max(np.abs(twin_rows[:, 0] - ref[:, 0]))) < 0.1
    assert np.max(np.abs(twin_rows[:, 1] - ref[:, 3])) < 1000.0
    assert np.max(np.abs(twin_rows[:, 2] - ref[:, 9])) < 1000.0


def test_bench_kernels_are_the_laws():
    """The twin's bench kernels against the laws of pamtwin.physics at random states."""
    tw = Twin(BENCH)
    ph = tw.physics
    v, g, mu, td = PB.valve, PB.gas, PB.muscle, PB.tendon
    rng = np.random.default_rng(11)
    for u, p in zip(rng.uniform(-1, 11, 500), rng.uniform(0.8 * g.atmospheric_pa, 1.2 * v.supply_pa, 500)):
        assert ph.flow_bench(u, p) == pytest.approx(valve.valve_flow_leaky(
            u, p, v.supply_pa, g.atmospheric_pa, v.sonic_conductance_m3_s_pa, v.critical_pressure_ratio,
            v.leak_conductance_m3_s_pa, g.temperature_k, opening_curve=(v.opening_curve_v, v.opening_curve)),
            rel=1e-12, abs=1e-18)
    lay = ph.layout[0]
    for _ in range(300):
        act = [0.0] * (lay.size + 1)
        s = rng.uniform(0.34, 0.44)
        path = s + rng.uniform(-1e-3, 3e-3)
        p = rng.uniform(1.2e5, 7e5)
        act[0] = ph.content(p, s, 0)
        act[lay.braid] = rng.uniform(-20, 20)
        act[lay.length] = s
        rate = rng.uniform(-0.3, 0.3)
        pk, sk, sdot, t, fm = ph.muscle_state(act, path, rate, 0)
        f6 = max(0.0, muscle.map_force_n(p, s, g.atmospheric_pa, mu.map_pressure_coeffs, mu.map_offset_coeffs))
        sd = tendon.muscle_length_rate(path - s, rate, f6 + act[lay.braid], td.stiffness_n_m, td.damping_n_s_m,
                                       mu.damping_n_s_m)
        assert pk == pytest.approx(p, rel=1e-12) and sk == s
        assert fm == pytest.approx(f6 + act[lay.braid], rel=1e-12, abs=1e-9)
        assert sdot == pytest.approx(sd, rel=1e-12, abs=1e-15)
        assert t == pytest.approx(tendon.cable_tension_n(path - s, rate, sd, td.stiffness_n_m, td.damping_n_s_m),
                                  rel=1e-12, abs=1e-9)


def test_bench_callback_rates_are_the_laws_at_random_states():
    """The inlined kernel (control_bench) against the law functions, state by state."""
    import mujoco

    from pamtwin.twin import callbacks
    tw = Twin(BENCH)
    ph, d, m = tw.physics, tw.data, tw.model
    rng = np.random.default_rng(5)
    v, mu, a = PB.valve, PB.muscle, PB.arm
    for _ in range(40):
        tw.reset(angle_rad=rng.uniform(-0.5, 0.5), velocity_rad_s=rng.uniform(-3, 3),
                 pressures_pa=list(rng.uniform(1.5e5, 6.5e5, 2)))
        for k in range(2):
            lay, adr = ph.layout[k], ph.actadr[k]
            d.act[adr + lay.spool] = rng.uniform(0, 10)
            d.act[adr + lay.spool + 1] = rng.uniform(-500, 500)
            d.act[adr + lay.braid] = rng.uniform(-5, 5)
            d.act[adr + lay.sensor] = rng.uniform(1.5e5, 6.5e5)
            d.act[adr + lay.length] = d.act[adr + lay.length] + rng.uniform(-2e-4, 2e-4)
        d.act[ph.jf_adr] = rng.uniform(-1e-4, 1e-4)
        d.ctrl[:2] = rng.uniform(0, 10, 2)
        with callbacks.LOCK:
            mujoco.mj_forward(m, d)
        act = d.act.tolist()
        for k, i in enumerate(ph.ids):
            lay, adr = ph.layout[k], ph.actadr[k]
            p, s, sdot, t, _ = ph.muscle_state(act, d.actuator_length[i] - ph.offset[k], d.actuator_velocity[i], k)
            rate = d.act_dot[adr:adr + lay.size]
            x, xd = act[adr + lay.spool], act[adr + lay.spool + 1]
            assert tuple(rate[lay.spool:lay.spool + 2]) == pytest.approx(
                elements.second_order_rates(x, xd, d.ctrl[i], 2 * math.pi * v.spool_bandwidth_hz, v.spool_damping_ratio),
                rel=1e-12)
            q = valve.valve_flow_leaky(x, p, v.supply_pa, PB.gas.atmospheric_pa, v.sonic_conductance_m3_s_pa,
                                       v.critical_pressure_ratio, v.leak_conductance_m3_s_pa, PB.gas.temperature_k,
                                       opening_curve=(v.opening_curve_v, v.opening_curve))
            vol = polyval_asc(mu.volume_coeffs, s)
            assert rate[0] == pytest.approx(PB.gas.gamma * PB.gas.gas_constant_j_kg_k * PB.gas.temperature_k * q
                                            * act[adr] / (p * vol), rel=1e-9, abs=1e-9)
            assert rate[lay.sensor] == pytest.approx(elements.first_order_rate(act[adr + lay.sensor], p,
                                                                               PB.sensors.pressure_time_constant_s))
            target, r = friction.dahl_target(sdot, mu.friction_stiffness_n_m, friction.braid_friction_limit_n(
                p, PB.gas.atmospheric_pa, mu.friction_n, mu.friction_n_per_pa))
            assert rate[lay.braid] == pytest.approx(elements.relaxation_rate(act[adr + lay.braid], target, r,
                                                                             PB.sim.physics_dt_s), rel=1e-12, abs=1e-12)
            f6 = max(0.0, muscle.map_force_n(p, s, PB.gas.atmospheric_pa, mu.map_pressure_coeffs, mu.map_offset_coeffs))
            km = muscle.map_stiffness_n_m(p, s, PB.gas.atmospheric_pa, mu.map_pressure_coeffs,
                                          mu.map_offset_coeffs) if f6 > 0 else 0.0
            assert rate[lay.length] == pytest.approx(tendon.muscle_length_step_rate(
                d.actuator_length[i] - ph.offset[k] - s, d.actuator_velocity[i], f6 + act[adr + lay.braid], km,
                PB.tendon.stiffness_n_m, PB.tendon.damping_n_s_m, mu.damping_n_s_m, PB.sim.physics_dt_s),
                rel=1e-12, abs=1e-15)
            assert -d.actuator_force[i] == pytest.approx(t, rel=1e-12)
        jv = float(d.qvel[0])
        g = friction.lugre_g(jv, a.coulomb_friction_nm, a.stiction_nm, a.stribeck_velocity_rad_s)
        target, r = friction.lugre_target(jv, a.bristle_stiffness_nm_rad, g)
        zd = elements.relaxation_rate(act[ph.jf_adr], target, r, PB.sim.physics_dt_s)
        assert d.act_dot[ph.jf_adr] == pytest.approx(zd, rel=1e-12, abs=1e-15)
        assert d.actuator_force[ph.jf_id] == pytest.approx(friction.lugre_torque_nm(
            act[ph.jf_adr], zd, jv, a.bristle_stiffness_nm_rad, a.bristle_damping_nm_s_rad,
            a.viscous_friction_nm_s_rad), rel=1e-12, abs=1e-15)


def test_braid_damping_alone_reaches_the_kernel():
    """The ideal profile with only braid damping on: the tension carries c_v sdot (it was dropped)."""
    ideal = str(MODELS_DIR / "testbed" / "params" / "ideal.yaml")
    for c in (400.0, 2000.0):
        tw = Twin(ideal, overrides={"muscle.damping_n_s_m": c})
        tw.reset(angle_rad=0.1, velocity_rad_s=2.0, pressures_pa=[4.5e5, 3.5e5])
        f = tw.forces_n()
        p, s = tw.pressures_pa(), tw.lengths_m()
        sdot = [float(tw.data.actuator_velocity[i]) for i in tw.physics.ids]
        for k in range(2):
            law = muscle.tension_n(p[k], s[k], tw.params.gas.atmospheric_pa, tw.params.muscle.force_coeffs) + c * sdot[k]
            assert f[k] == pytest.approx(law, rel=1e-9)
            assert abs(c * sdot[k]) > 10.0        # the term is there to be seen


def test_elastic_attachment_is_stable_at_low_damping():
    """A stiff cable with little damping (lambda h > 2 for Euler at 0.5 ms): the length's exact step keeps
    the cable tension on the solution that RK4 at 0.02 ms gives, where a plain Euler step chatters."""
    over = {"muscle.damping_n_s_m": 10.0, "tendon.damping_n_s_m": 0.0, "tendon.stiffness_n_m": 3.0e5}
    lam_h = (3.0e5 / 10.0) * PB.sim.physics_dt_s
    assert lam_h > 2.0                       # the mode an explicit step cannot follow

    def run(extra):
        tw = Twin(BENCH, overrides={**over, **extra})
        tw.reset(angle_rad=0.0, pressures_pa=[4.0e5, 4.0e5])
        out = []
        for k in range(300):
            tw.step([5.6, 4.4] if k < 150 else [4.4, 5.6])
            out.append(tw.forces_n())
        return np.array(out)
    euler = run({})                          # a plain Euler step of the length diverges here
    fine = run({"sim.integrator": "rk4", "sim.physics_dt_s": 2e-5})
    assert np.all(euler > 0.9 * fine.min())  # no slack chatter: the cable never drops towards 0
    # stable, not exact: at the bottom of the damping range Euler at 0.5 ms errs by about 35 N here against
    # a 90 N swing (1 N at the calibrated 625 N s/m; docs/experiments.md), a fraction, never a divergence
    assert np.max(np.abs(euler - fine)) < 0.5 * np.ptp(fine)


def test_valve_opening_follows_the_datasheet_curve():
    """The MPYE's soft centre (Festo V4 curve): the bench valve's flow near 5 V against its full flow,
    with the flow ratio taken at 6 -> 5 bar as the catalogue measures it."""
    v, g = PB.valve, PB.gas
    tw = Twin(BENCH)
    ph = tw.physics
    up = g.atmospheric_pa + 6e5
    full_fill = ph.flow_bench(10.0, up - 1e5) - ph.flow_bench(5.0, up - 1e5)
    for u_v, pct in ((5.21, 0.2), (5.43, 0.6), (5.58, 2.2), (7.0, 42.0)):
        q = ph.flow_bench(u_v, up - 1e5) - ph.flow_bench(5.0, up - 1e5)     # less the centre leakage
        assert 100 * q / full_fill == pytest.approx(pct, rel=0.02), u_v
    # limits and the centre: closed at 5 V, saturated outside 0..10 V, never falling
    assert valve.curve_opening(5.0, v.opening_curve_v, v.opening_curve) == 0.0
    assert valve.curve_opening(-3.0, v.opening_curve_v, v.opening_curve) == -1.0
    assert valve.curve_opening(12.0, v.opening_curve_v, v.opening_curve) == 1.0
    xs = [valve.curve_opening(u, v.opening_curve_v, v.opening_curve) for u in np.linspace(0, 10, 1001)]
    assert all(b >= a for a, b in zip(xs, xs[1:]))
    # a linear opening would give 4.2 % at 5.21 V: the soft centre is several times less
    assert valve.spool_opening(5.21) / valve.curve_opening(5.21, v.opening_curve_v, v.opening_curve) > 10


@pytest.mark.parametrize("over, match", [
    ({"valve.opening_curve": [-1.0, 0.0, 1.0]}, "3 values for 16 set-points"),
    ({"valve.opening_curve_v": [0.0, 6.0, 10.0], "valve.opening_curve": [-1.0, 0.0, 1.0]}, "opens -0.166667 at"),
    ({"valve.opening_curve_v": [0.0, 5.0, 9.0], "valve.opening_curve": [-1.0, 0.0, 1.0]}, "must run from 0 to"),
    ({"valve.opening_curve_v": [0.0, 5.0, 10.0], "valve.opening_curve": [-1.0, 0.2, 0.1]}, "must rise from -1 to 1"),
])
def test_opening_curve_is_checked(over, match):
    with pytest.raises(ParameterError, match=match):
        load_params(BENCH, over)


def test_shifted_law_is_the_law_moved_and_scaled():
    """shifted_coeffs(c, d, g)(s) = g c(s - d), checked at random points against numpy's own polynomial."""
    rng = np.random.default_rng(8)
    c = tuple(rng.normal(size=4))
    for d, gain in ((0.002, 1.03), (-0.0015, 0.96), (0.0, 1.0)):
        sc = muscle.shifted_coeffs(c, d, gain)
        for s in rng.uniform(0.3, 0.5, 20):
            assert polyval_asc(sc, s) == pytest.approx(gain * np.polynomial.polynomial.polyval(s - d, c), rel=1e-10)


def test_each_muscles_tolerances_reach_the_kernel():
    """A muscle 3 % stronger and one whose law sits 1 mm longer: each tension is its own law's."""
    over = {"muscles.muscle_1.force_gain": 1.03, "muscles.muscle_2.force_length_offset_m": 0.001,
            "tendon.stiffness_n_m": 0.0, "tendon.damping_n_s_m": 0.0, "muscle.damping_n_s_m": 0.0,
            "muscle.friction_n": 0.0, "muscle.friction_n_per_pa": 0.0}
    tw = Twin(BENCH, overrides=over)
    tw.reset(angle_rad=0.05, pressures_pa=[5e5, 4.5e5])
    p, s, f = tw.readout()
    mu, p0 = PB.muscle, PB.gas.atmospheric_pa
    law = lambda k, pk, sk: muscle.map_force_n(pk, sk, p0, mu.map_pressure_coeffs, mu.map_offset_coeffs)  # noqa
    assert f[0] == pytest.approx(1.03 * law(0, p[0], s[0]), rel=1e-12)
    assert f[1] == pytest.approx(law(1, p[1], s[1] - 0.001), rel=1e-12)
    with pytest.raises(ParameterError, match="only with muscle.force_law = map"):
        load_params(MODELS_DIR / "testbed" / "params" / "ideal.yaml", {"muscles.muscle_1.force_gain": 1.02})
    with pytest.raises(ParameterError, match="outside its plausible range"):
        load_params(BENCH, {"muscles.muscle_1.force_gain": 1.2})


DMSP = MODELS_DIR.parent.parent / "shared" / "data" / "martens2017-festo-dmsp-forcemap"
if not DMSP.is_dir():
    DMSP = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "martens2017-festo-dmsp-forcemap"


@pytest.mark.skipif(not DMSP.is_dir(), reason="the public DMSP-20 force map (../shared/data) is not on this machine")
def test_bench_force_law_is_the_fit_to_the_measured_map():
    """The bench profile's map law is a fresh censored fit of the DMSP-20 map (tools/force_map_fit.py), and it meets
    the map: 12.6 N RMS on the measured forces, at most 2 of the 66 zeros predicted above 10 N.

    "The fit" is judged by the forces it predicts: the censored residual (a zero measured force penalises only a
    positive prediction) makes the optimum flat along some directions, so the coefficients a fresh fit lands on
    move with the numpy/scipy release (by 2e-8 relative from one release to another) while its forces over the
    map move by 1e-5 N of up to 1650 N.  The shipped law must give the fresh fit's forces to 1e-3 N (a hundredth
    of the map's resolution: its forces are given to 0.1 N) and its coefficients to 1e-6 relative."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("force_map_fit", pathlib.Path(__file__).resolve().parents[1]
                                                  / "tools" / "force_map_fit.py")
    fmf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fmf)
    kappa, p, F = fmf.load(DMSP)
    g, h = fmf.in_length(fmf.fit(kappa, p, F))
    np.testing.assert_allclose(g, PB.muscle.map_pressure_coeffs, rtol=1e-6)
    np.testing.assert_allclose(h, PB.muscle.map_offset_coeffs, rtol=1e-6)
    s = PB.muscle.rest_length_m * (1.0 - kappa)
    fresh = muscle.map_force_n(p + PB.gas.atmospheric_pa, s, PB.gas.atmospheric_pa, g, h)
    model = muscle.map_force_n(p + PB.gas.atmospheric_pa, s, PB.gas.atmospheric_pa, PB.muscle.map_pressure_coeffs,
                               PB.muscle.map_offset_coeffs)
    assert np.abs(model - fresh).max() < 1e-3
    nz = F > 0
    assert np.sqrt(np.mean((model[nz] - F[nz]) ** 2)) < 13.0
    assert np.sum(model[~nz] > 10.0) <= 2
    # eq. (6), the controller's law, is the coarser fit of the same map (its source: rms 85 N)
    eq6 = muscle.force_n(p + PB.gas.atmospheric_pa, s, PB.gas.atmospheric_pa, PB.muscle.force_coeffs)
    assert np.sqrt(np.mean((eq6[nz] - F[nz]) ** 2)) > 3 * np.sqrt(np.mean((model[nz] - F[nz]) ** 2))
