"""The MJCF model: structure, tendon geometry, and clean stepping (on the ideal profile: rigid attachments,
so a muscle's length is its tendon path; the bench's elastic attachment is tests/test_bench_physics.py's)."""
import math

import mujoco
import numpy as np

from pamtwin import Twin, load_params
from pamtwin.params import PROFILES
from pamtwin.twin.core import DEFAULT_MODEL

P = load_params(PROFILES["ideal"])


def test_model_structure_is_pinned():
    tw = Twin(P)
    m = tw.model
    assert (m.nq, m.nv, m.nu, m.na, m.ntendon) == (1, 1, 2, 2, 2)
    bench = Twin().model    # the bench adds the joint's LuGre actuator and 5 states per muscle (test_bench_physics)
    assert (bench.nu, bench.na) == (3, 2 * 6 + 1)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(m.nsensor)]
    assert names == ["angle", "velocity", "muscle_1_length", "muscle_2_length", "muscle_1_force", "muscle_2_force",
                     "muscle_1_pressure", "muscle_2_pressure"]
    cams = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(m.ncam)]
    assert set(cams) == {"front", "side", "track"}
    for body in ("base", "arm", "payload"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body) >= 0
    assert m.geom_size[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "pulley")][0] == P.arm.pulley_radius_m


def test_plain_mujoco_loads_the_file():
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL))
    assert m.nu == 2


def test_tendon_lengths_are_s0_minus_plus_R_alpha_over_the_range():
    for overrides in ({}, {"arm.pulley_radius_m": 0.04, "arm.length_at_zero_m": 0.42}):
        tw = Twin(P, overrides=overrides)
        a = tw.params.arm
        for alpha in np.linspace(-a.angle_limit_rad, a.angle_limit_rad, 41):
            tw.reset(angle_rad=float(alpha), pressures_pa=[2e5, 2e5])
            s1, s2 = tw.lengths_m()
            assert abs(s1 - (a.length_at_zero_m - a.pulley_radius_m * alpha)) < 1e-9
            assert abs(s2 - (a.length_at_zero_m + a.pulley_radius_m * alpha)) < 1e-9
            # moment arms: dL/dalpha = -R, +R
            np.testing.assert_allclose(tw.data.actuator_moment[:, 0] if tw.data.actuator_moment.ndim == 2 else
                                       tw.data.actuator_moment[:2], [-a.pulley_radius_m, a.pulley_radius_m], atol=1e-9)


def test_random_controls_step_without_warnings():
    tw = Twin(P)
    rng = np.random.default_rng(1)
    tw.reset(pressures_pa=[3e5, 3e5])
    for k in range(3000):
        if k % 50 == 0:
            u = rng.uniform(0, 10, 2)
        tw.step(u)
    assert all(w.number == 0 for w in tw.data.warning)
    assert abs(tw.angle_rad) <= P.arm.angle_limit_rad + math.radians(1)


def test_muscle_force_sensor_matches_force_law():
    tw = Twin(P)
    tw.reset(angle_rad=0.2, pressures_pa=[5e5, 2e5])
    sens = tw.sensors()
    g = lambda s: sum(c * s ** i for i, c in enumerate(P.muscle.force_coeffs))  # noqa: E731
    s1 = P.arm.length_at_zero_m - P.arm.pulley_radius_m * 0.2
    assert -sens["muscle_1_force"] == pytest_approx((5e5 - P.gas.atmospheric_pa) * g(s1))
    assert sens["muscle_1_pressure"] == pytest_approx(5e5)
    assert sens["muscle_1_length"] == pytest_approx(s1, 1e-12)


def pytest_approx(x, rel=1e-9):
    import pytest
    return pytest.approx(x, rel=rel)
