"""The twin's fast scalar kernels (pamtwin.twin.kernels) against the laws of pamtwin.physics.

Every kernel is evaluated at a few hundred random states, for both valve
models, both line models and the prescribed-pressure mode, and must agree
with the law functions to 1e-12 relative.  A kernel's arithmetic may differ
from its law's only in rounding.
"""
import math
import threading

import mujoco
import numpy as np
import pytest

from pamtwin import Twin, load_params
from pamtwin.params import PROFILES
from pamtwin.physics import gas, line, mechanics, muscle, valve
from pamtwin.run.closed_loop import nominal_plant
from pamtwin.twin.kernels import PRESSURE_SOURCE_TAU_S, ForeignDataError

# the laws of the ideal twin (the bench's: test_bench_physics.py), in the Python kernel, the reference
# (the native kernel is pinned to it by test_native_kernel.py)
P = load_params(PROFILES["ideal"], {"sim.kernel": "python"})
N = 300
REL = 1e-12
TINY = 1e-300      # only so that exact zeros of either sign compare equal

CONFIGS = {
    "iso-no-tube": {"valve.model": "iso6358"},
    "poly-no-tube": {"valve.model": "polynomial"},
    "iso-lumped": {"valve.model": "iso6358", "line.model": "lumped", "line.tube_length_m": 10.0},
    "poly-lumped": {"valve.model": "polynomial", "line.model": "lumped", "line.tube_length_m": 10.0},
    "iso-two-node": {"valve.model": "iso6358", "line.model": "two-node", "line.tube_length_m": 10.0},
    "poly-two-node": {"valve.model": "polynomial", "line.model": "two-node", "line.tube_length_m": 10.0},
    # the testbed's volume law has b0 = b2 = 0; this one exercises every coefficient
    "full-volume-law": {"valve.model": "polynomial", "muscle.volume_coeffs": [2.0e-5, 1.9e-3, 1.5e-4, -8.0e-3]},
}


def close(a, b):
    return math.isclose(a, b, rel_tol=REL, abs_tol=TINY)


def _twin(name):
    return Twin(P, overrides=CONFIGS[name])


def _valve_law(p):
    """The valve law of parameter set ``p`` as a function of (u, p_muscle), u saturated to the valve's range."""
    v, g = p.valve, p.gas

    def flow(u, pm):
        u = valve.saturate_voltage(u, 0.0, v.max_voltage_v)
        if v.model == "polynomial":
            return valve.valve_flow_poly(u, pm, v.phi_coeffs, v.psi_coeffs, 0.0, v.max_voltage_v,
                                         supply_pa=v.supply_pa, exhaust_pa=g.atmospheric_pa)
        return valve.valve_flow_iso(u, pm, v.supply_pa, g.atmospheric_pa, v.sonic_conductance_m3_s_pa,
                                    v.critical_pressure_ratio, g.temperature_k, v.closed_voltage_v,
                                    v.max_voltage_v - v.closed_voltage_v)
    return flow


def _volumes(p):
    """(volume joined to the muscle, valve-end node volume, two-node?) from the line laws."""
    ln = p.line
    vt = line.tube_volume_m3(ln.tube_length_m, ln.tube_inner_diameter_m)
    two = ln.model == "two-node" and ln.tube_length_m > 0
    joined, node = line.two_node_volumes(vt) if two else (vt, 0.0)
    return joined, node, two


def _voltages(rng, n):
    u = rng.uniform(0.0, 10.0, n)
    pick = rng.random(n)
    u[pick < 0.1] = 5.0          # exactly closed
    u[(pick >= 0.1) & (pick < 0.15)] = 0.0
    u[(pick >= 0.15) & (pick < 0.2)] = 10.0
    return u


@pytest.mark.parametrize("name", list(CONFIGS))
def test_kernel_constants_are_the_laws(name):
    tw = _twin(name)
    ph, p = tw.physics, tw.params
    ln = p.line
    joined, node, two = _volumes(p)
    rt = p.gas.gas_constant_j_kg_k * p.gas.temperature_k
    for k in range(tw.n_muscles):
        assert ph.two_node[k] == two
        assert close(ph.vtube[k], joined) and close(ph.vnode[k], node)
        assert close(ph.vref[k], muscle.volume_m3(p.muscle.rest_length_m, p.muscle.volume_coeffs, joined))
        assert close(ph.k_lam[k], line.laminar_flow_coefficient(ln.tube_length_m, ln.tube_inner_diameter_m,
                                                                 ln.air_viscosity_pa_s, rt))
        assert close(ph.k_turb[k], line.turbulent_flow_coefficient(ln.tube_length_m, ln.tube_inner_diameter_m,
                                                                   ln.air_viscosity_pa_s, rt))
        delay = 0.0 if two else line.transport_delay_s(ln.tube_length_m, ln.sound_speed_m_s)
        assert close(tw.delays_s[k], delay)
    assert close(ph.rt, rt)


@pytest.mark.parametrize("name", ["iso-no-tube", "poly-no-tube", "full-volume-law"])
def test_scalar_kernels_match_the_laws(name):
    tw = _twin(name)
    ph, p = tw.physics, tw.params
    mu, p0, ps = p.muscle, p.gas.atmospheric_pa, p.valve.supply_pa
    rng = np.random.default_rng(1)
    flow = _valve_law(p)
    ss = rng.uniform(mu.min_length_m, mu.rest_length_m, N)
    pp = rng.uniform(p0, ps, N)
    uu = np.concatenate([_voltages(rng, N - 6), [-1.0, -0.1, 10.1, 12.0, 5.0, 5.0]])   # and beyond the range
    for s, pr, u in zip(ss.tolist(), pp.tolist(), uu.tolist()):
        assert close(ph.volume(s), muscle.volume_m3(s, mu.volume_coeffs))
        assert close(ph.volume_slope(s), muscle.volume_slope_m2(s, mu.volume_coeffs))
        assert close(ph.force_gain(s), muscle.force_gain_m2(s, mu.force_coeffs))
        assert close(ph.tension(pr, s), muscle.tension_n(pr, s, p0, mu.force_coeffs))
        v = muscle.volume_m3(s, mu.volume_coeffs, ph.vtube[0])
        theta = muscle.content_pa(pr, v, ph.vref[0], p.gas.gamma)
        assert close(ph.content(pr, s, 0), theta)
        assert close(ph.pressure(theta, s, 0), muscle.pressure_pa(theta, v, ph.vref[0], p.gas.gamma))
        assert close(ph.flow(u, pr), flow(u, pr))
    # the ISO kernel's restriction itself, over the choked, subsonic and laminar ranges
    c, b = p.valve.sonic_conductance_m3_s_pa, p.valve.critical_pressure_ratio
    ratios = np.concatenate([rng.uniform(0.05, 1.0, N), rng.uniform(valve.LAMINAR_RATIO, 1.0, 30), [b, 1.0]])
    for ratio, frac in zip(ratios.tolist(), rng.uniform(0.0, 1.0, len(ratios)).tolist()):
        up = ps
        law = float(valve.iso6358_mass_flow(up, ratio * up, frac * c, b, p.gas.temperature_k))
        assert close(ph.iso_flow(up, ratio * up, frac), law)


def test_polynomial_kernel_stops_at_the_ports_like_the_law():
    """Eq. (5)'s port limits (valve.valve_flow_poly) in the kernel: at, beyond and just inside either port."""
    tw = _twin("poly-no-tube")
    ph, p = tw.physics, tw.params
    p0, ps = p.gas.atmospheric_pa, p.valve.supply_pa
    flow = _valve_law(p)
    rng = np.random.default_rng(5)
    edges = [p0, ps, np.nextafter(p0, 0.0), np.nextafter(p0, ps), np.nextafter(ps, p0), np.nextafter(ps, 2 * ps)]
    pressures = np.concatenate([edges, rng.uniform(0.5 * p0, p0, 20), rng.uniform(ps, 1.5 * ps, 20)])
    cut = set()
    for pr in pressures.tolist():
        for u in np.concatenate([[0.0, 5.0, 10.0, -1.0, 12.0], rng.uniform(0.0, 10.0, 10)]).tolist():
            assert close(ph.flow(u, pr), flow(u, pr))
            eq5 = valve.valve_flow_eq5(valve.saturate_voltage(u, 0.0, 10.0), pr, p.valve.phi_coeffs, p.valve.psi_coeffs)
            if flow(u, pr) == 0.0 and eq5 != 0.0:
                cut.add("exhaust" if eq5 < 0.0 else "supply")
    assert cut == {"exhaust", "supply"}, "both port limits must be exercised"


def test_tube_flow_kernel_matches_the_law():
    tw = _twin("iso-two-node")
    ph, p = tw.physics, tw.params
    ln, p0, ps = p.line, p.gas.atmospheric_pa, p.valve.supply_pa
    rt = p.gas.gas_constant_j_kg_k * p.gas.temperature_k
    k_lam = line.laminar_flow_coefficient(ln.tube_length_m, ln.tube_inner_diameter_m, ln.air_viscosity_pa_s, rt)
    k_turb = line.turbulent_flow_coefficient(ln.tube_length_m, ln.tube_inner_diameter_m, ln.air_viscosity_pa_s, rt)
    rng = np.random.default_rng(2)
    pa = rng.uniform(p0, ps, N)
    # small differences (laminar) as well as large ones (turbulent), and none
    pb = np.where(rng.random(N) < 0.5, pa + rng.normal(0.0, 30.0, N), rng.uniform(p0, ps, N))
    pb[:10] = pa[:10]
    seen = set()
    for a, b in zip(pa.tolist(), pb.tolist()):
        law = line.tube_mass_flow(a, b, k_lam, k_turb)
        assert close(ph.tube_flow(a, b, 0), law)
        if a != b:
            seen.add(abs(a * a - b * b) / k_lam < (abs(a * a - b * b) / k_turb) ** (4 / 7))
    assert seen == {True, False}, "both the laminar and the turbulent branch must be exercised"


def _set_state(tw, rng, prescribed):
    """Random muscle states written into the twin's own MjData; returns what the laws need."""
    ph, p, d = tw.physics, tw.params, tw.data
    mu, p0, ps = p.muscle, p.gas.atmospheric_pa, p.valve.supply_pa
    states = []
    for k, i in enumerate(ph.ids):
        s = float(rng.uniform(mu.min_length_m, mu.rest_length_m))
        pr = float(rng.uniform(p0, ps))
        pa = float(rng.uniform(p0, ps))
        sdot = float(rng.uniform(-0.5, 0.5))
        u = float(_voltages(rng, 1)[0])
        cmd = float(rng.uniform(p0, ps)) if prescribed else None
        v = muscle.volume_m3(s, mu.volume_coeffs, ph.vtube[k])
        theta = muscle.content_pa(pr, v, ph.vref[k], p.gas.gamma)
        d.actuator_length[i] = s + ph.offset[k]
        d.actuator_velocity[i] = sdot
        d.ctrl[i] = u
        d.act[ph.actadr[k]] = theta
        if ph.two_node[k]:
            d.act[ph.actadr[k] + 1] = pa
        ph.p_cmd[k] = cmd
        states.append((s, theta, pa, sdot, u, cmd))
    return states


def _expected(tw, k, state):
    """Content rate, valve-end pressure rate (two-node) and actuator bias of muscle ``k``, from the laws."""
    ph, p = tw.physics, tw.params
    mu, g = p.muscle, p.gas
    s, theta, pa, sdot, u, cmd = state
    rt = g.gas_constant_j_kg_k * g.temperature_k
    flow = _valve_law(p)
    v = muscle.volume_m3(s, mu.volume_coeffs, ph.vtube[k])
    pr = muscle.pressure_pa(theta, v, ph.vref[k], g.gamma)
    ndot = None
    if ph.two_node[k]:
        q_line = line.tube_mass_flow(pa, pr, ph.k_lam[k], ph.k_turb[k])
        if cmd is None:
            ndot = gas.fixed_volume_pressure_rate(flow(u, pa) - q_line, ph.vnode[k], rt, g.gamma)
        else:
            ndot = gas.pressure_source_rate(cmd, pa, PRESSURE_SOURCE_TAU_S)
        adot = gas.content_rate(theta, pr, v, q_line, rt, g.gamma)
    elif cmd is None:
        adot = gas.content_rate(theta, pr, v, flow(u, pr), rt, g.gamma)
    else:
        dp = gas.pressure_source_rate(cmd, pr, PRESSURE_SOURCE_TAU_S)
        adot = gas.content_rate_for_pressure_rate(theta, pr, dp, v, muscle.volume_slope_m2(s, mu.volume_coeffs),
                                                  sdot, g.gamma)
    return adot, ndot, -muscle.tension_n(pr, s, g.atmospheric_pa, mu.force_coeffs), pr


@pytest.mark.parametrize("prescribed", [False, True], ids=["valves", "prescribed-pressure"])
@pytest.mark.parametrize("name", list(CONFIGS))
def test_callback_kernels_match_the_laws(name, prescribed):
    """act_dot (which evaluates every muscle), the force it hands MuJoCo, and the pressure sensor."""
    tw = _twin(name)
    ph, m, d = tw.physics, tw.model, tw.data
    rng = np.random.default_rng(2 * list(CONFIGS).index(name) + prescribed)
    affine = m.actuator_biastype[list(ph.ids)].tolist() == [int(mujoco.mjtBias.mjBIAS_AFFINE)] * tw.n_muscles
    sensors = dict(ph.sensor_adr)
    sensor_of = {k: adr for adr, k in sensors.items()}
    assert len(sensor_of) == tw.n_muscles
    for _ in range(N // 2):
        states = _set_state(tw, rng, prescribed)
        got_adot = [ph.act_dot(d, i) for i in ph.ids]     # the first PAM actuator evaluates all
        ph.sensor(d, mujoco.mjtStage.mjSTAGE_POS)
        for k, i in enumerate(ph.ids):
            adot, ndot, bias, pr = _expected(tw, k, states[k])
            assert close(got_adot[k], adot)
            assert close(ph.bias(d, i), bias)
            if affine:      # the force MuJoCo adds is the one of this evaluation
                assert close(float(m.actuator_biasprm[i, 0]), bias)
            if ndot is not None:
                assert close(float(d.act_dot[ph.actadr[k]]), adot)
                assert close(float(d.act_dot[ph.actadr[k] + 1]), ndot)
            assert close(float(d.sensordata[sensor_of[k]]), pr)


def test_empty_muscle_has_no_rate_and_no_force():
    tw = _twin("iso-no-tube")
    ph, d = tw.physics, tw.data
    _set_state(tw, np.random.default_rng(3), False)
    d.act[ph.actadr[0]] = 0.0
    assert ph.act_dot(d, ph.ids[0]) == 0.0
    assert ph.bias(d, ph.ids[0]) == 0.0


@pytest.mark.parametrize("name", ["iso-no-tube", "poly-two-node"])
def test_twin_readouts_match_the_laws(name):
    """pressures, lengths, forces and gas mass of the twin after real steps, from its MjData and the laws."""
    tw = _twin(name)
    ph, p, d = tw.physics, tw.params, tw.data
    mu, g = p.muscle, p.gas
    rt = g.gas_constant_j_kg_k * g.temperature_k
    rng = np.random.default_rng(4)
    tw.reset(angle_rad=0.1, pressures_pa=[3e5, 4e5])
    for _ in range(40):
        for _ in range(5):
            tw.step(list(_voltages(rng, 2)))
        ps, ss, fs = tw.readout()
        masses = tw.gas_mass_kg()
        for k, i in enumerate(ph.ids):
            s = float(d.actuator_length[i]) - ph.offset[k]
            theta = float(d.act[ph.actadr[k]])
            pr = muscle.pressure_pa(theta, muscle.volume_m3(s, mu.volume_coeffs, ph.vtube[k]), ph.vref[k], g.gamma)
            assert ss[k] == s
            assert close(ps[k], pr)
            assert close(fs[k], muscle.tension_n(pr, s, g.atmospheric_pa, mu.force_coeffs))
            mass = muscle.gas_mass_kg(theta, ph.vref[k], g.atmospheric_pa, rt, g.gamma)
            if ph.two_node[k]:
                mass += muscle.gas_mass_kg(float(d.act[ph.actadr[k] + 1]), ph.vnode[k], g.atmospheric_pa, rt, g.gamma)
            assert close(masses[k], mass)


def test_twin_and_nominal_plant_lump_the_arm_with_the_mechanics_law():
    a = P.arm
    tw = Twin(P)
    arm = mujoco.mj_name2id(tw.model, mujoco.mjtObj.mjOBJ_BODY, "arm")
    lump = mechanics.lumped_arm(a.arm_mass_kg, a.arm_com_m, a.arm_inertia_kg_m2, a.pulley_mass_kg, a.pulley_radius_m)
    assert close(float(tw.model.body_mass[arm]), lump.mass_kg)
    assert close(float(tw.model.body_ipos[arm, 0]), lump.com_distance_m)
    i_com = mechanics.inertia_about_com(lump.hinge_inertia_kg_m2, lump.mass_kg, lump.com_distance_m)
    np.testing.assert_allclose(tw.model.body_inertia[arm], [i_com] * 3, rtol=REL)
    nom = nominal_plant(P, payload_kg=2.0)
    lump2 = mechanics.lumped_arm(a.arm_mass_kg, a.arm_com_m, a.arm_inertia_kg_m2, a.pulley_mass_kg, a.pulley_radius_m,
                                 2.0, a.payload_distance_m)
    assert (nom.mass_kg, nom.com_distance_m, nom.inertia_kg_m2) == tuple(lump2)


def test_lumped_inertia_is_what_mujoco_composes():
    """The hinge inertia of arm + pulley + a 2 kg payload (MuJoCo's mass matrix) is the lumped law's,
    plus the payload sphere's own inertia."""
    a = P.arm
    tw = Twin(P)
    tw.set_payload(2.0)
    mujoco.mj_forward(tw.model, tw.data)
    full = np.zeros((tw.model.nv, tw.model.nv))
    mujoco.mj_fullM(tw.model, tw.data, full)
    lump = mechanics.lumped_arm(a.arm_mass_kg, a.arm_com_m, a.arm_inertia_kg_m2, a.pulley_mass_kg, a.pulley_radius_m,
                                2.0, a.payload_distance_m)
    own = 0.4 * 2.0 * 0.03 ** 2      # the payload body: a 30 mm solid sphere (Twin.set_payload)
    assert full[0, 0] == pytest.approx(lump.hinge_inertia_kg_m2 + own + float(tw.model.dof_armature[0]), rel=1e-9)
    # gravity moment about the hinge, arm horizontal and at rest: M g d (the payload's centre is at d_load)
    assert tw.angle_rad == 0.0 and tw.velocity_rad_s == 0.0
    assert abs(float(tw.data.qfrc_bias[0])) == pytest.approx(lump.mass_kg * a.gravity_m_s2 * lump.com_distance_m,
                                                             rel=1e-9)


def test_a_foreign_mjdata_on_the_twin_model_is_refused():
    """The force goes through the model's biasprm: the physics evaluates only its twin's own MjData."""
    tw = Twin(P)
    tw.reset(pressures_pa=[3e5, 3e5])
    other = mujoco.MjData(tw.model)
    with pytest.raises(ForeignDataError, match="MjData other than the twin's own"):
        mujoco.mj_step(tw.model, other)
    tw.step([6.0, 4.0])                 # the twin itself is unaffected
    assert math.isfinite(tw.angle_rad)


def _trajectory(tw, out, key, u_scale):
    tw.reset(angle_rad=0.05, pressures_pa=[3e5, 4e5])
    rows = []
    for k in range(400):
        tw.step([5.0 + u_scale * math.sin(k / 25), 5.0 - u_scale * math.cos(k / 40)])
        rows.append((tw.angle_rad, *tw.pressures_pa(), *tw.forces_n()))
    out[key] = rows


def test_two_twins_in_two_threads_give_the_sequential_results():
    """Each twin compiles its own model, so twins stepping concurrently cannot see each other's forces.

    The twins are built first: a compile removes the process-global hooks for its duration
    (pamtwin.twin.callbacks.compile_spec), so no twin may be built while another steps.
    """
    twins = {"a": Twin(P), "b": Twin(P)}
    scales = {"a": 2.0, "b": 3.5}
    seq: dict = {}
    for key, tw in twins.items():
        _trajectory(tw, seq, key, scales[key])
    par: dict = {}
    threads = [threading.Thread(target=_trajectory, args=(tw, par, key, scales[key])) for key, tw in twins.items()]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert par == seq
    assert seq["a"] != seq["b"]
