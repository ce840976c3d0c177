"""The command line from outside: exit codes, one-line errors, logs that survive faults."""
import json
import signal
import subprocess
import sys
import time

import pytest

from pamtwin.log import SAMPLE_FIELDS, read_log

import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _one_line_error(proc):
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def test_run_default_writes_a_complete_log(cli, tmp_path):
    out = tmp_path / "a.mcap"
    proc = cli("run", "-o", out, "--duration", "1.5")
    assert proc.returncode == 0, proc.stderr
    assert "square-4bar" in proc.stdout and "real time" in proc.stdout
    log = read_log(out)
    assert len(log) == 1500 and log.status == "complete" and log.source == "twin"
    assert set(SAMPLE_FIELDS) <= set(log.signals)
    meta = log.metadata["pamtwin"]
    assert set(meta) >= {"source", "scenario", "params", "version"}
    assert log.json_meta("scenario")["duration_s"] == 1.5
    assert log.json_meta("params")["arm"]["pulley_radius_m"] == 0.06


@pytest.mark.parametrize("args,needle", [
    (["run", "nope", "-o", "x.mcap"], "not a bundled name"),
    (["run", "delta-pick-plac", "-o", "x.mcap"], "did you mean 'delta-pick-place'"),
    (["run", "open-loop-steps", "-o", "x.mcap", "--set", "params.arm.pulley_radius_m=0"], "arm.pulley_radius_m = 0"),
    (["run", "open-loop-steps", "-o", "x.mcap", "--set", "params.arm.payload_kg=-2"], "arm.payload_kg = -2"),
    (["run", "open-loop-steps", "-o", "x.mcap", "--set", "params.gas.gamma=nan"], "gas.gamma = nan"),
    (["run", "open-loop-steps", "-o", "x.mcap", "--params", "missing.yaml"], "file not found"),
    (["run", "-o", "x.mcap", "--set", "noequals"], "must be key=value"),
    (["run", "--duration", "x"], "invalid float value"),
])
def test_bad_input_is_one_line_exit_2(cli, tmp_path, args, needle):
    args = [str(tmp_path / a) if a.endswith(".mcap") else a for a in args]
    line = _one_line_error(cli(*args, cwd=tmp_path))
    assert needle in line
    assert not (tmp_path / "x.mcap").exists(), "no output file for a run that never started"


def test_bad_scenario_file(cli, tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("name: s\nkind: open-loop\nduration_s: 1\nvalves: [{type: stepz}]\n")
    line = _one_line_error(cli("run", f, "-o", tmp_path / "x.mcap"))
    assert "valves[0].type = 'stepz'" in line
    f.write_text("name: s\nkind: open-loop\nduration_s: !!python/object/apply:os.getcwd []\n")
    assert "malformed YAML" in _one_line_error(cli("run", f, "-o", tmp_path / "x.mcap"))


def test_divergence_names_time_and_keeps_the_log(cli, tmp_path):
    out = tmp_path / "d.mcap"
    proc = cli("run", "open-loop-steps", "-o", out, "--profile", "ideal", "--set", "params.valve.sonic_conductance_m3_s_pa=1e-4")
    assert proc.returncode == 1
    assert "diverged at t = " in proc.stderr and "Traceback" not in proc.stderr
    log = read_log(out)
    assert log.status == "diverged" and not log.recovered and len(log) > 100


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_interrupt_leaves_a_finalized_log(tmp_path, sig):
    out = tmp_path / "i.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "pamtwin", "run", "open-loop-steps", "-o", str(out), "--duration", "600",
                             "--no-progress"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    # about 200 bytes of compressed messages per control period (the sample, the joint, two muscles)
    while time.time() < deadline and (not out.exists() or out.stat().st_size < 600_000):
        time.sleep(0.2)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    log = read_log(out)
    assert log.status == "interrupted" and not log.recovered and len(log) > 1000


def test_same_scenario_twice_is_bit_identical(tmp_path):
    from mcap.reader import make_reader
    outs = []
    for name in ("a", "b"):
        p = tmp_path / f"{name}.mcap"
        proc = subprocess.run([sys.executable, "-m", "pamtwin", "run", "open-loop-chirp", "-o", str(p),
                               "--duration", "2"], cwd=ROOT, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        with open(p, "rb") as fh:
            outs.append([(m.log_time, m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/pam/sample"])])
    assert len(outs[0]) == 2000 and outs[0] == outs[1]


def test_scenarios_lists_each_with_one_line_grouped_by_robot(cli):
    proc = cli("scenarios")
    assert proc.returncode == 0
    groups, robot = {}, None
    for ln in proc.stdout.splitlines():
        if ln.endswith(":") and not ln.startswith(" "):
            robot = ln[:-1]
        elif ln.strip():
            groups.setdefault(robot, []).append(ln.split()[0])
    assert "open-loop-steps" in groups["testbed"] and "open-loop-chirp" in groups["testbed"]
    assert "delta-pick-place" in groups["delta"] and not set(groups["delta"]) & set(groups["testbed"])
    rows = json.loads(cli("scenarios", "--json").stdout)
    assert {r["robot"] for r in rows} == set(groups)
    assert all(r["duration_s"] > 0 for r in rows)
