"""`pamtwin sweep`: sweeps on a 2-process local Dask cluster, resume, failures, bad files (about a minute on 2 cores)."""
import math
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from pamtwin.params import PROFILES
from pamtwin import cli
from pamtwin.analysis.report import run_one
from pamtwin.campaigns import (ResultsTable, load_results, load_sweep, make_plan, points, resolve_point, run_id_of,
                               run_sweep)
from pamtwin.run.scenario import resolved

ROOT = pathlib.Path(__file__).resolve().parents[1]
METRICS = ("max_error_deg", "rms_error_deg", "rise_time_s", "settling_time_s", "steady_state_error_deg",
           "positive_overshoot_pct", "negative_overshoot_pct")


@pytest.fixture(scope="module")
def scheduler():
    """One 2-process local cluster (loopback only, one thread per worker) shared by the tests of this module."""
    import logging

    from distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.ERROR, memory_limit=0)
    with Client(cluster) as c:
        workers = list(c.scheduler_info()["workers"])
        assert len(workers) == 2 and all(a.startswith("tcp://127.0.0.1:") for a in workers), workers
    yield cluster.scheduler_address
    cluster.close()


def _write(tmp_path, doc, name="sweep.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc) if isinstance(doc, dict) else doc)
    return p


def _same(a, b):
    """Equal, bit for bit: a Dask worker and this process design and run alike (BLAS is pinned to one
    thread in the designs, whatever the process's thread settings)."""
    if a is None or b is None:
        return a is None and b is None
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b


# ------------------------------------------------------------------------------------------------ (a)

def test_sweep_on_two_workers_matches_single_runs(scheduler, tmp_path):
    spec = {"base": "square-4bar", "duration_s": 1.0,
            "grid": {"controller.type": ["cascade", "pid-cascade"], "payload.mass_kg": [0, 1]}}
    out = run_sweep(_write(tmp_path, spec), tmp_path / "out", scheduler=scheduler, progress=False)
    assert (out.executed, out.counts["complete"], out.remaining) == (4, 4, 0)
    rows = load_results(tmp_path / "out" / "results.csv")
    assert len(rows) == 4 and len({r["run_id"] for r in rows}) == 4
    assert len({r["worker_pid"] for r in rows}) == 2 and os.getpid() not in {r["worker_pid"] for r in rows}
    seen = set()
    for r in rows:
        ct, m = r["controller.type"], r["payload.mass_kg"]
        seen.add((ct, m))
        assert r["status"] == "complete" and r["controller_type"] == ct and r["samples"] == 1000
        ref, _, st = run_one("square-4bar", [f"controller.type={ct}", f"payload.mass_kg={m:g}"], duration_s=1.0)
        assert st == "complete"
        for k in METRICS:
            assert _same(r[k], ref.get(k)), (ct, m, k, r[k], ref.get(k))
        assert r["n_steps"] == len(ref["steps"]) == 1
        assert r["wall_s"] > 0 and r["t_end_s"] == pytest.approx(1.0)
    assert seen == {(c, float(m)) for c in ("cascade", "pid-cascade") for m in (0, 1)}
    assert (tmp_path / "out" / "plots" / "max_error-vs-payload.mass_kg.png").stat().st_size > 1000
    assert not (tmp_path / "out" / "logs").exists()


def test_keep_logs_writes_one_mcap_per_run(scheduler, tmp_path):
    from pamtwin.log import read_log
    spec = {"base": "open-loop-steps", "duration_s": 0.5, "grid": {"initial.angle_deg": [0, 5]}}
    run_sweep(spec, tmp_path / "o", scheduler=scheduler, keep_logs=True, progress=False)
    rows = load_results(tmp_path / "o" / "results.csv")
    assert len(rows) == 2 and len({r["run_id"] for r in rows}) == 2
    assert sorted(p.name for p in (tmp_path / "o" / "logs").glob("*.mcap")) == sorted(f"{r['run_id']}.mcap" for r in rows)
    for r in rows:
        log = tmp_path / "o" / "logs" / f"{r['run_id']}.mcap"
        assert r["log"] == str(log.resolve())
        assert len(read_log(log).signals["t_s"]) == 500


def test_a_worker_log_is_bit_identical_to_a_direct_run(scheduler, tmp_path):
    """Cross-process reproducibility: the sweep worker's log of a point equals `run_scenario` of it here."""
    from pamtwin.log import read_log
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.scenario import load_scenario
    spec = {"base": "square-4bar", "duration_s": 0.6, "grid": {"controller.type": ["cascade"]}}
    run_sweep(spec, tmp_path / "o", scheduler=scheduler, keep_logs=True, progress=False)
    (row,) = load_results(tmp_path / "o" / "results.csv")
    run_scenario(load_scenario("square-4bar", ["controller.type=cascade"], duration_s=0.6), tmp_path / "d.mcap",
                 progress=False)
    worker, direct = read_log(row["log"]).signals, read_log(tmp_path / "d.mcap").signals
    assert worker.keys() == direct.keys() and {"t_s", "angle_rad", "p1_pa", "u1_v"} <= direct.keys()
    for k in direct:
        assert np.array_equal(worker[k], direct[k], equal_nan=True), k


# ------------------------------------------------------------------------------------------------ (b)

#: the ideal profile: its engine friction takes any Coulomb torque (the bench's LuGre needs it under its stiction)
IDEAL = [f"params_file={PROFILES['ideal']}"]
FRICTION = {"base": "open-loop-steps", "duration_s": 0.5, "sets": IDEAL,
            "grid": {"params.arm.coulomb_friction_nm": [0.01, 0.02, 0.03, 0.04, 0.05, 0.06]}}


def test_restart_runs_only_what_is_missing(scheduler, tmp_path):
    d = tmp_path / "out"
    first = run_sweep(FRICTION, d, scheduler=scheduler, max_runs=2, progress=False)   # "stopped" after 2 results
    assert (first.executed, first.remaining) == (2, 4)
    assert len(load_results(d / "results.csv")) == 2
    with open(d / "results.csv", "a") as f:                                            # a write cut by a kill
        f.write("deadbeef,3,grid,compl")
    second = run_sweep(FRICTION, d, scheduler=scheduler, progress=False)
    assert (second.skipped, second.executed, second.remaining) == (2, 4, 0)
    rows = load_results(d / "results.csv")
    assert len(rows) == 6 and len({r["run_id"] for r in rows}) == 6
    assert sorted(r["params.arm.coulomb_friction_nm"] for r in rows) == [0.01, 0.02, 0.03, 0.04, 0.05, 0.06]
    third = run_sweep(FRICTION, d, scheduler=scheduler, progress=False)
    assert (third.skipped, third.executed) == (6, 0)
    assert len(load_results(d / "results.csv")) == 6


def test_cli_interrupted_sweep_resumes(scheduler, tmp_path):
    """SIGINT a running `pamtwin sweep` once rows are in: it exits 130, keeps them; the rerun does the rest."""
    n = 10
    p = _write(tmp_path, {"base": "square-4bar", "duration_s": 2.0,
                          "grid": {"payload.mass_kg": [0.25 * i for i in range(n)]}})
    d = tmp_path / "out"
    args = [sys.executable, "-m", "pamtwin", "sweep", str(p), "-o", str(d), "--scheduler", scheduler, "--no-progress"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60:
        if len(ResultsTable(d / "results.csv", []).read()) >= 1:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    k = len(load_results(d / "results.csv"))
    assert 1 <= k < n
    res = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert res.returncode == 0, res.stderr
    assert f"{k} already done, {n - k} run now ({n - k} complete" in res.stdout
    assert len(load_results(d / "results.csv")) == n


# ------------------------------------------------------------------------------------------------ (c)

def test_diverged_and_failed_runs_are_recorded_and_the_sweep_goes_on(scheduler, tmp_path):
    spec = {"base": "open-loop-steps", "duration_s": 1.0, "sets": IDEAL,     # values outside the bench's ranges
            "grid": [{"study": "valve", "params.valve.sonic_conductance_m3_s_pa": [2.75e-8, "1e-4"]},
                     {"study": "bad", "initial.pressures_bar_gauge": [[3.0, 3.0, 3.0]]}]}
    out = run_sweep(spec, tmp_path / "o", scheduler=scheduler, progress=False)
    assert out.counts == {"complete": 1, "diverged": 1, "failed": 1}
    rows = {(r["study"], r["status"]): r for r in load_results(tmp_path / "o" / "results.csv")}
    ok, div, bad = rows[("valve", "complete")], rows[("valve", "diverged")], rows[("bad", "failed")]
    assert ok["params.valve.sonic_conductance_m3_s_pa"] == 2.75e-8 and ok["t_end_s"] == pytest.approx(1.0)
    assert div["params.valve.sonic_conductance_m3_s_pa"] == 1e-4
    assert "simulation diverged at t = " in div["error"] and div["t_end_s"] < 1.0
    assert bad["error"].startswith("ScenarioError: initial.pressures_bar_gauge")
    again = run_sweep(spec, tmp_path / "o", scheduler=scheduler, progress=False)
    assert again.executed == 0                      # recorded failures count as done ...
    retry = run_sweep(spec, tmp_path / "o", scheduler=scheduler, progress=False, retry_failed=True)
    assert retry.executed == 1                      # ... unless asked again


# ------------------------------------------------------------------------------------------------ resolution

def test_mismatch_aliases_scale_the_nominal_model():
    sc0, p = resolve_point("square-4bar", {})
    sc, _ = resolve_point("square-4bar", {"mismatch.valve_pct": 20, "mismatch.inertia_pct": -10,
                                          "noise.angle_std_deg": 0.01})
    nom = sc.controller["nominal"]
    assert nom["valve.phi_coeffs"] == [c * 1.2 for c in p.valve.phi_coeffs]
    assert nom["arm.arm_inertia_kg_m2"] == pytest.approx(0.9 * p.arm.arm_inertia_kg_m2)
    from pamtwin.run.closed_loop import ControllerSettings
    assert sc.controller["nominal_payload_kg"] == pytest.approx(0.9 * ControllerSettings().nominal_payload_kg)
    assert sc.controller["noise"]["angle_std_deg"] == 0.01
    zero, _ = resolve_point("square-4bar", {"mismatch.force_pct": 0})
    assert run_id_of(resolved(zero), p.to_dict()) == run_id_of(resolved(sc0), p.to_dict())
    a, _ = resolve_point("square-4bar", {"payload.mass_kg": 1})
    b, _ = resolve_point("square-4bar", {"payload.mass_kg": 1.0})
    assert run_id_of(resolved(a), p.to_dict()) == run_id_of(resolved(b), p.to_dict())
    assert run_id_of(resolved(a), p.to_dict()) != run_id_of(resolved(sc0), p.to_dict())


def test_random_block_is_seeded_and_crossed_with_the_grid():
    doc = {"base": "square-4bar", "grid": {"controller.type": ["cascade", "pid-cascade"]},
           "random": {"seed": 7, "samples": 5, "keys": {"payload.mass_kg": {"uniform": [0, 3]},
                                                        "controller.pm_bar": {"choice": [2, 4]}}}}
    pts = points(load_sweep(doc))
    assert len(pts) == 10 and pts == points(load_sweep(doc))
    assert all(0 <= pt["payload.mass_kg"] <= 3 and pt["controller.pm_bar"] in (2, 4) for _, pt in pts)
    assert [pt["payload.mass_kg"] for _, pt in pts[:5]] == [pt["payload.mass_kg"] for _, pt in pts[5:]]
    other = points(load_sweep({**doc, "random": {**doc["random"], "seed": 8}}))
    assert other != pts


def test_bundled_robustness_campaign_is_modest_and_densifies():
    spec = load_sweep("robustness")
    plan = make_plan(spec)
    ids = {e.run_id for e in plan}
    assert 40 <= len(ids) <= 60 and spec.duration_s <= 8
    assert {e.task.controller_type for e in plan} == {"cascade", "pid-cascade"}
    assert len(points(load_sweep("robustness", density=2))) > 1.8 * len(plan)


def test_sweep_file_forms_and_yaml_number_strings():
    """sets as a mapping or as 'key=value' strings; YAML 1.1 number strings ("1e-4") read as numbers."""
    grid = {"params.valve.sonic_conductance_m3_s_pa": ["1e-4", 2.75e-8], "payload.mass_kg": "1.5"}
    a = load_sweep({"base": "square-4bar", "sets": {"params.arm.coulomb_friction_nm": "5e-2"}, "grid": grid})
    b = load_sweep({"base": "square-4bar", "sets": ["params.arm.coulomb_friction_nm=5e-2"], "grid": grid,
                    "random": {"samples": 2, "keys": {"controller.pm_bar": {"uniform": ["2e0", 4]}}}})
    assert a.sets == b.sets == {"params.arm.coulomb_friction_nm": 0.05}
    assert a.grid[0].name == "grid" and a.grid[0].axes == {"params.valve.sonic_conductance_m3_s_pa": (1e-4, 2.75e-8),
                                                           "payload.mass_kg": (1.5,)}
    assert b.random.keys["controller.pm_bar"].uniform == (2.0, 4.0) and b.random.seed == 0
    assert a.metrics.given() == {} and a.report is None and a.name == "sweep"
    assert load_sweep("robustness").metrics.given() == {"t_start_s": 1.0}


def test_metrics_section_names_every_metric_setting():
    """The sweep file's ``metrics`` section is checked field by field: it must follow MetricSettings."""
    import dataclasses

    from pamtwin.analysis.metrics import MetricSettings
    from pamtwin.campaigns.spec import Metrics
    assert [f.name for f in dataclasses.fields(Metrics)] == [f.name for f in dataclasses.fields(MetricSettings)]


# ------------------------------------------------------------------------------------------------ (d)

BAD = [
    ({"grid": {"payload.mass_kg": [1]}}, "base: required key is missing"),
    ({"base": "square-4bar", "grdi": {"payload.mass_kg": [1]}}, "grdi: unknown key; did you mean 'grid'?"),
    ({"base": "square-4bar"}, "a sweep needs a grid"),
    ({"base": "sqare-4bar", "grid": {"payload.mass_kg": [1]}}, "base = 'sqare-4bar': not a bundled scenario"),
    ({"base": "square-4bar", "grid": {"payload.mass_kg": []}}, "grid.payload.mass_kg = []: needs at least one value"),
    ({"base": "square-4bar", "grid": {"payload.mas_kg": [1]}}, "payload.mas_kg: unknown key; did you mean 'mass_kg'?"),
    ({"base": "square-4bar", "grid": {"payload.mass_kg": [1, -1]}}, "point 1 (payload.mass_kg=-1): payload.mass_kg = -1"),
    ({"base": "square-4bar", "grid": {"params.valve.sonic": [1]}}, "unknown key 'valve.sonic'"),
    ({"base": "square-4bar", "grid": {"mismatch.valve": [10]}}, "mismatch.valve: unknown key; did you mean 'mismatch.valve_pct'?"),
    ({"base": "open-loop-steps", "grid": {"mismatch.force_pct": [10]}}, "needs a closed-loop base scenario"),
    ({"base": "square-4bar", "grid": {"controller.type": ["pid"]}}, "controller.type = 'pid': must be one of"),
    ({"base": "square-4bar", "random": {"samples": 3, "keys": {"payload.mass_kg": {"uniform": [2, 1]}}}},
     "random.keys.payload.mass_kg.uniform = [2, 1]: must be [lo, hi]"),
    ({"base": "square-4bar", "random": {"samples": 0, "keys": {"payload.mass_kg": {"choice": [1]}}}},
     "random.samples = 0: must be >= 1"),
    ({"base": "square-4bar", "random": {"samples": 2.5, "keys": {"payload.mass_kg": {"choice": [1]}}}},
     "random.samples = 2.5: must be an integer"),
    ({"base": "square-4bar", "random": {"samples": 2, "keys": {"payload.mass_kg": {"choice": [1], "uniform": [0, 1]}}}},
     "random.keys.payload.mass_kg: must be {uniform: [lo, hi]} or {choice: [v1, v2, ...]}"),
    ({"base": "square-4bar", "random": {"samples": 2, "keys": {"payload.mass_kg": {"normal": [0, 1]}}}},
     "random.keys.payload.mass_kg.normal: unknown key"),
    ({"base": "square-4bar", "duration_s": 0, "grid": {"payload.mass_kg": [1]}}, "duration_s = 0: must be > 0"),
    ({"base": "square-4bar", "grid": {"payload.mass_kg": [1]}, "metrics": {"t_star_s": 1}},
     "metrics.t_star_s: unknown key; did you mean 't_start_s'?"),
    ({"base": "square-4bar", "grid": {"payload.mass_kg": [1]}, "metrics": {"settle_band": 1}},
     "metrics.settle_band = 1: must be a fraction in (0, 1)"),
    ({"base": "square-4bar", "grid": {"payload.mass_kg": [1]}, "report": {"metric": "max_err"}},
     "report.metric = 'max_err': must be one of max_error_deg, "),
    ({"base": "square-4bar", "grid": {"payload.mass_kg": [1]}, "report": {"ratio": 1}}, "report.ratio = 1: must be > 1"),
    ({"base": "square-4bar", "grid": {"payload.mass_kg": {"linspace": [0, 1, 2.5]}}},
     "grid.payload.mass_kg.linspace.count = 2.5: must be an integer"),
    ({"base": "square-4bar", "grid": [{"study": "a", "payload.mass_kg": [1]}, {"study": "a", "payload.mass_kg": [2]}]},
     "grid: study name 'a' is used twice"),
    ({"base": "square-4bar", "grid": {"noise.angle_std": [1]}}, "noise.angle_std: unknown key; did you mean 'noise.angle_std_deg'?"),
    ({"base": "square-4bar", "grid": {"mismatch.valve_pct": [-100]}},
     "point 0 (mismatch.valve_pct=-100): mismatch.valve_pct = -100: must be > -100"),
    ({"base": "square-4bar", "sets": ["payload.mass_kg"], "grid": {"payload.mass_kg": [1]}},
     "sets: 'payload.mass_kg': must be 'key=value'"),
    ({"base": "square-4bar", "grid": {"payload.mass_kg": {"linspace": [0, 1]}}}, "must be [first, last, count]"),
    ("base: [unclosed\n", "malformed YAML"),
]


@pytest.mark.parametrize("doc,msg", BAD, ids=[m[:30] for _, m in BAD])
def test_bad_sweep_files_give_one_line_errors(tmp_path, capsys, doc, msg):
    p = _write(tmp_path, doc)
    rc = cli.main(["sweep", str(p), "-o", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("pamtwin: error: ") and err.count("\n") == 1, err
    assert msg in err, err
    assert not (tmp_path / "out").exists()


def test_bad_sweep_exit_status_from_the_command_line(tmp_path):
    res = subprocess.run([sys.executable, "-m", "pamtwin", "sweep", str(tmp_path / "none.yaml"), "-o", str(tmp_path / "o")],
                         capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert res.returncode == 2 and res.stderr.count("\n") == 1
    assert "not a file or a bundled campaign" in res.stderr and "Traceback" not in res.stderr
    res = subprocess.run([sys.executable, "-m", "pamtwin", "sweep", "robustness", "-o", str(tmp_path / "o"),
                          "--workers", "0"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert res.returncode == 2 and "--workers = 0: must be an integer >= 1" in res.stderr


def test_batch_option_gives_the_same_table(scheduler, tmp_path):
    """``--batch 4``: the points run as batches of twins on the workers; every row's values are those of the
    sweep without it (the wall times, pids and finishing times aside)."""
    a = run_sweep(FRICTION, tmp_path / "a", scheduler=scheduler, progress=False, plots=False)
    b = run_sweep(FRICTION, tmp_path / "b", scheduler=scheduler, progress=False, plots=False, batch=4)
    assert a.counts == b.counts == {"complete": 6, "diverged": 0, "failed": 0}
    timings = {"sim_wall_s", "wall_s", "real_time_factor", "worker_pid", "finished_utc"}
    ra = {r["point"]: r for r in load_results(a.table)}
    rb = {r["point"]: r for r in load_results(b.table)}
    assert len(ra) == 6 and ra.keys() == rb.keys()
    assert len({r["sim_wall_s"] for r in rb.values()}) == 2      # two batches (4 + 2), their times shared evenly
    differ = [(p, k) for p in ra for k, v in ra[p].items() if k not in timings
              and not (_same(v, rb[p][k]) if isinstance(v, float) else v == rb[p][k])]
    assert differ == []
    assert "final_angle_deg" in ra[next(iter(ra))]                # the values compared include the run's results
