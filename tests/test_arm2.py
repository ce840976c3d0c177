"""The third robot, a planar 2-DOF PAM arm, as data (``models/arm2/``) plus its inverse dynamics
(``pamtwin.robots.arm2``): its geometry, its nominal model against MuJoCo's, and every stage on it."""
import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from pamtwin.errors import ParameterError, ScenarioError
from pamtwin.robot import load_robot
from pamtwin.robot.scenario import load_joint_scenario
from pamtwin.robot.setup import load_setup
from pamtwin.robots.arm2 import nominal_model

SPEC = load_robot("arm2")


def test_each_muscle_is_its_length_at_zero_less_or_more_the_pulley_arc():
    """The MJCF's tendons are what the controller's plant assumes: s = L0 -/+ R q (side a shortens)."""
    setup = load_setup(SPEC)
    a = setup.params.arm
    m = mujoco.MjModel.from_xml_path(str(SPEC.scene_path))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    ix = SPEC.indices(m)
    for _ in range(20):
        q = rng.uniform(-a.angle_limit_rad, a.angle_limit_rad, 2)
        d.qpos[list(ix.qpos_adr)] = q
        mujoco.mj_forward(m, d)
        for name, ms in SPEC.muscles.items():
            k = list(SPEC.joints).index(ms.joint)
            sign = -1.0 if ms.side == "a" else 1.0
            t = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, name)
            assert d.ten_length[t] == pytest.approx(a.length_at_zero_m + sign * a.pulley_radius_m * q[k], abs=1e-6)


def test_the_nominal_two_link_model_is_mujocos_inverse_dynamics():
    """The controller's 2-link model (params/ideal.yaml's mechanics) against mj_inverse of arm2.xml at random
    states, with and without a payload; the model's own joint friction is left out of both."""
    setup = load_setup(SPEC)
    spec = mujoco.MjSpec.from_file(str(SPEC.scene_path))
    for j in spec.joints:
        j.frictionloss = 0.0
    m = spec.compile()
    d = mujoco.MjData(m)
    pay = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
    rng = np.random.default_rng(11)
    for payload in (0.0, 0.8):
        m.body_mass[pay] = max(payload, 1e-6)
        m.body_inertia[pay] = 0.0
        model = nominal_model(setup.mechanics, setup.params.arm.gravity_m_s2, payload)
        for _ in range(25):
            q, qd, qdd = rng.uniform(-0.8, 0.8, 2), rng.normal(size=2) * 2, rng.normal(size=2) * 20
            d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
            mujoco.mj_inverse(m, d)
            np.testing.assert_allclose(model.inverse_dynamics(q, qd, qdd), d.qfrc_inverse, rtol=2e-4, atol=2e-4)
    # the sign conventions matter: gravity pulls a horizontal arm down, the model holds it with a positive torque
    assert np.all(model.gravity_torque_nm([0.0, 0.0]) > 0)


def test_bad_mechanics_and_scenarios_are_one_line_errors(tmp_path):
    with pytest.raises(ParameterError, match=r"mechanics.tip_m = -1.0: must be a number > 0"):
        nominal_model({**load_setup(SPEC).mechanics, "tip_m": -1.0}, 9.81)
    with pytest.raises(ParameterError, match="mechanics.nope: unknown key"):
        load_setup(SPEC, overrides={"mechanics.nope": 1})
    with pytest.raises(ScenarioError, match="references.wrist: not a joint of arm2"):
        load_joint_scenario("arm2-square", ["references.wrist={type: constant, value: 0}"])
    with pytest.raises(ScenarioError, match="controller.pm_bar"):
        load_joint_scenario("arm2-square", ["controller.pm_bar=-1"])


@pytest.fixture(scope="module")
def arm2_logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("arm2")
    out = []
    for name, sets in (("a", []), ("b", ["--set", "payload_kg=0"])):
        p = d / f"{name}.mcap"
        r = subprocess.run([sys.executable, "-m", "pamtwin", "run", "arm2-square", "--duration", "1.5", "-o", str(p),
                            "-q", "--json", *sets], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        out.append((p, json.loads(r.stdout)))
    return out


def test_the_bundled_scenario_runs_tracks_and_logs_every_joint_and_muscle(arm2_logs):
    from mcap.reader import make_reader
    (path, summary), _ = arm2_logs
    assert summary["robot"] == "arm2" and set(summary["joints"]) == {"shoulder", "elbow"}
    # the cascade tracks: the shoulder's step of 15 deg at 0.5 s is mostly done by 1.5 s
    assert abs(summary["final_angles_deg"]["shoulder"] - 15.0) < 5.0
    topics = {}
    with open(path, "rb") as f:
        for schema, ch, _ in make_reader(f).iter_messages():
            topics[ch.topic] = schema.name
    assert {"/tf", "/scene", "/pam/sample", "/pam/joint/shoulder", "/pam/joint/elbow"} <= set(topics)
    assert {f"/pam/muscle/{m}" for m in SPEC.muscles} <= set(topics)


def test_compare_of_two_arm2_logs_names_both_joints_and_four_muscles(arm2_logs):
    from pamtwin.analysis.compare import compare_logs
    res = compare_logs(arm2_logs[0][0], arm2_logs[1][0])
    names = set(res.comparison.signals)
    assert {"shoulder.q", "elbow.q"} <= names and {f"{m}.p" for m in SPEC.muscles} <= names
    assert res.comparison.signals["shoulder.q"].rmse > 0          # the payload changes the motion


def test_scenarios_lists_the_arm2():
    r = subprocess.run([sys.executable, "-m", "pamtwin", "scenarios", "--json"], capture_output=True, text=True)
    rows = json.loads(r.stdout)
    assert {"testbed", "delta", "arm2"} <= {x["robot"] for x in rows}
    assert any(x["name"] == "arm2-square" and x["robot"] == "arm2" for x in rows)


def test_a_still_of_an_arm2_log_and_its_ghost(arm2_logs, tmp_path, gl):
    from PIL import Image
    a, c = tmp_path / "a.png", tmp_path / "c.png"
    for args, png in ((["render", str(arm2_logs[0][0])], a),
                      (["render", "--compare", str(arm2_logs[0][0]), str(arm2_logs[1][0])], c)):
        r = subprocess.run([sys.executable, "-m", "pamtwin", *args, "-o", str(png), "--frame", "1.2", "--size",
                            "320x180"], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    ia, ic = (np.asarray(Image.open(x)).astype(float) for x in (a, c))
    assert ia.std() > 10 and np.abs(ia[40:] - ic[40:]).mean() > 0.3


def test_run_live_streams_the_arm2_and_the_delta(tmp_path):
    for name in ("arm2-square", "delta-pick-place"):
        out = tmp_path / f"{name}.mcap"
        r = subprocess.run([sys.executable, "-m", "pamtwin", "run", name, "--duration", "0.2", "--live", "--port", "0",
                            "--pace", "0", "-o", str(out), "-q"], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert "live: ws://127.0.0.1:" in r.stdout
        assert out.is_file()


def test_metrics_of_an_arm2_log_are_the_runs_own_per_joint_errors(arm2_logs):
    """pamtwin metrics reads each joint's error from the log's v2 topics; the run measured it from the twin."""
    (path, summary), _ = arm2_logs
    r = subprocess.run([sys.executable, "-m", "pamtwin", "metrics", str(path), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    for j, e in summary["joints"].items():
        assert m["joints"][j]["max_abs_error_deg"] == pytest.approx(e["max_abs_error_deg"], rel=1e-12)
        assert m["joints"][j]["rms_error_deg"] == pytest.approx(e["rms_error_deg"], rel=1e-9)
    assert set(m["muscles"]) == set(SPEC.muscles)
    assert all(0 < x["peak_pressure_bar_gauge"] < 6.5 for x in m["muscles"].values())
