"""The PAM Delta: model, kinematics against MuJoCo, the Delta twin, the nominal dynamics, control, logs, metrics."""
import importlib.util
import math
import pathlib

import mujoco
import numpy as np
import pytest

from pamtwin.robots.delta import kinematics as kin
from pamtwin.robots.delta.params import DELTA_MODEL, DELTA_ROBOT, muscle_names, load_delta
from pamtwin.errors import LogError, ParameterError
import pamtwin.twin.callbacks as callbacks

_spec = importlib.util.spec_from_file_location(
    "delta_mjcf", pathlib.Path(__file__).resolve().parents[1] / "tools" / "delta_mjcf.py")
_mjcf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_mjcf)
robot_xml = _mjcf.robot_xml     # the generator is an authoring tool of the checkout, not package code

SETUP = load_delta()
G = SETUP.delta.kinematics()
MID = np.array([SETUP.delta.axis(k).mid_angle_rad for k in range(3)])
LIM = np.array([SETUP.delta.axis(k).angle_limit_rad for k in range(3)])


@pytest.fixture(scope="module")
def delta():
    from pamtwin.robots.delta.twin import DeltaTwin
    tw = DeltaTwin(SETUP)
    yield tw
    tw.close()


def workspace_points(n=24, seed=3):
    """Plate positions spread over the workspace (joint angles 0.05 rad inside the stops)."""
    rng = np.random.default_rng(seed)
    th = MID + rng.uniform(-1, 1, (n, 3)) * (LIM - 0.05)
    return [kin.forward(G, t) for t in th]


# ---- (1) model and kinematics -------------------------------------------------------------
def test_robot_file_is_what_the_generator_writes_from_the_parameters():
    assert DELTA_ROBOT.read_text() == robot_xml(SETUP)


def test_model_compiles_standalone_with_its_keyframe_assembled():
    for path in (DELTA_ROBOT, DELTA_MODEL):
        m = mujoco.MjModel.from_xml_path(str(path))
        assert (m.nu, m.neq, m.ntendon) == (6, 6, 6)
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
        np.testing.assert_array_equal(d.qpos, m.qpos0)      # home is the reference pose
        mujoco.mj_forward(m, d)
        assert d.nefc >= 18 and np.abs(d.efc_pos[d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY]).max() < 1e-9
        assert [m.actuator(i).name for i in range(m.nu)] == list(muscle_names())
    spec = mujoco.MjSpec.from_file(str(DELTA_ROBOT))
    for name in ("delta", "frame", "aluminium", "axis", "rod", "pam", "muscle", "forearm"):
        assert spec.find_default(name) is not None, name
    assert all(a.classname.name == "pam" for a in spec.actuators)
    scene = mujoco.MjModel.from_xml_path(str(DELTA_MODEL))
    cams = {mujoco.mj_id2name(scene, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(scene.ncam)}
    assert cams == {"front", "side", "top", "track"}


def test_muscle_lengths_follow_the_pulley_over_the_stops():
    """Each muscle is s = L0 -/+ R (theta - theta_mid), as the testbed's; 0.363-0.447 m over the stops."""
    m = mujoco.MjModel.from_xml_path(str(DELTA_ROBOT))
    d = mujoco.MjData(m)
    L0, R = SETUP.params.arm.length_at_zero_m, SETUP.delta.axis(0).pulley_radius_m
    for x in np.linspace(-1, 1, 7):
        d.qpos[:] = m.qpos0
        for k in range(3):
            d.qpos[m.jnt_qposadr[m.joint(f"axis_{k + 1}").id]] = MID[k] + x * LIM[k]
        mujoco.mj_forward(m, d)
        for k in range(3):
            dth = x * LIM[k]
            assert d.actuator_length[2 * k] == pytest.approx(L0 - R * dth, abs=1e-7)
            assert d.actuator_length[2 * k + 1] == pytest.approx(L0 + R * dth, abs=1e-7)
    assert L0 - R * LIM[0] >= SETUP.params.muscle.min_length_m


def test_inverse_and_forward_kinematics_are_each_others_inverse_and_the_jacobian_is_their_derivative():
    h = 1e-6
    for p in workspace_points(12):
        th = kin.inverse(G, p)
        np.testing.assert_allclose(kin.forward(G, th), p, atol=1e-12)
        j = kin.jacobian(G, th)
        jn = np.column_stack([(kin.forward(G, th + h * e) - kin.forward(G, th - h * e)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(j, jn, atol=1e-8)
        w = np.array([0.7, -1.1, 0.4])
        jd = kin.jacobian_dot(G, th, w)
        jdn = (kin.jacobian(G, th + h * w) - kin.jacobian(G, th - h * w)) / (2 * h)
        np.testing.assert_allclose(jd, jdn, atol=1e-7)
    with pytest.raises(kin.KinematicsError, match="out of reach"):
        kin.inverse(G, [0.0, 0.0, -0.9])


def test_kinematics_against_mujoco_over_the_workspace(delta):
    """At joint angles from the numpy IK, MuJoCo's own chain (rods on their joints) closes on the plate at
    the numpy FK's position: every rod end within 0.01 mm of its anchor on the plate, the plate's centre
    site where the IK was asked to put it."""
    m, d = delta.model, delta.data
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "plate_center")
    for p in workspace_points(24):
        th = kin.inverse(G, p)
        d.qpos[:] = delta.assembled_qpos(th)
        assert delta.constraint_violation_m() < 1e-9
        np.testing.assert_allclose(d.site_xpos[site] - delta.base_pos, p, atol=1e-9)
        # and the rods are the forearm's length in MuJoCo's geometry
        for k in range(3):
            for j in "ab":
                a = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"rod_{k + 1}_{j}_end")]
                b = d.xpos[m.body(f"rod_{k + 1}_{j}").id]
                assert np.linalg.norm(a - b) == pytest.approx(G.forearm_m, abs=1e-12)


def test_scenario_loader_errors_name_the_key_and_what_is_allowed():
    from pamtwin.errors import ScenarioError
    from pamtwin.robots.delta.scenario import load_delta_scenario
    with pytest.raises(ScenarioError, match=r"--set trajectory.cycle_tim: unknown key .*did you mean 'cycle_time_s'"):
        load_delta_scenario("delta-pick-place", ["trajectory.cycle_tim=1"])
    with pytest.raises(ScenarioError, match=r"scenario 'delta-pick-plac': .*did you mean 'delta-pick-place'"):
        load_delta_scenario("delta-pick-plac")
    sc = load_delta_scenario("delta-pick-place", ["trajectory.cycle_time_s=1.5", "params.mechanics.masses.plate_kg=0.2"],
                             duration_s=0.5)
    assert sc.trajectory.cycle_time_s == 1.5 and sc.duration_s == 0.5 and sc.params == {"mechanics.masses.plate_kg": 0.2}


def test_bad_parameters_are_one_line_errors(tmp_path):
    with pytest.raises(ParameterError, match=r"mechanics.geometry.forearm_m = -1.0: must be > 0"):
        load_delta(overrides={"mechanics.geometry.forearm_m": -1.0})
    with pytest.raises(ParameterError, match=r"mechanics.axes.axis_2.angle_limit_rad = 1.2: muscle lengths"):
        load_delta(overrides={"mechanics.axes.axis_2.angle_limit_rad": 1.2, "arm.angle_limit_rad": 0.84})
    with pytest.raises(ParameterError, match=r"mechanics.gears: unknown key; mechanics has geometry, masses"):
        load_delta(overrides={"mechanics.gears": 2})
    with pytest.raises(ParameterError, match=r"mechanics.masses.plate_g: unknown key"):
        load_delta(overrides={"mechanics.masses.plate_g": 2})
    # an override of a Delta value reaches the Delta's parameters, the file's other values stay
    s = load_delta(overrides={"mechanics.masses.plate_kg": 0.25})
    assert s.delta.masses.plate_kg == 0.25 and s.delta.masses.pulley_kg == SETUP.delta.masses.pulley_kg


# ---- (2) the Delta twin, the one loop and the log topics -------------------------------------
def test_the_twin_binds_its_physics_to_the_six_muscles_and_holds_the_chains(delta):
    """An open-loop run that throws axis 1 to its stop and back (valves wide open, the harshest case): the
    chains stay closed (< 0.1 mm; measured 0.015 mm at the impact on the stop), the plate parallel (< 0.5 deg;
    measured 0.005 deg), and MuJoCo's plate where the numpy FK of MuJoCo's joint angles puts it to within the
    chains' own give (the connect equalities are soft, time constant 1 ms): < 0.02 mm, measured 0.015 mm."""
    assert delta.core.n_muscles == 6 and delta.core.physics.names == muscle_names()
    delta.reset(pressures_pa=[4e5] * 6)
    worst = tilt = fk = 0.0
    for k in range(600):
        u = [7.0, 3.0, 5.0, 5.0, 3.0, 7.0] if 50 <= k < 300 else [5.0] * 6
        delta.step(u)
        worst = max(worst, delta.constraint_violation_m())
        tilt = max(tilt, delta.plate_tilt_rad())
        fk = max(fk, float(np.abs(kin.forward(G, delta.angles_rad()) - delta.plate_m()).max()))
    th = delta.angles_rad()
    assert th[0] > MID[0] + 0.3 and th[2] < MID[2] - 0.1      # valves a open on axis 1 (its a muscle shortens)
    p = delta.pressures_pa()
    assert p[0] > 6e5 and p[1] < 1.5e5                          # axis 1: a filled near supply, b vented from 5 bar abs
    assert worst < 1e-4 and math.degrees(tilt) < 0.5 and fk < 2e-5


def test_payload_is_a_mass_at_the_plate(delta):
    delta.reset(pressures_pa=[4e5] * 6, payload_kg=0.5)
    m = delta.model
    assert m.body_mass[m.body("payload").id] == 0.5 and delta.payload_kg == 0.5
    assert m.geom_rgba[m.geom("payload").id][3] > 0
    delta.set_payload(0.0)
    assert m.geom_rgba[m.geom("payload").id][3] == 0.0
    with pytest.raises(ParameterError, match="payload_kg = -1"):
        delta.set_payload(-1)


def test_a_saved_state_resumes_bit_for_bit_payload_included(delta):
    delta.reset(pressures_pa=[4e5] * 6, payload_kg=0.5)
    for _ in range(20):
        delta.step([6.0, 4.0, 5.0, 5.0, 4.0, 6.0])
    st = delta.get_state()

    def go():
        for _ in range(30):
            delta.step([6.5, 3.5, 5.5, 4.5, 4.0, 6.0])
        return np.concatenate([delta.data.qpos, delta.pressures_pa()])
    first = go()
    delta.set_payload(0.0)
    delta.set_state(st)
    assert delta.payload_kg == 0.5
    np.testing.assert_array_equal(go(), first)


def test_one_dof_and_delta_twins_in_one_process_do_not_interfere():
    """The 1-DOF twin's samples are bit-identical whether or not a Delta twin steps between its steps."""
    from pamtwin import Twin
    from pamtwin.robots.delta.twin import DeltaTwin

    def run(other):
        tw = Twin()
        tw.reset(angle_rad=0.1, pressures_pa=[4e5, 3e5])
        out = []
        for k in range(300):
            tw.step([6.0, 4.5] if k < 150 else [4.0, 6.0])
            if other is not None:
                other.step([7.0, 3.0, 5.0, 5.0, 3.0, 7.0])
            out.append((tw.angle_rad, *tw.pressures_pa()))
        tw.close()
        return np.array(out)
    alone = run(None)
    with DeltaTwin(SETUP) as d:
        d.reset(pressures_pa=[4e5] * 6)
        before = d.angles_rad()
        mixed = run(d)
        assert np.abs(d.angles_rad() - before).max() > 0.1      # the Delta moved meanwhile
    np.testing.assert_array_equal(alone, mixed)


def test_delta_run_log_keeps_pam_sample_and_adds_the_joint_muscle_and_plate_topics(tmp_path):
    """Through the one loop: /pam/sample readable by the 1-DOF reader (axis 1 as the arm, six muscles), the
    per-joint and per-muscle topics and /pam/plate at every control period, and the metrics of the log equal
    the run's; a log of before version 2 (the axes as /pam/axis/<name>) gives the same metrics."""
    import dataclasses
    from pamtwin.robots.delta.log import PLATE_TOPIC, V1_AXIS_TOPIC, read_delta
    from pamtwin.robots.delta.metrics import delta_log_metrics
    from pamtwin.robot.run import run_robot_scenario
    from pamtwin.robots.delta.scenario import delta_scenario_from_dict, load_delta_scenario
    from pamtwin.log.reader import read_log
    sc = delta_scenario_from_dict({"name": "t", "robot": "delta", "trajectory": {"type": "hold", "hold_s": 0.2}})
    res = run_robot_scenario(sc, tmp_path / "d.mcap", progress=False)
    log = read_log(tmp_path / "d.mcap")
    assert log.status == "complete" and len(log) == res.samples == 201
    d = read_delta(log)
    assert not any(t.startswith("/pam/axis/") for t in log.extra)
    np.testing.assert_array_equal(d.robot.joints["axis_1"]["q_rad"], log.signals["angle_rad"])
    np.testing.assert_array_equal(d.robot.muscles["axis_2_a"]["p_pa"], log.signals["p3_pa"])
    np.testing.assert_array_equal(d.robot.muscles["axis_3_b"]["u_v"], log.signals["u6_v"])
    np.testing.assert_array_equal(d.plate["t_s"], log.signals["t_s"])
    m = delta_log_metrics(log)
    for k in ("path_error_rms_mm", "placement_error_mm", "peak_pressure_bar_gauge", "closure_max_mm",
              "joint_error_max_deg", "valve_saturation"):
        assert m.as_dict()[k] == pytest.approx(res.summary[k], rel=1e-12), k
    # the same run as a log of before version 2 writes it: the axes' topics in place of the joints' and muscles'
    v1 = {PLATE_TOPIC: log.extra[PLATE_TOPIC]}
    for k, ax in enumerate(("axis_1", "axis_2", "axis_3")):
        j, a, b = d.robot.joints[ax], d.robot.muscles[f"{ax}_a"], d.robot.muscles[f"{ax}_b"]
        v1[V1_AXIS_TOPIC.format(ax)] = [
            {"t_s": float(t), "angle_rad": float(j["q_rad"][i]), "velocity_rad_s": float(j["qd_rad_s"][i]),
             "angle_ref_rad": float(j["q_ref_rad"][i]), "pa_pa": float(a["p_pa"][i]), "pb_pa": float(b["p_pa"][i]),
             "ua_v": float(a["u_v"][i]), "ub_v": float(b["u_v"][i]), "fa_n": float(a["f_n"][i]),
             "fb_n": float(b["f_n"][i])} for i, t in enumerate(j["t_s"])][::-1]        # unsorted, as read
    # from a start time on: the path error over that window only, the stops before it left out
    late = delta_log_metrics(log, 0.1)
    k = d.plate["t_s"] >= 0.1
    e = np.linalg.norm(np.stack([d.plate[f"{c}_m"] - d.plate[f"{c}_ref_m"] for c in "xyz"], 1)[k], axis=1)
    assert late.path_error_max_mm == pytest.approx(1e3 * e.max(), rel=1e-12)
    with pytest.raises(LogError, match="--start = 5: after the log's last sample"):
        delta_log_metrics(log, 5.0)
    # a pick and place cycle from after its first stop: that stop's placement is left out, the others kept
    sc = load_delta_scenario("delta-pick-place", duration_s=1.0)
    run_robot_scenario(sc, tmp_path / "pp.mcap", progress=False)
    pp = read_log(tmp_path / "pp.mcap")
    whole, after = delta_log_metrics(pp), delta_log_metrics(pp, 0.6)     # the first stop ends at 0.465 s
    assert len(whole.placement_error_mm) >= 2 and after.placement_error_mm == whole.placement_error_mm[1:]
    old = delta_log_metrics(dataclasses.replace(log, extra=v1))
    assert old.as_dict() == m.as_dict()
    assert read_delta(dataclasses.replace(log, extra={})) is None


# ---- (3) the nominal dynamics against MuJoCo's inverse dynamics --------------------------------
# MuJoCo's inverse dynamics of the Delta along a path: the axis torques the full multibody model needs.
# 
# The model is a closed chain, so ``mj_inverse`` alone does not give the three
# axis torques: with the constraints disabled it gives the generalized force
# ``f = M qacc + c - passive`` over all 21 degrees of freedom (axes, rod
# joints, plate), and ``f = S^T tau + J_eq^T lambda`` (``S`` picks the axes,
# ``J_eq`` the 18 rows of the six connect equalities) is solved exactly for the
# torques ``tau`` and the rod forces ``lambda``.  ``qvel`` and ``qacc`` of the
# whole chain come from the assembled pose as a function of the joint angles,
# differentiated along the path (central differences of step ``h`` rad).
# Joint Coulomb friction (a constraint in MuJoCo) is left out, as it is of the
# nominal model.  The rods' rotational inertia is in; the lumped model of
# :mod:`controllers.delta` neglects it: that is what this comparison measures.


def mujoco_axis_torques(tw, path, payload_kg: float = 0.0, every: int = 1,
                        h: float = 1e-5) -> np.ndarray:
    """Axis torques (N m), one row per ``every``-th sample of ``path`` (which needs its joint references)."""
    m = _plain_model(tw)
    m.body_mass[m.body("payload").id] = max(payload_kg, 1e-6)
    m.body_inertia[m.body("payload").id] = [max(payload_kg, 1e-6) * 0.04 ** 2 / 6] * 3
    d = mujoco.MjData(m)
    mujoco.mj_setConst(m, d)
    nv = m.nv
    s = np.zeros((nv, 3))
    for k, a in enumerate(tw.dadr):
        s[a, k] = 1.0
    out = []
    for i in range(0, len(path.t_s), every):
        th, w, al = path.theta_rad[i], path.thetadot_rad_s[i], path.thetaddot_rad_s2[i]
        q0 = tw.assembled_qpos(th)
        qp, qm = tw.assembled_qpos(th + h * w), tw.assembled_qpos(th - h * w)
        vp, vm = np.empty(nv), np.empty(nv)
        mujoco.mj_differentiatePos(m, vp, h, q0, qp)
        mujoco.mj_differentiatePos(m, vm, h, qm, q0)
        qvel = (vp + vm) / 2
        curv = (vp - vm) / h                       # d2q along thetadot
        jq = np.empty((nv, 3))                     # dq/dtheta
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            a, b = np.empty(nv), np.empty(nv)
            mujoco.mj_differentiatePos(m, a, h, q0, tw.assembled_qpos(th + e))
            mujoco.mj_differentiatePos(m, b, h, tw.assembled_qpos(th - e), q0)
            jq[:, k] = (a + b) / 2
        qacc = jq @ al + curv
        d.qpos[:], d.qvel[:], d.qacc[:] = q0, qvel, qacc
        # the equality rows at this pose
        m.opt.disableflags = 0
        mujoco.mj_forward(m, d)
        eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        jeq = d.efc_J.reshape(d.nefc, nv)[eq]
        d.qacc[:] = qacc
        m.opt.disableflags = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        mujoco.mj_inverse(m, d)
        f = d.qfrc_inverse.copy()
        sol = np.linalg.solve(np.hstack([s, jeq.T]), f)
        out.append(sol[:3])
    m.opt.disableflags = 0
    return np.array(out)


def _plain_model(tw) -> mujoco.MjModel:
    """The Delta's model without the twin's PAM physics (a plain compile of the same files)."""
    with callbacks.hooks_removed():   # a compile must not run with the hooks set (see pamtwin.twin.callbacks)
        return mujoco.MjModel.from_xml_path(str(tw.model_path))


def test_nominal_statics_equal_mujocos_where_the_lumping_is_exact(delta):
    """At rest the rods' weight splits half and half (a uniform rod's centre of mass): with r = 1/2 the lumped
    model's torques are MuJoCo's to 1e-9 N m, whatever the pose and payload (an empty payload body weighs
    1 mg in the model: counted here)."""
    from pamtwin.robots.delta.nominal import delta_model
    from pamtwin.robots.delta.trajectory import PlatePath
    pts = np.array(workspace_points(5))
    th = np.array([kin.inverse(G, p) for p in pts])
    z = np.zeros_like(th)
    path = PlatePath(np.arange(5) * 1e-3, pts, z, z, theta_rad=th, thetadot_rad_s=z, thetaddot_rad_s2=z)
    for payload in (0.0, 0.5):
        tm = mujoco_axis_torques(delta, path, payload)
        model = delta_model(SETUP, max(payload, 1e-6), 0.5)
        tn = np.array([model.inverse_dynamics(t, np.zeros(3), np.zeros(3)) for t in th])
        np.testing.assert_allclose(tn, tm, atol=1e-9)
        assert np.abs(tm).max() > 0.3


def test_nominal_dynamics_against_mj_inverse_on_the_adept_cycle(delta):
    """The lumped model (r = 2/3, forearm inertia neglected) on the fastest cycle's trajectory: its torque
    error, per axis, stays under 2 % of the peak torque rms (measured 0.84 % of 25.5 N m on axis 1, 1.0 % of
    13.2 N m on axes 2 and 3) and under 5 % at worst (measured 2.9 %, 3.3 %): docs/delta.md."""
    from pamtwin.robots.delta.nominal import delta_model
    from pamtwin.robots.delta.trajectory import adept_cycle
    path = adept_cycle(1e-3, 0.5).joints(G)
    every = 10
    tm = mujoco_axis_torques(delta, path, 0.5, every=every)
    model = delta_model(SETUP, 0.5)
    idx = range(0, len(path.t_s), every)
    tn = np.array([model.inverse_dynamics(path.theta_rad[i], path.thetadot_rad_s[i], path.thetaddot_rad_s2[i])
                   for i in idx])
    peak = np.abs(tm).max(0)
    rms = np.sqrt(((tn - tm) ** 2).mean(0))
    assert np.all(rms < 0.02 * peak) and np.all(np.abs(tn - tm).max(0) < 0.05 * peak)
    # and the comparison can tell: the arms' statics alone miss by over 10 times more
    static_only = model.gravity_torque_nm(path.theta_rad[::every])
    assert np.all(np.sqrt(((static_only - tm) ** 2).mean(0)) > 10 * rms)


# ---- (4) control: pick and place -----------------------------------------------------------------
def _adept(controller, cycle_time_s, payload_kg=0.0):
    from pamtwin.robot.run import run_robot_scenario
    from pamtwin.robots.delta.scenario import delta_scenario_from_dict
    sc = delta_scenario_from_dict({"name": "t", "robot": "delta", "payload_kg": payload_kg,
                                   "trajectory": {"type": "adept", "cycle_time_s": cycle_time_s, "cycles": 2},
                                   "controller": {"type": controller}})
    return run_robot_scenario(sc, None, progress=False).summary


def test_the_cascade_places_within_1_mm_at_its_fastest_cycle_where_the_pid_baseline_does_not():
    """The fastest Adept cycle of the study (python tools/delta_study.py, docs/delta.md), no payload: the
    cascade at 0.4 s places every part within 1 mm (measured 0.61 mm), the chains closed (< 0.1 mm) and the
    plate level (< 0.5 deg); the PID baseline misses 1 mm already at 0.45 s."""
    s = _adept("cascade", 0.4)
    assert len(s["placement_error_mm"]) == 4 and s["placement_error_max_mm"] < 1.0
    assert s["closure_max_mm"] < 0.1 and s["tilt_max_deg"] < 0.5
    assert max(s["valve_saturation"]) > 0.05          # it is the valves that limit it
    pid = _adept("pid-cascade", 0.45)
    assert pid["placement_error_max_mm"] > 1.0


def test_a_scenario_out_of_reach_or_past_the_stops_is_a_one_line_error():
    from pamtwin.robot.run import run_robot_scenario
    from pamtwin.robots.delta.scenario import delta_scenario_from_dict
    from pamtwin.errors import ScenarioError
    far = delta_scenario_from_dict({"name": "t", "robot": "delta",
                                    "trajectory": {"type": "adept", "across_m": 0.6}})
    with pytest.raises(ScenarioError, match=r"trajectory: (axis_\d would need|plate position)"):
        run_robot_scenario(far, None, progress=False)
    with pytest.raises(ScenarioError, match=r"trajectory.type = 'square': must be one of adept, circle, hold"):
        delta_scenario_from_dict({"name": "t", "robot": "delta", "trajectory": {"type": "square"}})


# ---- (5) command line ------------------------------------------------------------------------------
def test_cli_runs_a_delta_scenario_and_reads_its_metrics(cli, tmp_path):
    out = tmp_path / "d.mcap"
    r = cli("run", "delta-pick-place", "-o", out, "--duration", "0.3", "-q")
    assert r.returncode == 0, r.stderr
    assert "placement error" in r.stdout and out.is_file()
    assert "none: no placement ends within the run" in r.stdout and "nan" not in r.stdout   # 0.3 s: none yet
    m = cli("metrics", out, "--json")
    assert m.returncode == 0, m.stderr
    import json
    d = json.loads(m.stdout)
    assert d["cycle_time_s"] == 1.0 and d["closure_max_mm"] < 0.1


def test_cli_renders_a_delta_scenario_and_its_log_alike(cli, gl, tmp_path):
    """A still of a scenario (run into a log, then drawn from it) and of the log it kept (``--log``): the same
    picture below the caption; the closed chains assembled from the logged joint angles."""
    from PIL import Image
    log, a, b = tmp_path / "d.mcap", tmp_path / "a.png", tmp_path / "b.png"
    r = cli("render", "delta-pick-place", "-o", a, "--frame", "0.05", "--size", "320x180", "--camera", "side",
            "--duration", "0.1", "--log", log)
    assert r.returncode == 0, r.stderr
    r = cli("render", log, "-o", b, "--frame", "0.05", "--size", "320x180", "--camera", "side")
    assert r.returncode == 0, r.stderr
    ia, ib = (np.asarray(Image.open(x)).astype(float) for x in (a, b))
    assert ia.shape == (180, 320, 3) and ia.std() > 10
    assert np.abs(ia[40:] - ib[40:]).mean() < 1.0
    # --compare of two Delta logs: the second as a ghost; the same log twice draws the robot and its ghost alike,
    # another run (a payload) draws a ghost elsewhere
    log2, c, c2 = tmp_path / "d2.mcap", tmp_path / "c.png", tmp_path / "c2.png"
    r = cli("run", "delta-pick-place", "--duration", "0.1", "--set", "payload_kg=2", "-o", log2, "-q")
    assert r.returncode == 0, r.stderr
    for other, png in ((log, c), (log2, c2)):
        r = cli("render", "--compare", log, other, "-o", png, "--frame", "0.08", "--size", "320x180", "--camera", "side")
        assert r.returncode == 0, r.stderr
    ic, ic2 = (np.asarray(Image.open(x)).astype(float) for x in (c, c2))
    assert np.abs(ic[40:] - ia[40:]).mean() > 0.5        # the ghost is drawn
    assert np.abs(ic2[40:] - ic[40:]).mean() > 0.05      # where the other run's robot is


def test_the_float_kinematics_and_the_float_dynamics_are_the_numpy_ones():
    """The controller's every-period versions (plain floats) against the numpy functions they copy."""
    from pamtwin.robots.delta.nominal import delta_model
    model = delta_model(SETUP, 0.3)
    rng = np.random.default_rng(5)
    for p in workspace_points(8):
        th = kin.inverse(G, p)
        w, a = rng.normal(size=3), rng.normal(size=3) * 50
        pp, j, jd = kin.kinematic_state_floats(G, list(th), list(w))
        np.testing.assert_allclose(pp, kin.forward(G, th), atol=1e-12)
        np.testing.assert_allclose(j, kin.jacobian(G, th), atol=1e-12)
        h = 1e-6
        np.testing.assert_allclose(jd, (kin.jacobian(G, th + h * w) - kin.jacobian(G, th - h * w)) / (2 * h), atol=1e-7)
        tau = model.inverse_dynamics(th, w, a)
        np.testing.assert_allclose(tau, model.mass_matrix(th) @ a + model.bias_torque_nm(th, w), rtol=1e-12, atol=1e-12)


def test_a_carried_part_is_picked_and_let_go_at_the_ends_of_the_dwells():
    """carry: the payload (the part) is on from the start (at rest at the pick) to the end of the dwell after
    the place, off until the end of the dwell after the pick; the log's payload_kg says so."""
    from pamtwin.robot.run import run_robot_scenario
    from pamtwin.robots.delta.scenario import delta_scenario_from_dict
    sc = delta_scenario_from_dict({"name": "t", "robot": "delta", "payload_kg": 0.5, "carry": True,
                                   "trajectory": {"type": "adept", "cycle_time_s": 1.0, "settle_s": 0.05}})
    seen = []
    s = run_robot_scenario(sc, None, progress=False, on_sample=lambda smp: seen.append(smp["payload_kg"])).summary
    on = np.array(seen) > 0
    # half a cycle (0.5 s) ends with the 35 ms dwell at the place: let go at t = 0.5 s, picked again at 1.0 s
    assert on[:500].all() and not on[500:1000].any() and on[1000:].all()
    assert s["placement_error_max_mm"] < 1.0


def test_the_closure_is_the_largest_gap_of_the_six_connect_equalities(delta):
    """constraint_violation_m at disturbed poses: the largest distance between the two anchors of each connect
    equality, each anchor its body's position plus its rotation times the anchor in the body (computed here one
    equality at a time); 0 at an assembled pose."""
    rng = np.random.default_rng(11)
    m, d = delta.model, delta.data
    for _ in range(5):
        delta.reset(plate_m=workspace_points(1, seed=int(rng.integers(100)))[0])
        assert delta.constraint_violation_m() < 1e-9
        d.qpos[:] += rng.normal(scale=0.01, size=m.nq)
        delta.core.step_count += 1          # a new state for the twin's cache
        mujoco.mj_kinematics(m, d)
        gaps = []
        for i in range(m.neq):
            b1, b2 = m.eq_obj1id[i], m.eq_obj2id[i]
            a1 = d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ m.eq_data[i, 0:3]
            a2 = d.xpos[b2] + d.xmat[b2].reshape(3, 3) @ m.eq_data[i, 3:6]
            gaps.append(float(np.linalg.norm(a1 - a2)))
        assert m.neq == 6 and delta.constraint_violation_m() == pytest.approx(max(gaps), rel=1e-12)
        assert max(gaps) > 1e-4
