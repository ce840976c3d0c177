"""`pamtwin fit` of a robot's log (pamtwin.robot.fit): a twin log of the 2-DOF arm (and of the Delta) run with a
perturbed valve, fitted from the nominal profile; the fitted parameter file runs and replays; the testbed's arm
groups are refused in one line."""
import json
import pathlib

import numpy as np
import pytest

from pamtwin.cli.main import main
from pamtwin.log import read_log
from pamtwin.log.robot import read_robot
from pamtwin.robot import load_robot
from pamtwin.robot.fit import fit_robot_log, physics_path_of
from pamtwin.robot.replay import robot_setup
from pamtwin.robot.run import load_robot_scenario, run_robot_scenario

KEY = "valve.sonic_conductance_m3_s_pa"
SCALE = 1.3


def _nominal(robot):
    spec = load_robot(robot)
    return spec, robot_setup(spec).params.valve.sonic_conductance_m3_s_pa


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """0.4 s of arm2-square and 0.3 s of delta-pick-place, each run with its valves' conductance 1.3 x the
    default profile's."""
    d = tmp_path_factory.mktemp("robot_fit")
    out = {}
    for robot, source, dur in (("arm2", "arm2-square", 0.4), ("delta", "delta-pick-place", 0.3)):
        _, c0 = _nominal(robot)
        out[robot] = d / f"{robot}.mcap"
        sc = load_robot_scenario(source, sets=[f"params.{KEY}={SCALE * c0!r}"], duration_s=dur)
        run_robot_scenario(sc, out[robot], progress=False)
    return out


def _fit_json(capsys, argv):
    assert main([str(a) for a in argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_valve_fit_of_the_arm_recovers_the_conductance(logs, tmp_path, capsys):
    spec, c0 = _nominal("arm2")
    profile = spec.profile_path("ideal")
    before = profile.read_bytes()
    out = tmp_path / "fitted.yaml"
    res = _fit_json(capsys, ["fit", logs["arm2"], "--fit", "valve", "-o", out, "--profile", "ideal", "-q", "--json"])
    par = {p["name"]: p for p in res["parameters"]}
    true = SCALE * c0
    assert par[KEY]["base"] == c0                       # started from the profile, not the log's recorded value
    assert res["left_out_overrides"] == {KEY: true}
    assert abs(par[KEY]["value"] - true) / true < 0.02
    assert res["cost_after"] < 1e-4 * res["cost_before"]
    assert set(res["signals_fitted"]) == ({f"{j}.q" for j in spec.joints} | {f"{m}.p" for m in spec.muscles})
    assert all(res["after"][k]["fit_pct"] > res["before"][k]["fit_pct"] for k in res["after"])
    assert profile.read_bytes() == before               # the input is not touched
    # the output: a robot parameter file and its physics file beside it, the fitted value set there
    phys = physics_path_of(out)
    assert phys.is_file() and phys.parent == out.parent
    fitted = robot_setup(spec, out).params
    assert fitted.valve.sonic_conductance_m3_s_pa == pytest.approx(par[KEY]["value"], rel=1e-12)
    assert fitted.valve.critical_pressure_ratio == pytest.approx(par["valve.critical_pressure_ratio"]["value"],
                                                                 rel=1e-12)
    # it runs the robot's scenario, and replays the log (without the log's recorded conductance: --set it back
    # to the fitted one) as closely as the fit's residuals
    assert main(["run", "arm2-square", "--params", str(out), "--duration", "0.1", "-o", str(tmp_path / "r.mcap"),
                 "-q"]) == 0
    rep = tmp_path / "rep.mcap"
    assert main(["replay", str(logs["arm2"]), "--mode", "open", "--params", str(out), "-o", str(rep), "-q",
                 "--set", f"{KEY}={fitted.valve.sonic_conductance_m3_s_pa!r}"]) == 0
    ra, rb = read_robot(read_log(logs["arm2"])), read_robot(read_log(rep))
    q = max(float(np.max(np.abs(ra.joints[j]["q_rad"] - rb.joints[j]["q_rad"]))) for j in spec.joints)
    assert q < 1e-6


def test_text_output_names_start_fitted_value_bounds_and_cost(logs, tmp_path, capsys):
    out = tmp_path / "f.yaml"
    assert main(["fit", str(logs["arm2"]), "--fit", KEY, "-o", str(out), "--profile", "ideal", "-q",
                 "--max-nfev", "3"]) == 0
    text = capsys.readouterr().out
    line = next(ln for ln in text.splitlines() if ln.strip().startswith(KEY))
    assert "->" in line and "bounds [" in line
    assert "cost " in text and "shoulder.q" in text and "elbow_b.p" in text


def test_delta_valve_fit(logs):
    spec, c0 = _nominal("delta")
    res = fit_robot_log(read_log(logs["delta"]), KEY, max_nfev=20)
    (par,) = res.parameters
    assert abs(par["value"] - SCALE * c0) / (SCALE * c0) < 0.02
    assert res.cost_after < 1e-4 * res.cost_before
    assert {f"{j}.q" for j in spec.joints} <= set(res.signals_fitted)


@pytest.mark.parametrize("group", ["inertia", "friction", "joint", "force_poly", "arm.arm_inertia_kg_m2", "valv"])
def test_testbed_only_groups_are_refused(logs, tmp_path, capsys, group, refused):
    out = tmp_path / "x.yaml"
    line = refused(["fit", logs["arm2"], "--fit", f"valve,{group}", "-o", out, "-q"], f"--fit {group}:")
    assert "robot arm2 fits valve, force" in line and "inertia" not in line.split("fits", 1)[1]
    assert not out.exists() and not physics_path_of(out).exists()


def test_fit_options_of_a_testbed_recording_are_refused(logs, tmp_path, capsys, refused):
    out = tmp_path / "x.yaml"
    refused(["fit", logs["arm2"], "--fit", "valve", "-o", out, "-q", "--holdout"], "--holdout: not for")
    refused(["fit", logs["arm2"], "--fit", "valve", "-o", out, "-q", "--params",
                      pathlib.Path(__file__).resolve().parents[1] / "models/testbed/params/bench.yaml"],
             "not a robot's parameter file")
    assert not out.exists()


def test_offset_fit_writes_each_muscle_entry_into_the_robot_file(logs, tmp_path, capsys):
    """A muscle's entry is the robot file's (its ``muscles``), the valve's the physics file's; both load back."""
    import yaml
    spec, _ = _nominal("arm2")
    out = tmp_path / "o.yaml"
    res = _fit_json(capsys, ["fit", logs["arm2"], "--fit", "offset,valve.sonic_conductance_m3_s_pa", "-o", out,
                             "--profile", "ideal", "-q", "--json", "--max-nfev", "2"])
    names = [p["name"] for p in res["parameters"]]
    assert names == [f"muscles.{m}.length_offset_m" for m in spec.muscles] + [KEY]
    raw, phys = yaml.safe_load(out.read_text()), yaml.safe_load(physics_path_of(out).read_text())
    loaded = robot_setup(spec, out).params
    for p in res["parameters"][:-1]:
        m = p["name"].split(".")[1]
        assert raw["muscles"][m]["length_offset_m"]["value"] == p["value"] == loaded.muscles[m].length_offset_m
        assert p["unit"] == "m"
    assert phys["valve"]["sonic_conductance_m3_s_pa"]["value"] == res["parameters"][-1]["value"]
    assert raw["physics_file"] == physics_path_of(out).name


def test_the_output_never_replaces_an_input_or_a_file_fit_did_not_write(logs, tmp_path, capsys, refused):
    """-o must be YAML; neither of its two files may be an input of the fit (the base's physics file too) or
    an existing file of another kind; a file an earlier fit wrote is replaced."""
    log = tmp_path / "kept.mcap"
    log.write_bytes(pathlib.Path(logs["arm2"]).read_bytes())
    refused(["fit", logs["arm2"], "--fit", "valve", "-o", log, "-q"], "is YAML")
    assert log.read_bytes() == pathlib.Path(logs["arm2"]).read_bytes()
    other = tmp_path / "notes.yaml"
    other.write_text("mine: 1\n")
    refused(["fit", logs["arm2"], "--fit", "valve", "-o", other, "-q"], "is not a file `pamtwin fit` wrote")
    assert other.read_text() == "mine: 1\n"
    first = tmp_path / "first.yaml"
    assert main(["fit", str(logs["arm2"]), "--fit", "valve", "-o", str(first), "--max-nfev", "1", "-q"]) == 0
    assert main(["fit", str(logs["arm2"]), "--fit", "valve", "-o", str(first), "--max-nfev", "1", "-q"]) == 0
    # a base whose physics file is where the new fit would write its own
    base = tmp_path / "base.yaml"
    base.write_text(first.read_text().replace("physics_file: first.physics.yaml", "physics_file: out.physics.yaml"))
    (tmp_path / "out.physics.yaml").write_text(physics_path_of(first).read_text())
    before = (tmp_path / "out.physics.yaml").read_text()
    capsys.readouterr()
    refused(["fit", logs["arm2"], "--fit", "valve", "-o", tmp_path / "out.yaml", "--params", base,
                      "--max-nfev", "1", "-q"], "an input of this fit")
    assert (tmp_path / "out.physics.yaml").read_text() == before and not (tmp_path / "out.yaml").exists()
