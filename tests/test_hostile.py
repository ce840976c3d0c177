"""Hostile use of the newer surfaces: inputs bounded by construction, outputs kept, signals, plug-ins, threads.

The one-line, exit-2 cases run as the user would are in ``tools/hostile_inputs.py`` (and so in
``tests/test_error_boundary.py``); here the rest: what those cannot see (time and memory taken, a
run's exit status 1, processes left, results across threads).
"""
import importlib
import math
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pamtwin.errors import ParameterError, RunFailed, ScenarioError

ROOT = pathlib.Path(__file__).resolve().parents[1]
if "hostile_inputs" not in sys.modules:      # the same module object as tests/test_error_boundary.py's
    import importlib.util
    _spec = importlib.util.spec_from_file_location("hostile_inputs", ROOT / "tools" / "hostile_inputs.py")
    sys.modules["hostile_inputs"] = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(sys.modules["hostile_inputs"])
hostile_inputs = sys.modules["hostile_inputs"]

SMALL = hostile_inputs.SMALL_SCENARIO


def pamtwin(*argv, cwd, timeout=120, **kw):
    return subprocess.run([sys.executable, "-m", "pamtwin", *map(str, argv)], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, **kw)


# ------------------------------------------------------------------------------------ bounded by construction
def test_alias_bomb_is_refused_before_the_document_is_built(tmp_path):
    from pamtwin.config import load_yaml
    path = tmp_path / "bomb.yaml"
    path.write_text(hostile_inputs.BOMB_SCENARIO)
    assert path.stat().st_size < 1024
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError, match=r"bomb.yaml: its aliases expand it by 1.6\de\+10 .*at most 1e\+06"):
        load_yaml(path, ScenarioError)
    assert time.perf_counter() - t0 < 1.0


def test_alias_bomb_peak_memory_is_that_of_the_file(tmp_path):
    """The whole command, as a process: a 1 KB bomb takes what an empty run's start takes (80 MB), not 4 GB."""
    (tmp_path / "bomb.yaml").write_text(hostile_inputs.BOMB_SCENARIO)
    (tmp_path / "plain.yaml").write_text("name: plain\nkind: open-loop\nduration_s: 1\nvalvez: []\n")

    def peak(name):
        code = ("import resource, sys\nfrom pamtwin.cli.main import main\nrc = main(['run', %r])\n"
                "print(rc, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)" % name)
        r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
        rc, peak_kb = map(int, r.stdout.split())
        return rc, peak_kb, r.stderr
    rc, bomb_kb, err = peak("bomb.yaml")
    assert rc == 2 and err.count("\n") == 1 and "aliases expand" in err
    # against the same command refusing a plain bad file (the imports' share: about 80 MB, more where the
    # environment makes MuJoCo load a GL driver)
    rc0, plain_kb, _ = peak("plain.yaml")
    assert rc0 == 2 and bomb_kb < plain_kb + 100_000


@pytest.mark.parametrize("text, message", [
    ("a: &a [*a]\n", "an alias refers to a collection that holds it"),
    ("a: " + "[" * 40 + "]" * 40 + "\n", "nested deeper than 32 levels"),
    ("a: {" * 40 + "}" * 40 + "\n", "nested deeper than 32 levels"),
    ("a: " + "7" * 4301 + "\n", "an integer of 4301 digits; at most 4300"),
])
def test_recursive_deep_or_huge_documents_are_one_line(tmp_path, text, message):
    from pamtwin.config import load_yaml
    path = tmp_path / "x.yaml"
    path.write_text(text)
    with pytest.raises(ParameterError) as err:
        load_yaml(path, ParameterError)
    assert message in str(err.value) and str(path) in str(err.value) and "\n" not in str(err.value)


def test_anchors_within_the_budget_still_load(tmp_path):
    from pamtwin.config import MAX_YAML_DEPTH, load_yaml
    path = tmp_path / "ok.yaml"
    nested = "[" * (MAX_YAML_DEPTH - 1) + "1" + "]" * (MAX_YAML_DEPTH - 1)
    path.write_text("base: &b {valve: {spool_bandwidth_hz: 50}, muscle: {damping_n_s_m: 80}}\n"
                    "one: *b\ntwo: {<<: *b, extra: 1}\nseq: [*b, *b, *b]\n"
                    f"deep: {nested}\n")
    doc = load_yaml(path, ParameterError)
    assert doc["one"] == doc["base"] and doc["two"]["extra"] == 1 and len(doc["seq"]) == 3


def test_set_value_alias_bomb_is_not_expanded():
    from pamtwin.config import parse_scalar
    bomb = "[&a [1,1,1,1,1,1,1,1,1], " + ", ".join(
        f"&a{i} [" + ", ".join(["*a" if i == 1 else f"*a{i - 1}"] * 9) + "]" for i in range(1, 9)) + "]"
    assert parse_scalar(bomb) == bomb       # kept as the text it is: a value check then names it
    assert parse_scalar("[1, 2.5]") == [1, 2.5]


def test_log_reader_is_linear_in_the_fields(tmp_path):
    """80k fields took 34 s (a `k not in keys` on a list); now a fraction of a second."""
    from pamtwin.log import read_log, write_log
    t = np.arange(3) * 1e-3
    sig = {"t_s": t, "angle_rad": 0 * t, "p1_pa": 3e5 + 0 * t, "p2_pa": 3e5 + 0 * t, "u1_v": 5 + 0 * t,
           "u2_v": 5 + 0 * t}
    sig.update({f"x{i}": t + i for i in range(80_000)})
    write_log(tmp_path / "wide.mcap", sig, {"name": "wide"}, {})
    t0 = time.perf_counter()
    log = read_log(tmp_path / "wide.mcap")
    assert time.perf_counter() - t0 < 5.0
    assert len(log.signals) >= 80_000 and log.signals["x79999"][2] == 79999.002


def test_import_resampling_is_refused_by_the_memory_it_would_take(tmp_path):
    import tracemalloc

    from pamtwin.log.csvio import MAX_IMPORT_BYTES, HardwareImportError, import_csv
    (tmp_path / "span.csv").write_text(hostile_inputs.SPAN_CSV)
    tracemalloc.start()
    try:
        with pytest.raises(HardwareImportError, match=r"span.csv: --dt 0.001 s over 10000 s resamples to 1e\+07 "
                                                      r"samples, about 1.6 GB .* choose --dt >= 0.00149 s"):
            import_csv(tmp_path / "span.csv", {"time": "t_s", "theta": "angle_rad"}, dt_s=1e-3)
        assert tracemalloc.get_traced_memory()[1] < 10_000_000     # refused before the grid is made
    finally:
        tracemalloc.stop()
    res = import_csv(tmp_path / "span.csv", {"time": "t_s", "theta": "angle_rad"}, dt_s=1.0)   # within the bound
    assert len(res.signals["t_s"]) == 10001 and MAX_IMPORT_BYTES == 1 << 30


def test_write_log_holds_python_floats_for_a_block_of_rows_only(tmp_path, monkeypatch):
    from pamtwin.log import read_log, writer
    monkeypatch.setattr(writer, "_ROWS_AT_ONCE", 7)
    t = np.arange(30) * 1e-3
    writer.write_log(tmp_path / "b.mcap", {"t_s": t, "angle_rad": t * 2, "p1_pa": 3e5 + t, "p2_pa": 2e5 + t,
                                           "u1_v": 5 + t, "u2_v": np.where(t > 0.01, np.nan, 5.0)}, {"name": "b"}, {})
    log = read_log(tmp_path / "b.mcap")
    assert np.array_equal(log.signals["angle_rad"], t * 2) and np.isnan(log.signals["u2_v"][11:]).all()


def test_long_closed_loop_run_is_refused_before_any_work(tmp_path):
    from pamtwin.run.drivers import MAX_CLOSED_LOOP_PERIODS
    t0 = time.perf_counter()
    r = pamtwin("run", "square-4bar", "--duration", "36000", "-o", "long.mcap", "--no-progress", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "duration_s = 36000: a closed-loop run precomputes its reference" in r.stderr
    assert time.perf_counter() - t0 < 30 and not (tmp_path / "long.mcap").exists()
    assert MAX_CLOSED_LOOP_PERIODS * 1e-3 == 3600


@pytest.mark.parametrize("pace, ok", [(0, True), (1e-3, True), (1000, True), (1e-9, False), (1e-300, False),
                                      (math.inf, False), (math.nan, False), (-1, False), (1e4, False)])
def test_pace_is_zero_or_within_its_range(pace, ok):
    from pamtwin.errors import LogError
    from pamtwin.log.live import LiveOptions
    if ok:
        LiveOptions(pace=pace)
    else:
        with pytest.raises(LogError, match=r"--pace = .*: must be 0 \(as fast as possible\) or in \[0.001, 1000\]"):
            LiveOptions(pace=pace)


# ------------------------------------------------------------------------------------------------------ outputs
def test_export_replaces_only_its_own_files(tmp_path):
    folder = tmp_path / "exp"
    r = pamtwin("synth", "--horizon", "60", "--export", folder, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    r = pamtwin("synth", "--horizon", "60", "--export", folder, cwd=tmp_path)      # an earlier export: replaced
    assert r.returncode == 0, r.stderr
    (folder / "pam_cascade.h").write_text(before["pam_cascade.h"].decode() + "/* my change */\n")
    r = pamtwin("synth", "--horizon", "60", "--export", folder, cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "pam_cascade.h exists" in r.stderr and "--force" in r.stderr
    assert (folder / "pam_cascade.h").read_text().endswith("/* my change */\n")
    r = pamtwin("synth", "--horizon", "60", "--export", folder, "--force", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (folder / "pam_cascade.h").read_bytes() == before["pam_cascade.h"]


def test_export_tells_its_own_files(tmp_path):
    from controllers.deploy import TEMPLATE_FILES, template_text
    from pamtwin.cli.synth import _written_by_export
    for name in TEMPLATE_FILES:
        (tmp_path / name).write_text(template_text(name))
        assert _written_by_export(tmp_path / name, name)
    (tmp_path / "cascade.json").write_text('{"format": "pamtwin-cascade", "version": 1}')
    (tmp_path / "pam_cascade_data.h").write_text("/* x\n * Generated by `pamtwin synth --export`; do not edit */\n")
    assert _written_by_export(tmp_path / "cascade.json", "cascade.json")
    assert _written_by_export(tmp_path / "pam_cascade_data.h", "pam_cascade_data.h")
    (tmp_path / "cascade.json").write_text('{"name": "my own settings"}')
    (tmp_path / "pam_cascade.c").write_bytes(b"\xff\xfe")
    assert not _written_by_export(tmp_path / "cascade.json", "cascade.json")
    assert not _written_by_export(tmp_path / "pam_cascade.c", "pam_cascade.c")


def test_calibrate_checks_doc_and_output_before_the_run(tmp_path):
    (tmp_path / "notes.md").write_text("# notes\n")
    for argv, message in ((("-o", "same.yaml", "--doc", "same.yaml"), "is also the -o output"),
                          (("-o", "same.yaml", "--doc", "./same.yaml"), "is also the -o output"),
                          (("--doc", "bin.md"), "not a UTF-8 text file"),
                          (("--doc", "nul.md"), "a binary file (NUL byte at 3)"),
                          (("--doc", "half.md"), "holds only <!-- scoreboard:start -->")):
        (tmp_path / "bin.md").write_bytes(b"\x89PNG\r\n")
        (tmp_path / "nul.md").write_text("abc\x00")
        (tmp_path / "half.md").write_text("x\n<!-- scoreboard:start -->\n")
        t0 = time.perf_counter()
        r = pamtwin("calibrate", *argv, "--max-evals", "1", "--no-progress", cwd=tmp_path)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and message in r.stderr, (argv, r.stderr)
        assert time.perf_counter() - t0 < 30                       # no scenario was run
    assert not (tmp_path / "same.yaml").exists()


@pytest.mark.parametrize("name, message", [
    ("../escaped", "holds a path separator"), ("/tmp/abs", "holds a path separator"), ("a\\b", "path separator"),
    ("", "must not be empty"), ("   ", "must not be empty"), (".", "must not start with '.'"),
    ("..", "must not start with '.'"), (".hidden", "must not start with '.'"), ("a\nb", "control character U+000A"),
    ("a\x00b", "control character U+0000"), ("a\u202eb", "control character U+202E"), ("x" * 201, "at most 200"),
])
def test_scenario_name_is_a_name_not_a_path(name, message):
    from pamtwin.run.scenario import scenario_from_dict
    raw = {"name": name, "kind": "open-loop", "duration_s": 0.01,
           "valves": [{"type": "constant", "value": 5.5}, {"type": "mirror", "of": 0}]}
    with pytest.raises(ScenarioError, match="^name = ") as err:
        scenario_from_dict(raw)
    assert message in str(err.value) and "\n" not in str(err.value)
    scenario_from_dict(dict(raw, name="square 4 bar (v2), 1.5 kg: ok"))


def test_default_output_stays_in_the_current_folder(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    (work / "small.yaml").write_text(SMALL)
    for name in ("../escaped", str(tmp_path / "abs"), ""):
        r = pamtwin("run", "small.yaml", "--set", f"name={name}", "--no-progress", cwd=work)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert sorted(p.name for p in tmp_path.rglob("*.mcap")) == []
    r = pamtwin("run", "small.yaml", "--set", "name=fine", "--no-progress", cwd=work)
    assert r.returncode == 0 and (work / "fine.mcap").is_file()


# ------------------------------------------------------------------------------------------------------ signals
def _children(pid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = pathlib.Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = pathlib.Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(not pathlib.Path("/proc/self/stat").exists(), reason="reads the process table from /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_interrupted_calibrate_exits_130_and_leaves_no_worker(sig, tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "pamtwin", "calibrate", "--workers", "2", "--max-evals", "2", "-o",
                          "fitted.yaml", "--no-progress"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        t0 = time.monotonic()
        workers = []
        while len(workers) < 2 and time.monotonic() - t0 < 90 and p.poll() is None:
            workers = _children(p.pid)
            time.sleep(0.05)
        assert len(workers) == 2, "the workers did not start"
        time.sleep(1.0)                                      # they are inside their first scenarios
        p.send_signal(sig)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"pamtwin: calibrate interrupted by signal {int(sig)} ({sig.name}); -o fitted.yaml was "
                          f"not written")
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)], "a worker outlived the interrupted calibration"
    assert not (tmp_path / "fitted.yaml").exists()


def test_measure_stops_its_workers_on_an_interrupt(monkeypatch):
    from concurrent.futures import ProcessPoolExecutor

    from pamtwin.analysis import claims
    made = []

    class Pool(ProcessPoolExecutor):
        def map(self, fn, jobs):
            self.submit(time.sleep, 30)                      # a worker busy for a long time
            time.sleep(0.5)
            made.extend(self._processes.values())
            raise KeyboardInterrupt("interrupted by signal 15 (SIGTERM)")

    monkeypatch.setattr(claims, "ProcessPoolExecutor", Pool)
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        claims.measure(None, workers=2)
    assert time.monotonic() - t0 < 10
    assert len(made) == 2 and not any(p.is_alive() for p in made)


@pytest.mark.parametrize("at_s", [0.3, 0.5, 0.8])
def test_interrupt_while_a_run_starts_is_one_line_and_130(at_s, tmp_path):
    (tmp_path / "small.yaml").write_text(SMALL)
    p = subprocess.Popen([sys.executable, "-m", "pamtwin", "run", "square-4bar", "--duration", "3", "-o", "x.mcap",
                          "--no-progress"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(at_s)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert "Traceback" not in err and "unexpected" not in err, err
    assert p.returncode in (130, 0), err     # 0: the run was over before the signal came
    if p.returncode == 130:
        assert err.count("\n") == 1 and "interrupted by signal 2" in err


def test_an_interrupt_turned_into_an_import_error_is_an_interrupt(monkeypatch, capsys):
    """A signal inside a C extension's import comes out as ImportError ("initialization failed")."""
    import importlib
    cli_main = importlib.import_module("pamtwin.cli.main")
    from pamtwin.cli import signals

    def broken(args):
        signals._received[0] = signal.SIGTERM              # what the handler records when the signal comes
        raise ImportError("initialization failed")
    monkeypatch.setattr(cli_main, "_cmd_scenarios", broken)
    try:
        assert cli_main.main(["scenarios"]) == 130
    finally:
        signals._received[0] = 0
    assert capsys.readouterr().err == "pamtwin: interrupted by signal 15 (SIGTERM)\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler     # the caller's handlers are back


# ---------------------------------------------------------------------------------------------------- plug-ins
class _Base:
    def __init__(self, ctx, **kw):
        pass

    def reset(self, *a):
        pass

    def step(self, t_s, *a):
        from pamtwin.run.plugins import ValveCommand
        return ValveCommand(5.0, 5.0)


def _plugin(step=None, reset=None, init=None):
    attrs = {}
    if step:
        attrs["step"] = lambda self, t_s, *a: step(t_s)
    if reset:
        attrs["reset"] = lambda self, *a: reset()
    if init:
        attrs["__init__"] = lambda self, ctx, **kw: init()
    return type("Plug", (_Base,), attrs)


def _boom(what):
    def f(*a):
        raise RuntimeError(f"boom in {what}")
    return f


def _exit(*a):
    sys.exit(0)


def _commands():
    from pamtwin.run.plugins import PressureCommand, TorqueCommand, ValveCommand
    return [
        (lambda t: ValveCommand(math.nan, 5.0), "returned ValveCommand with u1_v = nan: must be a finite number (V)"),
        (lambda t: ValveCommand(5.0, math.inf), "returned ValveCommand with u2_v = inf: must be a finite number (V)"),
        (lambda t: ValveCommand("5", 5.0), "returned ValveCommand with u1_v = '5': must be a number (V)"),
        (lambda t: ValveCommand(5.0 + 1j, 5.0), "u1_v = (5+1j): must be a number (V)"),
        (lambda t: ValveCommand(None, 5.0), "u1_v = None: must be a number (V)"),
        (lambda t: PressureCommand(math.nan, -1e9), "returned PressureCommand with p1_ref_pa = nan: must be a finite"),
        (lambda t: TorqueCommand(math.inf), "returned TorqueCommand with tau_nm = inf: must be a finite number (N m)"),
        (lambda t: TorqueCommand(np.float64("nan")), "tau_nm = "),
        (lambda t: (5.0, 5.0), "returned tuple; must return a ValveCommand"),
    ]


def _scenario(entry):
    from pamtwin.run.scenario import scenario_from_dict
    return scenario_from_dict({"name": "plug", "kind": "closed-loop", "duration_s": 0.05,
                               "reference": {"type": "constant", "value": 0.0},
                               "controller": {"type": "python", "entry": entry}})


@pytest.mark.parametrize("index", range(9))
def test_bad_command_stops_the_run_as_failed_naming_the_field(index, tmp_path):
    from pamtwin.log import read_log
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.plugins import PluginFailed
    command, message = _commands()[index]
    plug = _plugin(step=lambda t: command(t) if t >= 0.01 else _Base.step(None, t))
    with pytest.raises(PluginFailed) as err:
        run_scenario(_scenario(plug), tmp_path / "x.mcap", progress=False)
    text = str(err.value)
    assert isinstance(err.value, RunFailed) and message in text and "\n" not in text
    assert text.startswith("controller.entry = '") and ":Plug': " in text
    assert "step() at t = 0.0100 s" in text
    log = read_log(tmp_path / "x.mcap")
    assert log.status == "failed" and len(log) == 10


@pytest.mark.parametrize("where, plug, message", [
    ("__init__", dict(init=_boom("init")), "__init__ (the factory, called with the PluginContext and "
                                           "controller.settings) raised RuntimeError: boom in init"),
    ("__init__", dict(init=_exit), "__init__ (the factory, called with the PluginContext and controller.settings) "
                                   "called sys.exit(0)"),
    ("reset", dict(reset=_boom("reset")), "reset() raised RuntimeError: boom in reset"),
    ("reset", dict(reset=_exit), "reset() called sys.exit(0) (a plug-in must not end the process)"),
    ("step", dict(step=_boom("step")), "step() at t = 0.0000 s raised RuntimeError: boom in step"),
    ("step", dict(step=_exit), "step() at t = 0.0000 s called sys.exit(0)"),
])
def test_error_in_a_plugin_names_the_entry_the_method_and_the_exception(where, plug, message):
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.plugins import PluginFailed
    with pytest.raises(ScenarioError) as err:
        run_scenario(_scenario(_plugin(**plug)), None, progress=False)
    text = str(err.value)
    assert text.startswith("controller.entry = '") and message in text and "\n" not in text, text
    assert isinstance(err.value, PluginFailed) == (where != "__init__")   # during the run: a failed run


PLUGIN_MODULE = '''
import math, sys
from pamtwin.run.plugins import PressureCommand, TorqueCommand, ValveCommand

class Base:
    def __init__(self, ctx): pass
    def reset(self, *a): pass
    def step(self, t, *a): return ValveCommand(5.0, 5.0)

class InitBoom(Base):
    def __init__(self, ctx): raise RuntimeError("boom in init")

class StepBoom(Base):
    def step(self, t, *a):
        if t >= 0.02: raise RuntimeError("boom in step")
        return ValveCommand(5.0, 5.0)

class Deep(Base):
    def step(self, t, *a): return self.step(t, *a)

class ValveNan(Base):
    def step(self, t, *a): return ValveCommand(math.nan, 5.0) if t >= 0.02 else ValveCommand(5.0, 5.0)

class Exit0(Base):
    def step(self, t, *a): sys.exit(0)
'''


@pytest.mark.parametrize("entry, rc, message", [
    ("plug:InitBoom", 2, "controller.entry = 'plug:InitBoom': __init__ (the factory, called with the PluginContext "
                         "and controller.settings) raised RuntimeError: boom in init"),
    ("plug:StepBoom", 1, "controller.entry = 'plug:StepBoom': step() at t = 0.0200 s raised RuntimeError: "
                         "boom in step"),
    ("plug:Deep", 1, "controller.entry = 'plug:Deep': step() at t = 0.0000 s raised RecursionError: maximum recursion"),
    ("plug:ValveNan", 1, "controller.entry = 'plug:ValveNan': step() at t = 0.0200 s returned ValveCommand with "
                         "u1_v = nan: must be a finite number (V)"),
    ("plug:Exit0", 1, "controller.entry = 'plug:Exit0': step() at t = 0.0000 s called sys.exit(0)"),
    ("syntax:F", 2, "controller.entry = 'syntax:F': importing 'syntax' raised SyntaxError: "),
])
def test_plugin_failures_from_the_command_line(entry, rc, message, tmp_path):
    (tmp_path / "plug.py").write_text(PLUGIN_MODULE)
    (tmp_path / "syntax.py").write_text("x = (\n")
    (tmp_path / "s.yaml").write_text("name: plug\nkind: closed-loop\nduration_s: 0.05\n"
                                     "reference: {type: constant, value: 0}\n"
                                     f"controller: {{type: python, entry: '{entry}'}}\n")
    r = pamtwin("run", "s.yaml", "-o", "x.mcap", "--no-progress", cwd=tmp_path)
    assert r.returncode == rc and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith(f"pamtwin: error: {message}"), r.stderr
    if rc == 1 and "0.0200" in message:
        from pamtwin.log import read_log
        assert read_log(tmp_path / "x.mcap").status == "failed"


# ----------------------------------------------------------------------------------------------------- threads
def test_designs_in_threads_take_turns_each_on_one_blas_thread():
    """A design in a second thread while one runs waits for it, then runs on one BLAS thread too (threadpoolctl
    lets one Python thread at a time set OpenBLAS's limit: overlapping, the second's limit was ignored and the
    first one's exit restored two threads under it); afterwards the process's counts are those from before."""
    import threadpoolctl     # a dependency of the core (it pins BLAS threads in the designs)
    from controllers.threads import single_threaded

    def counts():
        return [p["num_threads"] for p in threadpoolctl.threadpool_info()]
    before = counts()
    first_in = threading.Event()
    seen = {}

    @single_threaded
    def design(name, hold_s=0.0):
        seen[name] = (time.monotonic(), counts())
        first_in.set()
        time.sleep(hold_s)
        seen[name + " end"] = time.monotonic()

    design("main")                                        # the main thread designs first, as a run would
    first_in.clear()
    t = threading.Thread(target=design, args=("first", 0.3))
    t.start()
    first_in.wait(10)
    design("second")
    t.join(10)
    assert seen["second"][0] >= seen["first end"]         # one design at a time
    for name in ("main", "first", "second"):
        assert seen[name][1] == [1] * len(before), name
    assert counts() == before


def _closed_loop_angles(duration_s=0.2):
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.scenario import load_scenario
    rows = []
    run_scenario(load_scenario("square-4bar", duration_s=duration_s), None, progress=False,
                 on_sample=lambda s: rows.append((s["angle_rad"], s["u1_v"], s["u2_v"])))
    return np.array(rows)


def test_closed_loop_runs_in_threads_are_bit_identical_to_sequential_ones():
    """Three closed-loop runs at once in one process, several times: each bit for bit the run made alone."""
    ref = _closed_loop_angles()
    for trial in range(4):
        out = [None] * 3
        start = threading.Barrier(3)

        def work(i):
            start.wait(10)
            out[i] = _closed_loop_angles()
        threads = [threading.Thread(target=work, args=(i,)) for i in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(120)
        for i, o in enumerate(out):
            assert o is not None and np.array_equal(o, ref), f"trial {trial}, thread {i}"


# ------------------------------------------------------------------------------------------------- concurrency
def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_file_lock_refuses_a_live_holder_and_takes_over_a_dead_one(tmp_path):
    from pamtwin.outputs import FileLock, OutputError
    lock = tmp_path / "x.lock"
    with FileLock(lock, "busy") as held:
        assert lock.read_text().strip() == str(os.getpid())
        with pytest.raises(OutputError, match=rf"^busy \(pid {os.getpid()}; lock file .*x.lock\)$"):
            FileLock(lock, "busy").acquire()
        assert held.held
    assert not lock.exists()                                   # removed on exit
    lock.write_text(f"{_dead_pid()}\n")                        # left by a process killed before it could remove it
    with FileLock(lock, "busy"):
        assert lock.read_text().strip() == str(os.getpid())
    assert not lock.exists() and list(tmp_path.iterdir()) == []
    lock.write_text("")                                        # made this instant, its pid not yet written
    with pytest.raises(OutputError, match="being made"):
        FileLock(lock, "busy").acquire()
    assert lock.exists()


def test_sweep_into_a_folder_in_use_is_refused_and_a_stale_lock_taken_over(tmp_path):
    from pamtwin.campaigns.runner import LOCK
    (tmp_path / "tiny.yaml").write_text(hostile_inputs.TINY_SWEEP)
    (tmp_path / "s").mkdir()
    lock = tmp_path / "s" / LOCK
    lock.write_text(f"{os.getpid()}\n")                        # a live sweep's
    r = pamtwin("sweep", "tiny.yaml", "-o", "s", "--max-runs", "0", "--no-progress", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith(f"pamtwin: error: -o s: in use by another sweep; wait for it to end or choose another "
                               f"folder (pid {os.getpid()}; lock file s/{LOCK})")
    assert lock.read_text() == f"{os.getpid()}\n" and sorted(p.name for p in (tmp_path / "s").iterdir()) == [LOCK]
    lock.write_text(f"{_dead_pid()}\n")                        # a sweep killed with SIGKILL left it
    r = pamtwin("sweep", "tiny.yaml", "-o", "s", "--max-runs", "0", "--no-progress", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert not lock.exists() and (tmp_path / "s" / "results.csv").is_file()


def test_sweep_lock_is_removed_when_the_sweep_is_interrupted(tmp_path, monkeypatch):
    from pamtwin.campaigns import runner

    def interrupted(*a, **k):
        assert (tmp_path / "s" / runner.LOCK).read_text().strip() == str(os.getpid())
        raise KeyboardInterrupt("interrupted by signal 15 (SIGTERM)")
    monkeypatch.setattr(runner, "_sweep_locked", interrupted)
    (tmp_path / "tiny.yaml").write_text(hostile_inputs.TINY_SWEEP)
    with pytest.raises(KeyboardInterrupt):
        runner.run_sweep(tmp_path / "tiny.yaml", tmp_path / "s", plots=False)
    assert not (tmp_path / "s").exists()                       # made by the sweep, left empty: removed


def test_two_sweeps_at_once_one_is_refused_and_the_table_holds_each_point_once(tmp_path):
    """Before the lock, both exited 0 and the table held every point twice."""
    from pamtwin.campaigns.runner import LOCK
    from pamtwin.campaigns.table import load_results
    (tmp_path / "tiny.yaml").write_text(hostile_inputs.TINY_SWEEP)
    first = subprocess.Popen([sys.executable, "-m", "pamtwin", "sweep", "tiny.yaml", "-o", "s", "--workers", "1",
                              "--no-progress"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        while not (tmp_path / "s" / LOCK).exists() and time.monotonic() - t0 < 60 and first.poll() is None:
            time.sleep(0.02)
        second = pamtwin("sweep", "tiny.yaml", "-o", "s", "--workers", "1", "--no-progress", cwd=tmp_path)
        out, err = first.communicate(timeout=240)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, err
    assert second.returncode == 2 and "in use by another sweep" in second.stderr, second.stderr
    assert len(load_results(tmp_path / "s" / "results.csv")) == 2
    assert not (tmp_path / "s" / LOCK).exists()


def test_two_runs_to_one_output_the_second_is_refused(tmp_path):
    """Before the lock both exited 0: they wrote into the same file and the first run's log was lost."""
    from pamtwin.log import read_log
    (tmp_path / "small.yaml").write_text(SMALL)
    first = subprocess.Popen([sys.executable, "-m", "pamtwin", "run", "small.yaml", "--duration", "60", "-o", "x.mcap",
                              "--no-progress"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        while not (tmp_path / ".x.mcap.lock").exists() and time.monotonic() - t0 < 60 and first.poll() is None:
            time.sleep(0.02)
        second = pamtwin("run", "small.yaml", "--duration", "0.5", "-o", "x.mcap", "--no-progress", cwd=tmp_path)
        out, err = first.communicate(timeout=240)
    finally:
        if first.poll() is None:
            first.kill()
    assert second.returncode == 2 and second.stderr.count("\n") == 1, second.stderr
    assert second.stderr.startswith("pamtwin: error: run log x.mcap: being written by another run; wait for it to "
                                    "end or choose another output (pid ")
    assert first.returncode == 0, err
    log = read_log(tmp_path / "x.mcap")
    assert log.status == "complete" and not log.recovered and len(log.signals["t_s"]) == 60000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.yaml", "x.mcap"]


# ----------------------------------------------------------------------------------------------------- full disk
def _fill_after(monkeypatch, n_bytes):
    """Every run log's file takes ``n_bytes``, then its writes fail as on a full disk."""
    import errno

    from pamtwin.log import writer
    real = writer._LogFile._write

    def write(self, data):
        if self.raw.tell() + len(data) > n_bytes:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, data)
    monkeypatch.setattr(writer._LogFile, "_write", write)


def _main(argv, capsys):
    from pamtwin.cli.main import main
    rc = main([str(a) for a in argv])
    return rc, capsys.readouterr().err


@pytest.mark.parametrize("limit", [0, 3000, 200_000])
def test_run_on_a_full_disk_is_one_line_exit_2_and_leaves_no_partial_log(limit, tmp_path, monkeypatch, capsys):
    """Before: 4,040 lines of `error logging message: McapError(Io(...` and the partial log left."""
    (tmp_path / "small.yaml").write_text(SMALL.replace("duration_s: 0.05", "duration_s: 5"))
    _fill_after(monkeypatch, limit)
    rc, err = _main(["run", tmp_path / "small.yaml", "-o", tmp_path / "x.mcap", "--no-progress"], capsys)
    assert rc == 2 and err.count("\n") == 1, err
    assert err.startswith(f"pamtwin: error: run log {tmp_path / 'x.mcap'}: cannot be written: No space left on "
                          f"device (ENOSPC), after ")
    assert err.rstrip().endswith("samples; the partial log was removed") or "after 1 sample;" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.yaml"]


def test_a_full_disk_keeps_the_log_it_would_have_replaced(tmp_path, monkeypatch, capsys):
    (tmp_path / "small.yaml").write_text(SMALL.replace("duration_s: 0.05", "duration_s: 5"))
    assert _main(["run", tmp_path / "small.yaml", "--duration", "0.05", "-o", tmp_path / "x.mcap",
                  "--no-progress"], capsys)[0] == 0
    before = (tmp_path / "x.mcap").read_bytes()
    _fill_after(monkeypatch, 20_000)
    rc, err = _main(["run", tmp_path / "small.yaml", "-o", tmp_path / "x.mcap", "--no-progress"], capsys)
    assert rc == 2 and err.count("\n") == 1 and err.rstrip().endswith(f"{tmp_path / 'x.mcap'} was kept as it was")
    assert (tmp_path / "x.mcap").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.yaml", "x.mcap"]


def test_import_and_replay_on_a_full_disk_are_one_line(tmp_path, monkeypatch, capsys):
    """Before: `unexpected RuntimeError: FoxgloveError` and a second line."""
    (tmp_path / "small.yaml").write_text(SMALL.replace("duration_s: 0.05", "duration_s: 3"))
    assert _main(["run", tmp_path / "small.yaml", "-o", tmp_path / "log.mcap", "--no-progress"], capsys)[0] == 0
    (tmp_path / "rec.csv").write_text("time,theta\n" + "".join(f"{k * 1e-3:.3f},{k * 1e-4:.4f}\n" for k in range(20000)))
    _fill_after(monkeypatch, 5000)
    for argv in (["import", tmp_path / "rec.csv", "--map", "time=t_s,theta=angle_rad", "-o", tmp_path / "x.mcap"],
                 ["replay", tmp_path / "log.mcap", "--mode", "open", "-o", tmp_path / "x.mcap"]):
        rc, err = _main(argv, capsys)
        assert rc == 2 and err.count("\n") == 1, err
        assert f"run log {tmp_path / 'x.mcap'}: cannot be written: No space left on device" in err
        assert not (tmp_path / "x.mcap").exists()


def test_an_episode_log_on_a_full_disk_is_one_clear_error(tmp_path, monkeypatch):
    """Before: a RuntimeError from the SDK."""
    pytest.importorskip("gymnasium")
    from pamtwin.envs import PamArmEnv
    from pamtwin.log.writer import LogWriteError
    _fill_after(monkeypatch, 5000)
    env = PamArmEnv("square-4bar", log=str(tmp_path / "ep-{episode}.mcap"), duration_s=1.0)
    env.reset(seed=0)
    with pytest.raises(LogWriteError, match=r"ep-0.mcap: cannot be written: No space left on device .*removed$"):
        for _ in range(1000):
            env.step(env.action_space.sample())
    assert not (tmp_path / "ep-0.mcap").exists()
    env.close()


def test_atomic_output_on_a_full_disk_names_the_output_and_keeps_the_old_file(tmp_path):
    import errno

    from pamtwin.outputs import OutputError, atomic_output
    target = tmp_path / "t.csv"
    target.write_text("old")
    with pytest.raises(OutputError, match=r"t.csv: cannot be written: No space left on device; the partial file "
                                          r"was removed; .*t.csv was kept as it was$"):
        with atomic_output(target) as tmp:
            tmp.write_text("partial")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]


def test_an_mp4_cut_short_is_not_complete(tmp_path):
    from pamtwin.render.video import mp4_complete

    def box(kind, body):
        return (8 + len(body)).to_bytes(4, "big") + kind + body
    whole = box(b"ftyp", b"isom" + b"\0" * 8) + box(b"moov", b"\1" * 100) + box(b"mdat", b"\2" * 5000)
    (tmp_path / "v.mp4").write_bytes(whole)
    assert mp4_complete(tmp_path / "v.mp4")
    for n in (0, 7, 30, 200, len(whole) - 1):
        (tmp_path / "v.mp4").write_bytes(whole[:n])
        assert not mp4_complete(tmp_path / "v.mp4"), n
    (tmp_path / "v.mp4").write_bytes(box(b"ftyp", b"isom") + box(b"mdat", b"\2" * 50))   # no index (moov)
    assert not mp4_complete(tmp_path / "v.mp4")


def _tmpfs_available() -> bool:
    import shutil
    if not shutil.which("unshare"):
        return False
    r = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=64k none /mnt 2>/dev/null || "
                        "mount -t tmpfs -o size=64k none /tmp"], capture_output=True)
    return r.returncode == 0


def _on_full_disk(size, argv, cwd):
    """``python -m pamtwin ARGV`` with ``cwd/full`` a tmpfs of ``size`` (a user namespace: no root needed);
    returns (exit status, stderr, the files left in full/)."""
    (cwd / "full").mkdir(exist_ok=True)
    script = ('mount -t tmpfs -o size="$1" none full || exit 99; shift; [ -e keep.mp4 ] && cp keep.mp4 full/v.mp4; '
              '"$@"; rc=$?; echo "::files $(ls -A full | tr "\\n" " ")"; '
              '[ -e keep.mp4 ] && cmp -s keep.mp4 full/v.mp4 && echo "::same"; exit $rc')
    r = subprocess.run(["unshare", "-rm", "sh", "-c", script, "sh", size, sys.executable, "-m", "pamtwin",
                        *map(str, argv)], cwd=cwd, capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl")))
    files = next((ln.split()[1:] for ln in r.stdout.splitlines() if ln.startswith("::files")), None)
    if "::same" in r.stdout.splitlines():
        files = [f + " (unchanged)" if f == "v.mp4" else f for f in files]
    return r.returncode, r.stderr, files


@pytest.mark.skipif(not _tmpfs_available(), reason="needs unshare -rm and tmpfs in a user namespace")
def test_a_real_full_disk_run(tmp_path):
    """On a real full device (a 64 KiB tmpfs): one line, exit 2, no partial log left."""
    (tmp_path / "small.yaml").write_text(SMALL.replace("duration_s: 0.05", "duration_s: 5"))
    rc, err, files = _on_full_disk("64k", ["run", "small.yaml", "-o", "full/x.mcap", "--no-progress"], tmp_path)
    assert rc == 2 and err.count("\n") == 1 and "No space left on device" in err and files == [], err


@pytest.mark.skipif(not _tmpfs_available(), reason="needs unshare -rm and tmpfs in a user namespace")
def test_a_render_on_a_real_full_disk_keeps_the_existing_video(tmp_path, gl):
    """A render over an existing video on a full device: the video survives (before: exit 0 with an unplayable
    file in its place)."""
    (tmp_path / "small.yaml").write_text(SMALL.replace("duration_s: 0.05", "duration_s: 5"))
    r = pamtwin("render", "small.yaml", "-o", "keep.mp4", "--end", "0.1", "--size", "320x180", "--no-progress",
                cwd=tmp_path, env=dict(os.environ, MUJOCO_GL=gl))
    assert r.returncode == 0, r.stderr
    before = (tmp_path / "keep.mp4").read_bytes()
    rc, err, files = _on_full_disk(f"{len(before) // 1024 + 8}k", ["render", "small.yaml", "-o", "full/v.mp4",
                                                                    "--end", "1", "--size", "320x180", "--no-progress"],
                                   tmp_path)
    assert rc == 2 and err.count("\n") == 1, err
    assert err.startswith("pamtwin: error: -o full/v.mp4: the video could not be written: ") and \
        err.rstrip().endswith("the partial file was removed; full/v.mp4 was kept as it was"), err
    assert files == ["v.mp4 (unchanged)"]


# ----------------------------------------------------------------------------------------------------------- Gym
_BAD_ACTIONS = [
    ("abc", "a str"), ({"u": 1}, "a dict"), ([1.0, 2.0, 3.0], "of shape (3,)"), ([[1.0, 2.0]], "of shape (1, 2)"),
    (np.array([1 + 2j, 3]), "of dtype complex128"), ([True, False], "of dtype bool"), ([[1], [2, 3]], "not an array"),
    ([math.inf, 1.0], "not finite"), ([1.0, math.nan], "not finite"), (5.0, "of shape ()"), (None, "of dtype object"),
    ("x" * 500, "a str"),
]


@pytest.mark.parametrize("action, why", _BAD_ACTIONS, ids=[w + f" {i}" for i, (_, w) in enumerate(_BAD_ACTIONS)])
def test_a_bad_action_is_refused_in_one_line_and_the_episode_goes_on(action, why):
    """Before: raw TypeError/ValueError from inside the step, and a complex action cut to its real part."""
    pytest.importorskip("gymnasium")
    from pamtwin.envs import PamArmEnv
    from pamtwin.errors import ActionError
    env = PamArmEnv("square-4bar", duration_s=0.05)
    env.reset(seed=0)
    env.step([5.0, 5.0])
    with pytest.raises(ActionError) as e:
        env.step(action)
    msg = str(e.value)
    assert msg.startswith("action = ") and f": {why}" in msg and "\n" not in msg and len(msg) < 200, msg
    assert "must be 2 finite real numbers, shape (2,), within [0..10, 0..10] (voltage mode" in msg
    assert env.step([6.0, 4.0])[4]["t_s"] == pytest.approx(2e-3)    # the episode went on where it was
    env.close()


def test_actions_of_the_space_and_out_of_bounds_ones_are_taken_clipped():
    pytest.importorskip("gymnasium")
    from pamtwin.envs import PamArmEnv
    env = PamArmEnv("square-4bar", duration_s=0.05)
    env.reset(seed=0)
    for action, u in [([1e300, -1e300], [10.0, 0.0]), (np.array([1, 2]), [1.0, 2.0]),
                      (np.array([3.5, 4.5], np.float32), [3.5, 4.5]), ((7, 8), [7.0, 8.0])]:
        env.step(action)
        assert env.command.u_v == u
    env.close()
    res = PamArmEnv("square-4bar", "residual", duration_s=0.05)
    res.reset(seed=0)
    res.step(0.5)                                    # a plain number where the space is (1,)
    res.step(np.array([99.0]))
    assert res.command.u_v is not None
    res.close()


def test_reset_step_and_render_after_close_are_a_clear_error():
    """Before: reset() after close() gave AttributeError."""
    gymnasium = pytest.importorskip("gymnasium")
    from pamtwin.envs import PamArmEnv
    env = PamArmEnv("square-4bar", duration_s=0.05)
    env.reset(seed=0)
    env.close()
    env.close()                                      # twice: nothing
    for call, name in [(lambda: env.reset(seed=0), "reset"), (lambda: env.step([1.0, 1.0]), "step"),
                       (env.render, "render")]:
        with pytest.raises(gymnasium.error.ClosedEnvironmentError, match=rf"^{name}\(\): the environment was "
                                                                          rf"closed; make a new one$"):
            call()


def test_an_env_left_unclosed_at_interpreter_exit_is_silent(tmp_path):
    pytest.importorskip("gymnasium")
    code = ("from pamtwin.envs import PamArmEnv\n"
            "env = PamArmEnv('square-4bar', log='ep-{episode}.mcap', duration_s=1)\n"
            "env.reset(seed=0)\n"
            "for _ in range(50):\n    env.step(env.action_space.sample())\n"
            "env.me = env\n"                                  # a cycle: collected at exit, not by its count
            "steps = env._steps\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    from pamtwin.log import read_log
    assert read_log(tmp_path / "ep-0.mcap").status in ("interrupted", "complete")


# ------------------------------------------------------------------------------------------- no content echoed
def test_messages_quote_a_key_only_as_a_short_name():
    from pamtwin.errors import key_name, names_list, short, short_repr
    assert key_name("payload_kg") == "payload_kg" and key_name("Time (s)") == "Time (s)"
    assert key_name("k" * 100) == "k" * 39 + "\u2026"
    assert key_name("root:x:0:0:root:/root:/bin/bash") == "<a key of 31 characters that is not a name>"
    assert key_name("a$b", what="column") == "<a column of 3 characters that is not a name>"
    assert short("v" * 61) == "v" * 59 + "\u2026" and short_repr("abc") == "'abc'"
    assert short_repr(np.zeros((2, 2))) == "array([[0., 0.], [0., 0.]])"      # a message stays one line
    assert names_list(["t", "root:x:0"] + [f"c{i}" for i in range(20)]).endswith(", ... (22 in all)")


@pytest.mark.parametrize("text", [hostile_inputs.SHADOW, hostile_inputs.PASSWD, "just one line " + "s3cr3t\n",
                                  "- root:" + "s3cr3t\n", "k" * 50 + "s3cr3t: 1\n"])
def test_a_file_that_is_not_pamtwins_is_refused_without_its_content(text, tmp_path):
    from pamtwin.errors import PamtwinError
    from pamtwin.params import load_params
    from pamtwin.run.scenario import load_scenario
    path = tmp_path / "f.yaml"
    path.write_text(text)
    for load in (load_scenario, load_params):
        with pytest.raises(PamtwinError) as e:
            load(path)
        assert "s3cr3t" not in str(e.value) and "\n" not in str(e.value), str(e.value)


# -------------------------------------------------------------------------- before the first sample; replay's log
def test_a_run_failing_before_its_first_sample_leaves_no_file_and_keeps_an_earlier_log(tmp_path):
    """Before: a log finalized with no sample, which the project's own reader refused."""
    from pamtwin.log import read_log
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.plugins import PluginFailed
    out = tmp_path / "x.mcap"
    with pytest.raises(PluginFailed, match="reset"):
        run_scenario(_scenario(_plugin(reset=_boom("reset"))), out, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    run_scenario(_scenario(_plugin()), out, progress=False)
    before = out.read_bytes()
    with pytest.raises(PluginFailed, match=r"step\(\) at t = 0.0000 s"):
        run_scenario(_scenario(_plugin(step=_boom("step"))), out, progress=False)
    assert out.read_bytes() == before and read_log(out).status == "complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.mcap"]


def test_a_run_interrupted_before_its_first_sample_says_no_log_was_written(tmp_path, capsys):
    (tmp_path / "plug.py").write_text("from pamtwin.run.plugins import ValveCommand\n"
                                      "class Stop:\n    def __init__(self, ctx): pass\n"
                                      "    def reset(self, *a): raise KeyboardInterrupt('interrupted by signal 2 "
                                      "(SIGINT)')\n    def step(self, t, *a): return ValveCommand(5.0, 5.0)\n")
    (tmp_path / "s.yaml").write_text("name: plug\nkind: closed-loop\nduration_s: 0.05\n"
                                     "reference: {type: constant, value: 0}\n"
                                     "controller: {type: python, entry: 'plug:Stop'}\n")
    sys.path.insert(0, str(tmp_path))
    try:
        rc, err = _main(["run", tmp_path / "s.yaml", "-o", tmp_path / "x.mcap", "--no-progress"], capsys)
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("plug", None)
    assert rc == 130 and err.count("\n") == 1 and err.rstrip().endswith("no log was written"), err
    assert not (tmp_path / "x.mcap").exists()


def test_a_diverging_replay_leaves_its_log_finalized_as_run_does(tmp_path, monkeypatch, capsys):
    """Before: no log at all."""
    from pamtwin.errors import SimulationDiverged
    from pamtwin.log import read_log
    from pamtwin.twin.core import Twin
    (tmp_path / "small.yaml").write_text(SMALL.replace("duration_s: 0.05", "duration_s: 0.5"))
    assert _main(["run", tmp_path / "small.yaml", "-o", tmp_path / "log.mcap", "--no-progress"], capsys)[0] == 0
    real = Twin.step
    calls = [0]

    def step(self, *a, **k):
        calls[0] += 1
        if calls[0] > 200:
            raise SimulationDiverged(calls[0] * 1e-3, "the test's divergence")
        return real(self, *a, **k)
    monkeypatch.setattr(Twin, "step", step)
    rc, err = _main(["replay", tmp_path / "log.mcap", "--mode", "open", "-o", tmp_path / "r.mcap"], capsys)
    assert rc == 1 and err.count("\n") == 1 and "simulation diverged at t = 0.2010 s" in err, err
    log = read_log(tmp_path / "r.mcap")
    assert log.status == "diverged" and "the test's divergence" in log.metadata["pamtwin.status"]["reason"]
    assert len(log) == 201 and log.source == "twin"
