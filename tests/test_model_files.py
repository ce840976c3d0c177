"""The model files: robot and scene, named defaults, the home keyframe, numbers that are the
parameter file's, and a package that ships them and every module."""
import pathlib
import tomllib

import mujoco
import numpy as np

import controllers
import pamtwin
from pamtwin import Twin, load_params
from pamtwin.params import DEFAULT_PARAMS, MODELS_DIR
from pamtwin.resources import data_path
from pamtwin.run.scenario import BUNDLED_DIR, bundled
from pamtwin.twin.core import DEFAULT_MODEL

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROBOT = MODELS_DIR / "testbed" / "testbed.xml"
P = load_params()
OBJ = mujoco.mjtObj


def _id(m, kind, name):
    i = mujoco.mj_name2id(m, kind, name)
    assert i >= 0, name
    return i


def test_scene_includes_the_robot_and_adds_the_world():
    robot = mujoco.MjModel.from_xml_path(str(ROBOT))
    scene = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL))
    assert DEFAULT_MODEL.name == "scene.xml" and DEFAULT_MODEL.parent == ROBOT.parent
    cams = lambda m: {mujoco.mj_id2name(m, OBJ.mjOBJ_CAMERA, i) for i in range(m.ncam)}  # noqa: E731
    assert cams(robot) == {"track"} and cams(scene) == {"front", "side", "track"}
    assert mujoco.mj_name2id(robot, OBJ.mjOBJ_GEOM, "floor") == -1 and scene.nlight == 2
    for n in ("nq", "nv", "nu", "na", "nbody", "njnt", "ntendon", "nsensor", "nsite", "nkey"):
        assert getattr(robot, n) == getattr(scene, n), n
    np.testing.assert_array_equal(robot.body_mass, scene.body_mass)


def test_named_defaults_carry_the_shared_settings():
    spec = mujoco.MjSpec.from_file(str(ROBOT))
    for name in ("pam_arm", "frame", "aluminium", "hinge", "pam", "muscle"):
        assert spec.find_default(name) is not None, name
    assert all(a.classname.name == "pam" for a in spec.actuators)
    assert spec.joint("hinge").classname.name == "hinge"
    m = spec.compile()
    assert list(m.jnt_solref[0]) == [0.002, 1.0]
    assert list(m.jnt_axis[0]) == [0.0, -1.0, 0.0]
    assert not np.any(m.geom_contype) and not np.any(m.geom_conaffinity)


def test_home_keyframe_is_level_with_the_valves_closed():
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL))
    d = mujoco.MjData(m)
    d.qpos[:] = 0.3
    mujoco.mj_resetDataKeyframe(m, d, _id(m, OBJ.mjOBJ_KEY, "home"))
    assert list(d.qpos) == [0.0] and list(d.ctrl) == [P.valve.closed_voltage_v] * 2
    # the twin compiles its own activations (one or two per muscle): the keyframe leaves them free
    assert Twin(overrides={"line.tube_length_m": 10.0}).model.nkey == 1


def test_robot_numbers_are_the_parameter_files():
    """testbed.xml holds what Twin writes from the bench profile, to the digits written."""
    raw = mujoco.MjModel.from_xml_path(str(ROBOT))
    tw = Twin()
    m = tw.model
    close = dict(rtol=0, atol=1e-9)
    arm = _id(m, OBJ.mjOBJ_BODY, "arm")
    assert raw.body_mass[arm] == m.body_mass[arm] == P.arm.arm_mass_kg + P.arm.pulley_mass_kg
    np.testing.assert_allclose(raw.body_ipos[arm], m.body_ipos[arm], **close)
    np.testing.assert_allclose(raw.body_inertia[arm], m.body_inertia[arm], **close)
    for name in ("payload",):
        b = _id(m, OBJ.mjOBJ_BODY, name)
        np.testing.assert_allclose(raw.body_pos[b], m.body_pos[b], **close)
    for i in range(m.nsite):
        np.testing.assert_allclose(raw.site_pos[i], m.site_pos[i], **close,
                                   err_msg=mujoco.mj_id2name(m, OBJ.mjOBJ_SITE, i))
    for i in range(m.ngeom):
        g = mujoco.mj_id2name(m, OBJ.mjOBJ_GEOM, i)
        j = mujoco.mj_name2id(raw, OBJ.mjOBJ_GEOM, g)
        if j >= 0:
            np.testing.assert_allclose(raw.geom_size[j], m.geom_size[i], **close, err_msg=g)
            np.testing.assert_allclose(raw.geom_pos[j], m.geom_pos[i], **close, err_msg=g)
    np.testing.assert_allclose(raw.jnt_range, m.jnt_range, **close)
    assert raw.jnt_range[0, 1] == P.arm.angle_limit_rad
    assert (raw.dof_damping[0], raw.dof_frictionloss[0]) == (m.dof_damping[0], m.dof_frictionloss[0])
    assert list(raw.opt.gravity) == list(m.opt.gravity) and raw.opt.timestep == m.opt.timestep
    assert raw.opt.integrator == m.opt.integrator


def test_data_files_are_found_as_package_resources():
    assert DEFAULT_PARAMS == data_path("models", "testbed", "params", "bench.yaml") and DEFAULT_PARAMS.is_file()
    assert BUNDLED_DIR == data_path("models", "testbed", "scenarios") and "square-4bar" in bundled()
    assert (data_path("campaigns") / "robustness.yaml").is_file()
    installed = pathlib.Path(pamtwin.__file__).parent / "models"
    assert MODELS_DIR == (installed if installed.is_dir() else ROOT / "models")


def test_pyproject_ships_every_package_and_data_file():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    dirs = cfg.get("package-dir", {})
    listed = set(cfg["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for top in ("pamtwin", "controllers")
             for p in (ROOT / top).rglob("__init__.py")}
    assert found <= listed and listed - found == {"pamtwin.models"}
    assert dirs == {"pamtwin.models": "models"}
    data = cfg["package-data"]

    def shipped(pkg, folder):
        return {f for pat in data.get(pkg, ()) for f in (ROOT / folder).glob(pat)}
    assert shipped("pamtwin.models", "models") == {f for f in (ROOT / "models").rglob("*") if f.is_file()}
    assert not data.get("pamtwin")
    assert shipped("pamtwin.campaigns", "pamtwin/campaigns") == set((ROOT / "pamtwin" / "campaigns").glob("*.yaml"))


def test_controllers_come_from_the_same_tree_as_pamtwin():
    """``controllers`` is a top-level name (pyproject.toml says why): make sure it is this project's."""
    here = pathlib.Path(pamtwin.__file__).resolve().parents[1]
    assert pathlib.Path(controllers.__file__).resolve().parent.parent == here
    assert hasattr(controllers, "synthesize_hinf") and hasattr(controllers, "PressureLoop")


def test_models_readme_names_every_model_file():
    from pamtwin.robot import robots
    index = (MODELS_DIR / "README.md").read_text()
    for name, spec in robots().items():
        assert f"`{name}/`" in index, name
        text = (spec.folder / "README.md").read_text()
        for f in spec.folder.rglob("*"):
            if f.suffix in (".xml", ".yaml") and f.parent.name != "scenarios":
                assert f"`{f.relative_to(spec.folder).as_posix()}`" in text, f"{name}: {f.name}"