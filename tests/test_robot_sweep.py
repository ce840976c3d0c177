"""`pamtwin sweep` on a robot base (the Delta, the 2-DOF arm): its keys, run ids, metric columns, restarts, the CLI."""
import math
import pathlib
import subprocess
import sys

import pytest
import yaml

from pamtwin import cli
from pamtwin.campaigns import ResultsTable, load_results, load_sweep, make_plan, run_sweep
from pamtwin.robot import load_robot
from pamtwin.robot.run import load_robot_scenario, run_robot_scenario

ROOT = pathlib.Path(__file__).resolve().parents[1]
DURATION_S = 0.3
DELTA = {"base": "delta-pick-place", "duration_s": DURATION_S, "grid": {"payload_kg": [0, 0.5]}}
ARM2 = {"base": "arm2-square", "duration_s": DURATION_S, "sets": {"controller.pm_bar": 3.5},
        "grid": {"payload_kg": [0.25, 1.0]}}
TIMINGS = {"sim_wall_s", "wall_s", "real_time_factor", "worker_pid", "finished_utc"}


@pytest.fixture(scope="module")
def scheduler():
    """One 2-process local cluster (loopback only, one thread per worker) for the tests of this module."""
    import logging

    from distributed import LocalCluster
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.ERROR, memory_limit=0)
    yield cluster.scheduler_address
    cluster.close()


def _write(tmp_path, doc, name="sweep.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc))
    return p


def _same(a, b):
    """Equal bit for bit (NaN equal to NaN; lists element by element)."""
    if isinstance(a, list) or isinstance(b, list):
        return isinstance(a, list) and isinstance(b, list) and len(a) == len(b) and all(map(_same, a, b))
    if a is None or b is None:
        return a is None and b is None
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b


def _single(base, sets, name):
    """The summary of one run by ``run_robot_scenario`` here, with the sweep's settings."""
    res = run_robot_scenario(load_robot_scenario(base, sets, DURATION_S), None, progress=False)
    assert res.status == "complete", name
    return res.summary


def _check_rows(rows, spec, robot, task_keys):
    """Each row's metric cells equal a single run's summary: per joint, then the robot's task metrics."""
    joints = load_robot(robot).joints
    assert len(rows) == 2 and len({r["run_id"] for r in rows}) == 2
    for r in rows:
        assert r["status"] == "complete" and r["samples"] == round(DURATION_S / 1e-3)
        sets = [f"{k}={v}" for k, v in spec.get("sets", {}).items()] + [f"payload_kg={r['payload_kg']!r}"]
        s = _single(spec["base"], sets, r["point"])
        for j in joints:
            for m in ("max_abs_error_deg", "rms_error_deg"):
                assert _same(r[f"{j}.{m}"], s["joints"][j][m]), (j, m, r[f"{j}.{m}"], s["joints"][j][m])
        for k in task_keys:
            assert _same(r[k], s[k]), (k, r[k], s[k])
        assert r["t_end_s"] == pytest.approx(DURATION_S)
    return rows


# ------------------------------------------------------------------------------------------------ runs

def test_delta_sweep_matches_single_runs_and_restarts_with_nothing_new(scheduler, tmp_path):
    d = tmp_path / "out"
    first = run_sweep(DELTA, d, scheduler=scheduler, progress=False, max_runs=0)     # the header alone
    assert first.executed == 0
    header = ResultsTable(d / "results.csv", []).path.read_text().splitlines()[0].split(",")
    out = run_sweep(DELTA, d, scheduler=scheduler, progress=False)
    assert (out.executed, out.counts["complete"]) == (2, 2)
    assert (d / "results.csv").read_text().splitlines()[0].split(",") == header      # known before the first run
    s = _single("delta-pick-place", ["payload_kg=0"], "direct")
    task = [k for k in header if k in s and k not in ("samples", "duration_s", "wall_s", "real_time_factor",
                                                        "scenario")]
    assert {"path_error_rms_mm", "placement_error_max_mm", "settling_s", "closure_max_mm"} <= set(task)
    # every task metric of a Delta summary has its column (the lists as JSON cells)
    skip = {"scenario", "robot", "samples", "duration_s", "wall_s", "real_time_factor", "controller_us_per_step",
            "joints", "final_angles_deg"}
    assert set(s) - skip == set(task)
    assert all(f"{j}.max_abs_error_deg" in header for j in ("axis_1", "axis_2", "axis_3"))
    assert "final_angle_deg" not in header and "hit_stop" not in header and "max_error_deg" not in header
    rows = _check_rows(load_results(d / "results.csv"), DELTA, "delta", task)
    for r in rows:   # the per-joint errors of the Delta's summary agree with its own joint metric
        assert max(r[f"axis_{k}.max_abs_error_deg"] for k in (1, 2, 3)) == r["joint_error_max_deg"]
        assert r["controller_type"] == "cascade" and r["scenario"] == "delta-pick-place"
    assert (d / "plots" / "max_error-vs-payload_kg.png").stat().st_size > 1000
    again = run_sweep(DELTA, d, scheduler=scheduler, progress=False)
    assert (again.skipped, again.executed) == (2, 0)
    assert len(load_results(d / "results.csv")) == 2


def test_arm2_sweep_matches_single_runs_and_batch_gives_the_same_rows(scheduler, tmp_path):
    a = run_sweep(ARM2, tmp_path / "a", scheduler=scheduler, progress=False)
    rows = _check_rows(load_results(a.table), ARM2, "arm2", [])
    assert all(r["controller_type"] == "cascade" for r in rows)
    b = run_sweep(ARM2, tmp_path / "b", scheduler=scheduler, progress=False, plots=False, batch=2)
    ra = {r["point"]: r for r in rows}
    rb = {r["point"]: r for r in load_results(b.table)}
    assert ra.keys() == rb.keys() and b.counts["complete"] == 2
    differ = [(p, k) for p in ra for k, v in ra[p].items() if k not in TIMINGS
              and not (_same(v, rb[p][k]) if isinstance(v, float) else v == rb[p][k])]
    assert differ == []
    again = run_sweep(ARM2, tmp_path / "a", scheduler=scheduler, progress=False)
    assert (again.skipped, again.executed) == (2, 0)


def test_keep_logs_writes_a_robot_runs_mcap(scheduler, tmp_path):
    from pamtwin.log import read_log
    spec = {**ARM2, "duration_s": 0.1, "grid": {"payload_kg": [0.5]}}
    run_sweep(spec, tmp_path / "o", scheduler=scheduler, keep_logs=True, progress=False, plots=False)
    (row,) = load_results(tmp_path / "o" / "results.csv")
    assert row["log"] == str((tmp_path / "o" / "logs" / f"{row['run_id']}.mcap").resolve())
    assert len(read_log(row["log"]).signals["t_s"]) == 100


def test_cli_sweep_on_a_delta_base(scheduler, tmp_path):
    p = _write(tmp_path, {**DELTA, "duration_s": 0.1})
    d = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "pamtwin", "sweep", str(p), "-o", str(d), "--scheduler", scheduler,
                          "--no-progress", "--batch", "2"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "2 run now (2 complete" in res.stdout and "ran one by one" in res.stdout
    rows = load_results(d / "results.csv")
    assert sorted(r["payload_kg"] for r in rows) == [0.0, 0.5] and all(r["status"] == "complete" for r in rows)


# ------------------------------------------------------------------------------------------------ plans

def test_run_ids_hash_the_resolved_scenario_and_the_robots_parameters(tmp_path):
    """0 and 0.0 are one run; a params.* key is a parameter override; a change of the robot's own section
    (the arm's mechanics) in its parameter file changes the id."""
    def ids(doc):
        return [e.run_id for e in make_plan(load_sweep(doc))]
    a = ids({"base": "arm2-square", "grid": {"payload_kg": [0, 0.0, 0.5]}})
    assert a[0] == a[1] != a[2]
    a = ids({"base": "arm2-square", "grid": {"params.valve.supply_pa": [6e5, 7e5]}})
    assert a[0] != a[1]
    src = yaml.safe_load((ROOT / "models/arm2/params/ideal.yaml").read_text())
    src["physics_file"] = str(ROOT / "models/testbed/params/ideal.yaml")
    sc = yaml.safe_load((ROOT / "models/arm2/scenarios/arm2-square.yaml").read_text())
    sc["params_file"] = "arm2-params.yaml"
    _write(tmp_path, sc, "arm2-mine.yaml")
    doc = {"base": "arm2-mine.yaml", "grid": {"payload_kg": [0.5]}}
    _write(tmp_path, src, "arm2-params.yaml")
    a = ids(_write(tmp_path, doc))
    src["mechanics"]["tip_m"] = 0.31
    _write(tmp_path, src, "arm2-params.yaml")
    assert ids(_write(tmp_path, doc)) != a
    spec = load_sweep(_write(tmp_path, doc))
    assert spec.robot == "arm2" and make_plan(spec)[0].task.robot == "arm2"


def test_a_delta_scenario_file_is_a_base_and_the_bundled_delta_campaign_is_small(tmp_path):
    sc = yaml.safe_load((ROOT / "models/delta/scenarios/delta-pick-place.yaml").read_text())
    _write(tmp_path, {**sc, "name": "mine"}, "mine.yaml")
    spec = load_sweep(_write(tmp_path, {"base": "mine.yaml", "grid": {"trajectory.cycle_time_s": [0.8, 1.0]}}))
    assert spec.robot == "delta"
    plan = make_plan(spec)
    assert [e.task.scenario for e in plan] == ["mine", "mine"] and plan[0].run_id != plan[1].run_id
    camp = load_sweep("delta-payload")
    plan = make_plan(camp)
    assert camp.robot == "delta" and camp.base == "delta-pick-place" and len({e.run_id for e in plan}) == 5
    assert [e.point["payload_kg"] for e in plan] == [0.0, 0.25, 0.5, 0.75, 1.0]


BAD = [
    ({**DELTA, "grid": {"mismatch.force_pct": [10]}},
     "mismatch.force_pct: a testbed key (the mismatch of the testbed controller's nominal model); "
     "base 'delta-pick-place' is a scenario of robot delta"),
    ({**DELTA, "grid": {"noise.angle_std_deg": [0.1]}}, "noise.angle_std_deg: a testbed key"),
    ({**ARM2, "sets": {"controller.nominal.valve.supply_pa": 6e5}},
     "controller.nominal.valve.supply_pa: a testbed key (the testbed controller's nominal-model overrides); "
     "base 'arm2-square' is a scenario of robot arm2"),
    ({**DELTA, "report": {"threshold_deg": 3}}, "report: the robustness report judges the testbed's max error"),
    ({**DELTA, "metrics": {"t_start_s": 1}}, "metrics: settings of the testbed's step metrics"),
    ({**DELTA, "grid": {"payload_k": [0]}}, "point 0 (payload_k=0): --set payload_k: unknown key 'payload_k'"),
    ({**DELTA, "grid": {"payload_kg": [0, -1]}}, "point 1 (payload_kg=-1): payload_kg = -1"),
    ({**ARM2, "grid": {"payload.mass_kg": [1]}}, "point 0 (payload.mass_kg=1): "),
    ({**ARM2, "grid": {"params.mechanics.tip": [0.3]}}, "point 0 (params.mechanics.tip=0.3): mechanics.tip: unknown key"),
    ({**ARM2, "grid": {"params.mechanics.tip_m": [0.3, -2]}}, "point 1 (params.mechanics.tip_m=-2): mechanics.tip_m = -2"),
    ({**DELTA, "grid": {"params.mechanics.masses.plate_kg": [-1]}},
     "point 0 (params.mechanics.masses.plate_kg=-1): mechanics.masses.plate_kg = -1"),
]


@pytest.mark.parametrize("doc,msg", BAD, ids=[m[:30] for _, m in BAD])
def test_refused_keys_give_one_line_errors(tmp_path, capsys, doc, msg):
    rc = cli.main(["sweep", str(_write(tmp_path, doc)), "-o", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("pamtwin: error: ") and err.count("\n") == 1, err
    assert msg in err, err
    assert not (tmp_path / "out").exists()


def test_a_list_cell_reads_back_exactly_nan_included():
    """The Delta's per-stop metrics are lists (JSON cells): they read back bit for bit, NaN (never settled) too."""
    from pamtwin.campaigns.table import format_cell, parse_cell
    v = [0.1 + 0.2, float("nan"), 1e-300, 2.0]
    back = parse_cell("settling_s", format_cell(v))
    assert _same(back, v) and math.isnan(back[1])
    assert parse_cell("initial.pressures_bar_gauge", format_cell([3.0, 3])) == [3.0, 3]
