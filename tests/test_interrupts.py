"""Interrupts keep their promise: the log is finalized with an ``interrupted`` status, exit 130, one line,
no process left behind; a log that already exists is replaced only by a finalized one."""
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pamtwin.log import RunLogWriter, read_log
from pamtwin.outputs import OutputError



def _processes_naming(text: str) -> list[int]:
    """Process ids whose command line holds ``text``."""
    out = []
    for p in pathlib.Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                if text.encode() in (p / "cmdline").read_bytes():
                    out.append(int(p.name))
            except OSError:
                pass
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_render_interrupted_in_the_parent_alone(gl, tmp_path, signum):
    """The render child (started because this parent has no MUJOCO_GL) is told once, finalizes, and is gone."""
    out, log = tmp_path / "v.mp4", tmp_path / "run.mcap"
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["PAMTWIN_RENDER_BACKENDS"] = gl
    proc = subprocess.Popen([sys.executable, "-m", "pamtwin", "render", "open-loop-chirp", "--duration", "60",
                             "--size", "320x240", "-o", str(out), "--log", str(log), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)     # a group of its own: only the parent gets the signal
    try:
        deadline = time.monotonic() + 120
        while not (log.exists() and log.stat().st_size > 64 * 1024):   # the child is in the loop, a chunk written
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the render child never started its run"
            time.sleep(0.05)
        assert _processes_naming(str(out)), "no render child"
        os.kill(proc.pid, signum)                 # the parent alone
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"interrupted by signal {int(signum)}" in lines[0] and "finalized" in lines[0], err
    deadline = time.monotonic() + 10
    while _processes_naming(str(out)) and time.monotonic() < deadline:   # the child may still be reaped
        time.sleep(0.05)
    assert not _processes_naming(str(out)), "the render child was left running"
    r = read_log(log)
    assert not r.recovered and r.status == "interrupted"
    assert 0 < len(r) < 60_000 and np.all(np.diff(r.signals["t_s"]) > 0)
    assert not out.exists()                                    # no half video under the output's name
    deadline = time.monotonic() + 10     # the encoder (ffmpeg, a process of its own) may still be closing
    while [p for p in tmp_path.iterdir() if p.name.startswith(".")] and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert not left, left                                      # nor beside it


@pytest.fixture
def busy_machine():
    """Two busy-loop processes for the length of a test: the machine's cores are taken, as under load."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    yield
    for p in procs:
        p.kill()
        p.wait()


def _finalized_mcap(path) -> dict | None:
    """The ``pamtwin.status`` record of a finalized MCAP file (summary and footer there), else None."""
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        reader = make_reader(f)
        if reader.get_summary() is None:
            return None
        return next((dict(m.metadata) for m in reader.iter_metadata() if m.name == "pamtwin.status"), None)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("where,when,existing", [("child", "loop", False), ("child", "log made", False),
                                                 ("child", "log made", True), ("in process", "log made", False)])
def test_render_interrupted_under_load_reports_the_logs_real_state(gl, tmp_path, busy_machine, where, when,
                                                                     existing):
    """On a busy machine, a SIGINT as soon as the log file appears (the job may still be setting up) or once it
    is in the loop: the log is finalized (read back, not assumed), and the one line says what is there."""
    out, log = tmp_path / "v.mp4", tmp_path / "run.mcap"
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["PAMTWIN_RENDER_BACKENDS"] = gl
    if where == "in process":
        env["MUJOCO_GL"] = gl
    before = None
    if existing:                      # a log of an earlier run at that path: not to be taken for this one's
        _write(log, 10).close()
        before = log.stat().st_mtime_ns, log.stat().st_ino
    proc = subprocess.Popen([sys.executable, "-m", "pamtwin", "render", "open-loop-chirp", "--duration", "60",
                             "--size", "320x240", "-o", str(out), "--log", str(log), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 240

        def started() -> bool:     # the run's log exists: a new one in place, or beside an existing one
            made = list(tmp_path.glob(".run.mcap.*.part")) if existing else [log]
            try:
                return bool(made) and made[0].exists() and (when != "loop" or made[0].stat().st_size > 64 * 1024)
            except FileNotFoundError:
                return False
        while not started():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the render never started its run"
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "render interrupted by signal 2" in lines[0], err
    line = lines[0]
    assert f"{out} was not written" in line and not out.exists()
    if existing and (log.stat().st_mtime_ns, log.stat().st_ino) == before:
        assert f"no log was written ({log} is as it was)" in line, line   # the old log is not this run's
        return
    if not log.exists():              # interrupted before its first sample: no log, and the line says so
        assert "no log was written" in line, line
        return
    status = _finalized_mcap(log)
    assert status is not None and status["status"] == "interrupted", (line, status)   # finalized, under load too
    n = int(status["samples"])
    assert n > 0, (line, status)      # a log stopped before its first sample is not left (none a reader accepts)
    r = read_log(log)
    assert not r.recovered and r.status == "interrupted" and len(r) == n
    assert f"the log {log} was finalized (status interrupted, {n} samples)" in line, line


_SLOW_CHILD = """
import json, signal, sys, time
def stop(signum, frame):
    time.sleep(2.5)                            # a finalization that takes a while (a busy machine)
    open(sys.argv[-1], "w").write(json.dumps({"kind": "interrupted", "error": "finalized after 2.5 s"}))
    sys.exit(130)
signal.signal(signal.SIGINT, stop)
time.sleep(60)
"""


def test_the_render_parent_gives_its_child_the_whole_grace_period(monkeypatch):
    """The parent passes an interrupt on and waits up to CHILD_GRACE_S for the child to finalize; it killed
    the child after about 1 s instead (the wait under way kept its own timeout), which a loaded machine hit."""
    from pamtwin.render import backend
    real = subprocess.Popen

    def slow_child(cmd, **kw):                 # the render child, replaced by one slow to finalize
        return real([sys.executable, "-c", _SLOW_CHILD, cmd[-1]], **kw)
    monkeypatch.setattr(backend.subprocess, "Popen", slow_child)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.monotonic()
    try:
        report, signum = backend.run_child("{}", "egl")
    finally:
        timer.cancel()
    assert signum == signal.SIGINT
    assert report == {"kind": "interrupted", "error": "finalized after 2.5 s"}, report
    assert 2.5 < time.monotonic() - t0 < backend.CHILD_GRACE_S


_SIGNAL_WHILE = """
import os, signal, sys
import pamtwin.log.writer as writer
import pamtwin.render.jobs as jobs
where = sys.argv.pop(1)
cls = writer.RunStream if where == "log being made" else jobs.FrameGrabber
made = cls.__init__
def init(self, *a, **k):
    os.kill(os.getpid(), signal.SIGINT)          # the interrupt lands here, once
    cls.__init__ = made
    made(self, *a, **k)
cls.__init__ = init
from pamtwin.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("where", ["log being made", "before the loop"])
def test_render_interrupted_while_it_sets_up_its_log(gl, tmp_path, where):
    """A SIGINT while the log is being made, or just after (before the loop): no log is left (one without a
    sample is not a log the reader accepts), and the line says so; before, the interrupt left a half-made
    file the line called finalized, and then a finalized one that held no sample."""
    out, log = tmp_path / "v.mp4", tmp_path / "run.mcap"
    env = dict(os.environ, MUJOCO_GL=gl, PAMTWIN_RENDER_BACKENDS=gl)
    proc = subprocess.run([sys.executable, "-c", _SIGNAL_WHILE, where, "render", "open-loop-chirp", "--duration", "2",
                           "--size", "64x48", "-o", str(out), "--log", str(log), "--no-progress"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 130, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pamtwin: render interrupted by signal 2"), proc.stderr
    assert f"{out} was not written; no log was written" in lines[0], lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def _write(path, n, status="complete"):
    w = RunLogWriter(path, {"name": "t"}, {})
    for k in range(n):
        w.write_sample({"t_s": k * 1e-3, "angle_rad": 0.0, "angle_ref_rad": 0.0, "velocity_rad_s": 0.0,
                        "p1_pa": 2e5, "p2_pa": 2e5, "p1_ref_pa": 2e5, "p2_ref_pa": 2e5, "u1_v": 5.0, "u2_v": 5.0,
                        "f1_n": 0.0, "f2_n": 0.0, "payload_kg": 0.0, "s1_m": 0.4, "s2_m": 0.4})
    return w


def test_an_existing_log_is_replaced_only_when_the_new_one_is_finalized(tmp_path):
    target = tmp_path / "run.mcap"
    _write(target, 5).close()
    old = target.read_bytes()
    w = _write(target, 3000)
    assert target.read_bytes() == old                          # still the old, whole log while the new one runs
    w.close(status="interrupted", reason="interrupted by signal 15", t_end_s=3.0)
    r = read_log(target)
    assert (len(r), r.status, r.recovered) == (3000, "interrupted", False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


def test_a_new_log_is_written_in_place(tmp_path):
    """A killed run leaves its chunks at the target path (recoverable): nothing beside it."""
    target = tmp_path / "run.mcap"
    w = _write(target, 3000)
    assert target.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [".run.mcap.lock", "run.mcap"]   # and its writer's lock
    w.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


def test_a_log_never_replaces_another_kind_of_file(tmp_path):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: s\n")
    with pytest.raises(OutputError, match="not an MCAP file"):
        RunLogWriter(scenario, {}, {})
    assert scenario.read_text() == "name: s\n"


def test_a_signal_during_finalization_waits_for_it(tmp_path, monkeypatch):
    """SIGINT while close() finishes the file is held until the file is whole, then raised."""
    from pamtwin.log.writer import RunStream
    target = tmp_path / "run.mcap"
    w = _write(target, 2000)
    finish = RunStream.close

    def finish_with_a_signal(self, *args):
        os.kill(os.getpid(), signal.SIGINT)        # arrives in the middle of the finalization
        finish(self, *args)
    monkeypatch.setattr(RunStream, "close", finish_with_a_signal)
    with pytest.raises(KeyboardInterrupt, match="signal 2"):
        w.close(status="interrupted", reason="first signal", t_end_s=2.0)
    r = read_log(target)
    assert (r.status, r.recovered, len(r)) == ("interrupted", False, 2000)


@pytest.mark.parametrize("signum,gap_s", [(signal.SIGTERM, 0.0), (signal.SIGTERM, 0.002), (signal.SIGINT, 0.0),
                                          (signal.SIGINT, 0.002)], ids=["TERM-TERM", "TERM-2ms-TERM", "INT-INT",
                                                                         "INT-2ms-INT"])
def test_run_interrupted_twice_in_quick_succession(tmp_path, signum, gap_s):
    """The second signal lands in the finalization or after it: it waits; the run still exits 130 with one line."""
    out = tmp_path / "run.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "pamtwin", "run", "open-loop-chirp", "--duration", "60", "-o",
                             str(out), "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not (out.exists() and out.stat().st_size > 128 * 1024):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.02)
        os.kill(proc.pid, signum)
        time.sleep(gap_s)
        os.kill(proc.pid, signum)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert len(err.strip().splitlines()) == 1 and "run interrupted by signal" in err, err
    r = read_log(out)
    assert (r.status, r.recovered) == ("interrupted", False)
