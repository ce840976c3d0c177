"""Every subcommand answers bad input with one line and exit status 2, and never destroys an input.

The cases are those of ``tools/hostile_inputs.py`` (the table of the
closing note), run here as the user would: ``python -m pamtwin ...`` in a
scratch folder, each in a fresh copy of the same inputs.
"""
import importlib.util
import pathlib
import shutil
import sys

import pytest

TOOL = pathlib.Path(__file__).resolve().parents[1] / "tools" / "hostile_inputs.py"
_spec = importlib.util.spec_from_file_location("hostile_inputs", TOOL)
hostile = importlib.util.module_from_spec(_spec)
sys.modules["hostile_inputs"] = hostile
_spec.loader.exec_module(hostile)


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile-inputs")
    hostile.make_inputs(d)
    return d


@pytest.mark.parametrize("case", [pytest.param(c, id=f"{c.command}: {c.label}") for c in hostile.CASES])
def test_bad_input_is_one_line_and_exit_2(case, template, tmp_path):
    d = tmp_path / "case"
    shutil.copytree(template, d)
    outcome, message = hostile.classify(case, d, timeout_s=60)
    assert outcome == "clean", f"{case.command} {case.label}: {outcome}: {message}"
    assert message.startswith("pamtwin: error: ")


def test_every_writing_command_refuses_an_output_that_is_an_input():
    covered = {c.command for c in hostile.CASES if c.label.startswith("output = ") or c.label.endswith("= input")
               or c.label.startswith("log = ")}
    assert set(hostile.WRITING_COMMANDS) <= covered
    for c in hostile.CASES:
        if c.label.startswith("output = "):
            assert c.inputs, f"{c.command} {c.label}: names no input that must survive"


def test_default_run_output_replaces_only_a_log(template, tmp_path):
    """`pamtwin run NAME` writes NAME.mcap: it replaces an earlier run log, never another file."""
    import subprocess

    d = tmp_path / "case"
    shutil.copytree(template, d)
    shutil.copyfile(d / "log.mcap", d / "notes.mcap")              # an earlier run log under the default name
    before = (d / "notes.mcap").read_bytes()
    r = subprocess.run([sys.executable, "-m", "pamtwin", "run", "named.yaml", "--no-progress"], cwd=d,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    from pamtwin.log import read_log
    log = read_log(d / "notes.mcap")
    assert log.status == "complete" and not log.recovered and (d / "notes.mcap").read_bytes() != before
    assert sorted(p.name for p in d.iterdir() if p.name.startswith(".notes")) == []   # no temporary or lock left


def test_sweep_table_of_another_sweep_is_refused_unless_forced(tmp_path):
    from pamtwin.campaigns import load_sweep
    from pamtwin.campaigns.runner import check_table_owner
    from pamtwin.campaigns.spec import SweepError
    spec = load_sweep("robustness")
    (tmp_path / "results.csv").write_text("sample,value\n1,2\n")
    with pytest.raises(SweepError, match="not a sweep table.*--force"):
        check_table_owner(spec, tmp_path, force=False)
    assert (tmp_path / "results.csv").read_text() == "sample,value\n1,2\n"
    check_table_owner(spec, tmp_path, force=True)
    assert not (tmp_path / "results.csv").exists()
    assert (tmp_path / "results.csv.bak").read_text() == "sample,value\n1,2\n"
    (tmp_path / "sweep.json").write_text('{"name": "another"}')
    with pytest.raises(SweepError, match="of sweep 'another', not 'robustness'"):
        check_table_owner(spec, tmp_path, force=False)
    (tmp_path / "sweep.json").write_text('{"name": "robustness"}')
    check_table_owner(spec, tmp_path, force=False)                   # its own folder: taken up again


def test_plan_size_is_bounded_before_the_values_are_made():
    from pamtwin.campaigns import load_sweep
    from pamtwin.campaigns.spec import MAX_POINTS, SweepError
    raw = {"name": "big", "base": "open-loop-steps",
           "grid": [{"payload.mass_kg": [0, 1, 2, 3], "params.line.tube_length_m": {"linspace": [0, 10, 30000]}}]}
    with pytest.raises(SweepError, match=f"120000 points .*at most {MAX_POINTS}"):
        load_sweep(raw)
    raw["grid"][0]["params.line.tube_length_m"] = {"linspace": [0, 10, 10**9]}
    with pytest.raises(SweepError, match="1000000000 values"):
        load_sweep(raw)
