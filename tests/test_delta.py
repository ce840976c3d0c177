"""The PAM Delta: model, kinematics against MuJoCo, the Delta twin, the nominal dynamics, control, logs, metrics."""
import math

import mujoco
import numpy as np
import pytest

from pamtwin.delta import kinematics as kin
from pamtwin.delta.mjcf import robot_xml
from pamtwin.delta.params import DELTA_MODEL, DELTA_ROBOT, muscle_names, load_delta
from pamtwin.errors import ParameterError

SETUP = load_delta()
G = SETUP.delta.kinematics()
MID = np.array([SETUP.delta.axis(k).mid_angle_rad for k in range(3)])
LIM = np.array([SETUP.delta.axis(k).angle_limit_rad for k in range(3)])


@pytest.fixture(scope="module")
def delta():
    from pamtwin.delta.twin import DeltaTwin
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
        assert delta.constraint_violation_m() < 1e-5
        np.testing.assert_allclose(d.site_xpos[site] - delta.base_pos, p, atol=1e-5)
        # and the rods are the forearm's length in MuJoCo's geometry
        for k in range(3):
            for j in "ab":
                a = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"rod_{k + 1}_{j}_end")]
                b = d.xpos[m.body(f"rod_{k + 1}_{j}").id]
                assert np.linalg.norm(a - b) == pytest.approx(G.forearm_m, abs=1e-12)


def test_bad_parameters_are_one_line_errors(tmp_path):
    with pytest.raises(ParameterError, match=r"delta.geometry.forearm_m = -1.0: must be > 0"):
        load_delta(overrides={"delta.geometry.forearm_m": -1.0})
    with pytest.raises(ParameterError, match=r"angle_limit_rad = 1.2: muscle lengths"):
        load_delta(overrides={"delta.axes.axis_2.angle_limit_rad": 1.2, "arm.angle_limit_rad": 0.84})
