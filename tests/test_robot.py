"""Robot descriptions (``models/<robot>/robot.yaml``, :mod:`pamtwin.robot`): loaded, checked, the one source of paths."""
import pathlib
import shutil

import mujoco
import numpy as np
import pytest

from pamtwin.robots.delta.params import DELTA_MODEL, DELTA_PARAMS
from pamtwin.errors import ParameterError
from pamtwin.params import DEFAULT_PARAMS, PROFILES
from pamtwin.robot import load_robot, robot_of_scenario, robots
from pamtwin.run.scenario import bundled as bundled_testbed
from pamtwin.robots.delta.scenario import bundled as bundled_delta
from pamtwin.twin.core import DEFAULT_MODEL


def test_every_robot_folder_loads_and_its_names_are_in_its_model():
    found = robots()
    assert {"testbed", "delta"} <= set(found)
    for name, spec in found.items():
        m = mujoco.MjModel.from_xml_path(str(spec.scene_path))
        ix = spec.indices(m)
        assert len(ix.joint_ids) == len(spec.joints) and len(ix.actuator_ids) == len(spec.muscles)
        for j, pair in spec.pairs.items():
            assert spec.muscles[pair.a].side == "a" and spec.muscles[pair.b].side == "b"
        for m_name, ms in spec.muscles.items():
            if ms.sensor:
                assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, ms.sensor) >= 0, (name, ms.sensor)
        for j, js in spec.joints.items():
            assert js.encoder is None or mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, js.encoder) >= 0
        for f in spec.frames:
            assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f) >= 0, (name, f)


def test_the_stages_paths_are_the_descriptions():
    tb, de = load_robot("testbed"), load_robot("delta")
    assert DEFAULT_PARAMS == tb.profile_path() == PROFILES["bench"] and PROFILES["ideal"] == tb.profile_path("ideal")
    assert DEFAULT_MODEL == tb.scene_path and DELTA_MODEL == de.scene_path and DELTA_PARAMS == de.profile_path()
    assert set(tb.bundled()) == set(bundled_testbed()) and set(de.bundled()) == set(bundled_delta())
    assert robot_of_scenario("square-4bar") is tb and robot_of_scenario("delta-pick-place") is de
    assert robot_of_scenario("no-such-scenario") is None


def test_a_wrong_description_is_one_line_naming_the_key(tmp_path):
    folder = tmp_path / "testbed2"
    shutil.copytree(load_robot("testbed").folder, folder)
    text = (folder / "robot.yaml").read_text()
    cases = [(text.replace("muscle_2: {joint: hinge, side: b", "muscle_2: {joint: elbow, side: b"),
              "muscles.muscle_2.joint = 'elbow'"),
             (text.replace("hinge: {a: muscle_1, b: muscle_2", "hinge: {a: muscle_2, b: muscle_1"), "pairs.hinge.a"),
             (text.replace("side: a,", "side: left,"), "muscles.muscle_1.side = 'left'"),
             (text.replace("default_profile: bench", "default_profile: wet"), "default_profile = 'wet'"),
             (text.replace("scene: scene.xml", "scene: nowhere.xml"), "nowhere.xml: no such file"),
             (text + "\nhooks: {fly: a.b:c}\n", "hooks.fly: not a stage's question; allowed: nominal_model"),
             (text + "\nhooks: {prepare: pamtwin.robots.delta}\n", "hooks.prepare = 'pamtwin.robots.delta': must be module:name")]
    for i, (bad, expected) in enumerate(cases):
        f = tmp_path / f"r{i}"
        shutil.copytree(folder, f)
        (f / "robot.yaml").write_text(bad)
        with pytest.raises(ParameterError) as e:
            load_robot(f)
        assert expected in str(e.value) and "\n" not in str(e.value)
    assert load_robot(folder).name == "testbed2"          # the copy itself is a robot
    from pamtwin.errors import ScenarioError
    from pamtwin.robot.driver import own_stage
    import dataclasses
    spec = load_robot(folder)
    assert own_stage(spec, "prepare") is None             # a hook the robot does not name: the generic stage
    for target, said in (("pamtwin.nowhere:f", "no module 'pamtwin.nowhere'"),
                         ("pamtwin.robots.delta.drivers:nothing", "pamtwin.robots.delta.drivers has no 'nothing'")):
        with pytest.raises(ScenarioError, match=said):
            own_stage(dataclasses.replace(spec, hooks={"prepare": target}), "prepare")
    from pamtwin.robots.delta.drivers import prepare_delta
    assert own_stage(load_robot("delta"), "prepare") is prepare_delta
    with pytest.raises(ParameterError, match="--profile wet: robot testbed has the profiles bench, ideal"):
        load_robot("testbed").profile_path("wet")
    with pytest.raises(ParameterError, match="robot 'tesbed': not a robot.*did you mean 'testbed'"):
        load_robot("tesbed")


def test_a_missing_name_in_the_model_is_an_error():
    spec = load_robot("delta")
    m = mujoco.MjModel.from_xml_path(str(load_robot("testbed").scene_path))
    with pytest.raises(ParameterError, match="robot delta: joint 'axis_1' is not in its model"):
        spec.indices(m)


def test_the_general_stages_read_the_description_not_a_testbed_flag():
    """Which 3D view a log gets is the description's (``view``); no stage outside the twin asks is_testbed."""
    import pamtwin
    root = pathlib.Path(pamtwin.__file__).parent
    users = sorted(str(p.relative_to(root)) for p in root.rglob("*.py")
                   if "is_testbed" in p.read_text() and p.parent.name != "twin")
    assert users == ["batch/core.py"]     # a batch member mirrors the twin's attributes for its borrowed methods
    assert load_robot("testbed").view == "hinge" and load_robot("delta").view == "bodies"


def test_the_twins_lifecycle_is_written_once():
    """Every stage builds its twin in pamtwin.run.session (session() for a scenario, open_twin for a stage that
    resets it itself); only the twin classes themselves and the benchmarks construct one elsewhere.  Log renders
    (the Delta's too, posed by its closed chains) and ``play`` pose a model without physics."""
    import ast
    import pamtwin
    root = pathlib.Path(pamtwin.__file__).parent
    allowed = {"run/session.py", "robots/delta/twin.py", "robot/twin.py", "cli/bench.py"}
    builders = {"Twin", "DeltaTwin", "RobotTwin"}
    found = {}
    for p in root.rglob("*.py"):
        rel = p.relative_to(root).as_posix()
        if rel.startswith("twin/"):
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in builders:
                found.setdefault(rel, 0)
                found[rel] += 1
    assert set(found) <= allowed, {k: v for k, v in found.items() if k not in allowed}
    # the testbed's, open_twin's, open_robot_twin's (a robot's own twin class, the Delta's, is its code's
    # twin_class, built there too)
    assert found.get("run/session.py") == 3


def test_the_robot_bench_times_every_robot_by_its_own_stage():
    """``pamtwin bench``'s robot rows (pamtwin.robot.bench): keys named by the robot, each figure a measurement
    (positive and finite), the ratios consistent with the times they divide; the report names the robot."""
    import math
    from pamtwin.robot.bench import measure_robot, report_robot
    for scenario, robot in (("arm2-square", "arm2"), ("delta-pick-place", "delta")):
        r = measure_robot(scenario, 0.02)
        assert r["robot"] == robot and r["scenario"] == scenario
        g = {k[len(robot) + 1:]: v for k, v in r.items() if k.startswith(robot + "_")}
        assert all(math.isfinite(v) and v > 0 for v in g.values()), g
        assert g["ratio_twin_mj_step_to_bare"] == pytest.approx(g["twin_mj_step_us"] / g["bare_mj_step_us"])
        assert g["ratio_closed_loop_logged_to_bare"] == pytest.approx(
            g["closed_loop_logged_us_per_physics_step"] / g["bare_mj_step_us"])
        assert f"{robot} twin" in report_robot(r)


def test_payload_inertia_is_the_description_s_solid():
    """A payload's inertia is that of the solid its robot.yaml names: the Delta's 4 cm cube (m a^2 / 6), the
    2-DOF arm's default sphere of 3 cm (2 m r^2 / 5)."""
    from pamtwin.robot.setup import load_setup
    from pamtwin.robot.twin import RobotTwin
    from pamtwin.robots.delta.twin import DeltaTwin
    delta, arm = load_robot("delta"), load_robot("arm2")
    assert (delta.payload_shape, delta.payload_size_m) == ("cube", 0.02) and arm.payload_shape == "sphere"
    with DeltaTwin() as tw:
        tw.set_payload(0.5)
        body = tw.model.body("payload").id
        np.testing.assert_allclose(tw.model.body_inertia[body], [0.5 * 0.04 ** 2 / 6] * 3, rtol=1e-12)
    with RobotTwin(load_setup(arm)) as tw:
        tw.set_payload(2.0)
        body = tw.model.body(arm.payload_body).id
        np.testing.assert_allclose(tw.model.body_inertia[body], [0.4 * 2.0 * 0.03 ** 2] * 3, rtol=1e-12)
        assert tw.model.body_mass[body] == 2.0
