"""`pamtwin replay` of a robot's log (the Delta's, the 2-DOF arm's) on that robot's twin, and the stages that are the
testbed's only (calibrate, replay --mode closed, fit's arm groups) refusing a robot's log or parameter file in one
line."""
import json
import pathlib

import numpy as np
import pytest

from pamtwin.analysis.compare import compare_logs
from pamtwin.analysis.replay import replay
from pamtwin.cli.main import main
from pamtwin.errors import ReplayError
from pamtwin.log import read_log
from pamtwin.log.robot import read_robot
from pamtwin.robot import load_robot
from pamtwin.robot.run import load_robot_scenario, run_robot_scenario

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: A replay starts from the recording's first sample, whose pressures are the twin's gas contents read back as
#: pressures: one rounding (an ulp, ~1e-10 Pa of 4e5) from the state the run set.  Re-set, they give gas
#: contents an ulp away, which the open-loop dynamics carry to ~1e-13 rad and ~1e-7 Pa in 0.3 s (the Delta;
#: the 2-DOF arm's happen to round back exactly).  Everything else is the run's own: the valve commands
#: (the log samples once per control period, so the hold is the run's), the payload, the twin's control
#: period.  The tolerances leave three decades above that rounding; a replay that misses by a sample's hold
#: or a muscle misses by 1e-4 rad and 100 Pa at once.
Q_TOL_RAD = 1e-9
P_TOL_PA = 1e-3

OPEN_DELTA = """name: delta-open
robot: delta
kind: open-loop
duration_s: 0.3
trajectory: {type: hold, hold_s: 0.3}
valves:
  - {type: steps, times_s: [0.0, 0.1], values: [5.0, 5.6]}
  - {type: steps, times_s: [0.0, 0.1], values: [5.0, 4.4]}
  - {type: constant, value: 5.0}
  - {type: constant, value: 5.0}
  - {type: steps, times_s: [0.0, 0.15], values: [5.0, 4.6]}
  - {type: constant, value: 5.0}
"""


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A closed-loop log of the Delta and of the 2-DOF arm, and an open-loop one of the Delta (0.3 s each)."""
    d = tmp_path_factory.mktemp("robot_logs")
    (d / "delta-open.yaml").write_text(OPEN_DELTA)
    out = {}
    for key, source in (("delta", "delta-pick-place"), ("arm2", "arm2-square"),
                        ("delta-open", str(d / "delta-open.yaml"))):
        out[key] = d / f"{key}.mcap"
        run_robot_scenario(load_robot_scenario(source, duration_s=0.3), out[key], progress=False)
    return out


def _max_errors(a, b):
    ra, rb = read_robot(read_log(a) if not hasattr(a, "extra") else a), read_robot(read_log(b))
    assert set(ra.joints) == set(rb.joints) and set(ra.muscles) == set(rb.muscles)
    q = max(float(np.max(np.abs(ra.joints[j]["q_rad"] - rb.joints[j]["q_rad"]))) for j in ra.joints)
    p = max(float(np.max(np.abs(ra.muscles[m]["p_pa"] - rb.muscles[m]["p_pa"]))) for m in ra.muscles)
    return q, p


@pytest.mark.parametrize("key", ["delta", "arm2", "delta-open"])
def test_open_replay_of_a_twin_log_reproduces_it(logs, tmp_path, key):
    out = tmp_path / "r.mcap"
    res = replay(logs[key], "open", out=out, progress=False)
    rec, rep = read_log(logs[key]), read_log(out)
    assert res["robot"] == rec.json_meta("robot")["name"] and res["samples"] == len(rec)
    assert rep.json_meta("robot")["name"] == res["robot"] and rep.status == "complete"
    np.testing.assert_array_equal(rep.signals["t_s"], rec.signals["t_s"])
    q, p = _max_errors(rec, out)
    assert q < Q_TOL_RAD and p < P_TOL_PA, (q, p)
    # the 3D view travels with it
    assert {"/tf", "/scene"} <= set(rep.extra)


@pytest.mark.parametrize("key", ["delta", "arm2"])
def test_zeroed_valve_commands_do_not_match(logs, tmp_path, key):
    """The same replay from a recording whose valve commands are mutated (all valves emptying): far off."""
    log = read_log(logs[key])
    for topic, rows in log.extra.items():
        if topic.startswith("/pam/muscle/"):
            for r in rows:
                r["u_v"] = 0.0
    out = tmp_path / "z.mcap"
    replay(log, "open", out=out, progress=False)
    q, p = _max_errors(logs[key], out)
    assert q > 1e3 * Q_TOL_RAD and p > 1e3 * P_TOL_PA, (q, p)


def test_compare_reports_every_joint_and_muscle(logs, tmp_path):
    out = tmp_path / "r.mcap"
    replay(logs["delta"], "open", out=out, progress=False)
    res = compare_logs(read_log(logs["delta"]), read_log(out))
    spec = load_robot("delta")
    names = set(res.to_json()["signals"])
    wanted = {f"{j}.q" for j in spec.joints} | {f"{m}.{f}" for m in spec.muscles for f in ("p", "u")}
    assert wanted <= names
    assert res.passed


def test_pressure_replay_follows_the_recorded_pressures(logs, tmp_path):
    """Valves bypassed: every muscle follows its recorded pressure through the twin's first-order source (a lag
    of a few ms), so the angles are close and no valve command is written."""
    out = tmp_path / "p.mcap"
    replay(logs["arm2"], "pressure", out=out, progress=False)
    rep = read_robot(read_log(out))
    assert all(np.isnan(m["u_v"]).all() for m in rep.muscles.values())
    rec = read_robot(read_log(logs["arm2"]))
    for j in rec.joints:
        swing = np.ptp(rec.joints[j]["q_rad"])
        err = np.max(np.abs(rec.joints[j]["q_rad"] - rep.joints[j]["q_rad"]))
        assert err < 0.2 * swing, (j, err, swing)


def test_the_profile_a_log_ran_on_is_found(tmp_path):
    """A run on the robot's bench profile (not its default) replays on that profile without --params."""
    log = tmp_path / "b.mcap"
    run_robot_scenario(load_robot_scenario("arm2-square", duration_s=0.1), log,
                       params=load_robot("arm2").profile_path("bench"), progress=False)
    out = tmp_path / "r.mcap"
    replay(log, "open", out=out, progress=False)
    q, p = _max_errors(log, out)
    assert q < Q_TOL_RAD and p < P_TOL_PA
    assert read_log(out).json_meta("scenario")["params_file"].endswith("bench.yaml")


def test_parameters_of_no_profile_are_refused(logs):
    log = read_log(logs["arm2"])
    params = json.loads(log.metadata["pamtwin"]["params"])
    params["valve"]["supply_pa"] *= 1.01
    log.metadata["pamtwin"]["params"] = json.dumps(params)
    with pytest.raises(ReplayError, match="none of robot arm2's profiles"):
        replay(log, "open", progress=False)


def test_replay_closed_on_a_robot_log_is_refused(logs, tmp_path, capsys, refused):
    out = tmp_path / "c.mcap"
    line = refused(["replay", logs["delta"], "--mode", "closed", "-o", out, "-q"], "--mode closed")
    assert "open, pressure" in line and not out.exists()


def test_replay_window_and_testbed_params_on_a_robot_log_are_refused(logs, tmp_path, capsys, refused):
    out = tmp_path / "w.mcap"
    refused(["replay", logs["arm2"], "--mode", "open", "-o", out, "--window", "0:0.1", "-q"], "--window")
    refused(["replay", logs["arm2"], "--mode", "open", "-o", out, "-q", "--params",
                      ROOT / "models/testbed/params/bench.yaml"], "not a robot's parameter file")
    assert not out.exists()


def test_replay_cli_writes_a_log_compare_passes(logs, tmp_path, capsys):
    out = tmp_path / "r.mcap"
    assert main(["replay", str(logs["arm2"]), "--mode", "open", "-o", str(out), "-q", "--profile", "ideal"]) == 0
    capsys.readouterr()
    assert main(["compare", str(logs["arm2"]), str(out), "--tolerance", "all=fit>99.99"]) == 0
    text = capsys.readouterr().out
    assert all(f"{j}.q" in text for j in load_robot("arm2").joints)


def test_fit_of_the_testbeds_arm_on_a_robot_log_is_refused(logs, tmp_path, capsys, refused):
    out = tmp_path / "fit.yaml"
    line = refused(["fit", logs["delta"], "--fit", "valve,friction", "-o", out, "-q"],
                    "--fit friction: fits the testbed's arm, not a robot's")
    assert "valve" in line and not out.exists()


@pytest.mark.parametrize("robot", ["delta", "arm2"])
def test_calibrate_refuses_a_robot_parameter_file(robot, capsys, refused):
    for f in sorted((ROOT / "models" / robot / "params").glob("*.yaml")):
        line = refused(["calibrate", "--params", f, "--no-fit"], "a robot's parameter file")
        assert "calibrate fits the testbed to the paper's claims" in line


def test_a_robot_parameter_file_is_refused_where_the_testbeds_is_read(tmp_path, capsys, refused):
    refused(["run", "open-loop-steps", "-o", tmp_path / "x.mcap", "--duration", "0.01", "-q", "--params",
                      ROOT / "models/delta/params/ideal.yaml"], "a robot's parameter file")


def test_a_carried_part_is_picked_and_placed_as_recorded(tmp_path):
    """The fast pick-and-place carries its part: the payload changes within 1.2 s, and the replay changes it at
    the same control periods (the angles then match as tightly as without a part)."""
    log, out = tmp_path / "f.mcap", tmp_path / "r.mcap"
    run_robot_scenario(load_robot_scenario("delta-pick-place-fast", duration_s=1.2), log, progress=False)
    rec = read_log(log)
    assert len(np.unique(rec.signals["payload_kg"])) == 2       # picked and placed within the run
    replay(rec, "open", out=out, progress=False)
    np.testing.assert_array_equal(read_log(out).signals["payload_kg"], rec.signals["payload_kg"])
    q, p = _max_errors(rec, out)
    assert q < Q_TOL_RAD and p < P_TOL_PA, (q, p)


def test_a_recovered_log_is_replayed_and_fitted_on_the_times_every_topic_has(logs, tmp_path):
    """A log recovered from its chunks may hold more samples of some joints' or muscles' topics than of others:
    a replay and a fit take the times every one of them has, and the replay there equals the whole log's."""
    import dataclasses
    from pamtwin.robot.fit import fit_robot_log
    log = read_log(logs["arm2"])
    extra = dict(log.extra)
    extra["/pam/muscle/elbow_b"] = sorted(extra["/pam/muscle/elbow_b"], key=lambda r: r["t_s"])[:-20]
    cut = dataclasses.replace(log, extra=extra)
    whole, part = replay(log, "open"), replay(cut, "open")
    n = len(read_robot(log).joints["shoulder"]["t_s"]) - 20
    assert part["samples"] == n and whole["samples"] == n + 20
    np.testing.assert_array_equal(part["joints"]["shoulder"]["q_rad"], whole["joints"]["shoulder"]["q_rad"][:n])
    np.testing.assert_array_equal(part["muscles"]["elbow_b"]["p_pa"], whole["muscles"]["elbow_b"]["p_pa"][:n])
    res = fit_robot_log(cut, "valve", max_nfev=1)
    assert res.robot == "arm2"
