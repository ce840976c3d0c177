"""Try bad inputs on every subcommand and tabulate how the command line answers.

Each case runs ``python -m pamtwin ...`` in a scratch folder and is
classified as: ``clean`` (exit 2, one line on stderr, no traceback),
``traceback`` (a Python traceback reached the user), ``exit N`` (any
other exit status where an error was due), ``destroyed`` (an input file
changed or vanished), ``unbounded`` (still running at the time limit), ``orphans`` (processes
of its session still running after it exited), ``echoed`` (a message quoted
the content of a file that is not pamtwin's: :data:`SECRET`).
The table of ``tests/test_error_boundary.py`` is this one::

    python tools/hostile_inputs.py            # every case, a table per subcommand
    python tools/hostile_inputs.py run bench  # only these subcommands
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile

#: a scenario small enough to run in a fraction of a second
SMALL_SCENARIO = """name: small
kind: open-loop
duration_s: 0.05
valves: [{type: constant, value: 5.5}, {type: mirror, of: 0}]
"""
#: its name gives `pamtwin run named.yaml` the default output notes.mcap, which is a text file here
NAMED_SCENARIO = SMALL_SCENARIO.replace("name: small", "name: notes")
#: a sweep with an axis of 1e9 points
BIG_SWEEP = """name: big
base: open-loop-steps
grid:
  - payload.mass_kg: {linspace: [0, 1, 1000000000]}
"""
#: a valid two-point sweep
TINY_SWEEP = """name: tiny
base: open-loop-steps
grid:
  - payload.mass_kg: [0, 1]
"""
MAP = ("--map", "time=t_s,theta=angle_rad")
#: a string that stands for a secret in files that are not pamtwin's: no message may echo it
SECRET = "s3cr3t"
#: the first lines of a password file (read as a scenario, parameters, a sweep or a CSV)
SHADOW = f"root:$6${SECRET}salt$0123456789abcdefghijklmnopqrstuvwxyzABCDEF:19000:0:99999:7:::\ndaemon:*:19000:0:99999:7:::\n"
PASSWD = f"root:x:0:0:{SECRET}:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n"
NOT_UTF8 = b"name: \xff\xfe bad\n\x80\x81\n"


def alias_bomb(levels: int = 9, width: int = 9) -> str:
    """YAML anchors and aliases, each level nine of the one before ("billion laughs"): 9**9 strings from
    about 500 bytes."""
    lines = ["a0: &a0 [" + ", ".join(['"lol"'] * width) + "]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]" for i in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


#: the small scenario with an alias bomb in its controller settings (a free-form mapping: any key accepted)
BOMB_SCENARIO = (SMALL_SCENARIO + "controller:\n  settings:\n    "
                 + alias_bomb().replace("\n", "\n    ").rstrip() + "\n")
#: a parameter file that is only an alias bomb (under unknown keys)
BOMB_PARAMS = alias_bomb()
#: a sweep whose fixed overrides hold an alias bomb (a value of the payload's key, checked later)
BOMB_SWEEP = TINY_SWEEP + "sets:\n  payload.mass_kg:\n    " + alias_bomb().replace("\n", "\n    ").rstrip() + "\n"
#: collections nested 5000 deep in 10 KB
DEEP_SCENARIO = SMALL_SCENARIO + "params: " + "[" * 5000 + "]" * 5000 + "\n"
#: an integer of 5000 digits
BIG_INT_SCENARIO = SMALL_SCENARIO.replace("duration_s: 0.05", "duration_s: " + "9" * 5000)
#: three rows spanning 1e4 s: resampled at 1 ms, 1e7 samples
SPAN_CSV = "time,theta\n0,0\n5000,0.1\n10000,0.2\n"


@dataclasses.dataclass(frozen=True)
class Case:
    command: str          # subcommand
    label: str            # what is wrong
    argv: tuple           # arguments after the subcommand; {d} is the scratch folder
    inputs: tuple = ()    # files (relative to the scratch folder) that must survive unchanged


def _c(command, label, *argv, inputs=()):
    return Case(command, label, tuple(argv), tuple(inputs))


CASES: tuple[Case, ...] = (
    _c("run", "output folder missing", "small.yaml", "-o", "{d}/nodir/x.mcap", "--no-progress"),
    _c("run", "output under a file", "small.yaml", "-o", "{d}/small.yaml/x.mcap", "--no-progress", inputs=["small.yaml"]),
    _c("run", "output is a directory", "small.yaml", "-o", "{d}/dir.mcap", "--no-progress"),
    _c("run", "output = scenario", "small.yaml", "-o", "{d}/small.yaml", "--no-progress", inputs=["small.yaml"]),
    _c("run", "output = parameter file", "small.yaml", "--params", "{d}/params.yaml", "-o", "{d}/params.yaml",
       "--no-progress", inputs=["params.yaml"]),
    _c("run", "scenario not UTF-8", "{d}/bad.yaml", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "scenario is an MCAP", "{d}/log.mcap", "-o", "{d}/x.mcap", "--no-progress", inputs=["log.mcap"]),
    _c("run", "parameters not UTF-8", "small.yaml", "--params", "{d}/bad.yaml", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "duration nan", "small.yaml", "--duration", "nan", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "duration inf", "small.yaml", "--duration", "inf", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "duration -1", "small.yaml", "--duration", "-1", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "duration 1e-9 (no sample)", "small.yaml", "--duration", "1e-9", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "all-zero volume polynomial", "small.yaml", "--set", "params.muscle.volume_coeffs=[0,0,0,0]",
       "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "absurd gravity", "small.yaml", "--set", "params.arm.gravity_m_s2=-1e300", "-o", "{d}/x.mcap",
       "--no-progress"),
    _c("run", "force gain <= 0 (no allocation)", "square-4bar", "--duration", "0.05", "--set",
       "params.muscle.force_coeffs=[-0.001,0,0,0,0,0]", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "default output is not a log", "{d}/named.yaml", "--no-progress", inputs=["notes.mcap"]),
    _c("run", "output = parameter file via --set", "small.yaml", "--set", "params.arm.payload_kg=1", "--params",
       "{d}/params.yaml", "-o", "{d}/params.yaml", "--no-progress", inputs=["params.yaml"]),
    _c("import", "output = input", "{d}/rec.csv", *MAP, "-o", "{d}/rec.csv", inputs=["rec.csv"]),
    _c("import", "output folder missing", "{d}/rec.csv", *MAP, "-o", "{d}/nodir/x.mcap"),
    _c("import", "input not UTF-8", "{d}/bad.yaml", "-o", "{d}/x.mcap"),
    _c("import", "dt 1e-12", "{d}/rec.csv", *MAP, "--dt", "1e-12", "-o", "{d}/x.mcap"),
    _c("import", "const nan", "{d}/rec.csv", *MAP, "--const", "payload_kg=nan", "-o", "{d}/x.mcap"),
    _c("import", "all-NaN column", "{d}/rec.csv", "--map", "time=t_s,theta=angle_rad,empty=velocity_rad_s",
       "-o", "{d}/x.mcap", inputs=["rec.csv"]),
    _c("import", "output = parameter file", "{d}/rec.csv", *MAP, "--params", "{d}/params.yaml", "-o",
       "{d}/params.yaml", inputs=["params.yaml", "rec.csv"]),
    _c("import", "output is another log", "{d}/rec.csv", *MAP, "-o", "{d}/small.yaml", inputs=["small.yaml"]),
    _c("export", "output = input", "{d}/log.mcap", "-o", "{d}/log.mcap", inputs=["log.mcap"]),
    _c("export", "output is a directory", "{d}/log.mcap", "-o", "{d}/dir.csv", inputs=["log.mcap"]),
    _c("export", "input is YAML", "{d}/small.yaml", "-o", "{d}/x.csv", inputs=["small.yaml"]),
    _c("replay", "output = input", "{d}/log.mcap", "--mode", "open", "-o", "{d}/log.mcap", inputs=["log.mcap"]),
    _c("replay", "output under a file", "{d}/log.mcap", "--mode", "open", "-o", "{d}/log.mcap/x.mcap",
       inputs=["log.mcap"]),
    _c("replay", "time does not increase", "{d}/stuck.mcap", "--mode", "open", "-o", "{d}/x.mcap",
       inputs=["stuck.mcap"]),
    _c("replay", "output = parameter file", "{d}/log.mcap", "--mode", "open", "--params", "{d}/params.yaml", "-o",
       "{d}/params.yaml", inputs=["log.mcap", "params.yaml"]),
    _c("fit", "output = input", "{d}/log.mcap", "--fit", "friction", "-o", "{d}/log.mcap", inputs=["log.mcap"]),
    _c("fit", "max-nfev 0", "{d}/log.mcap", "--fit", "friction", "--max-nfev", "0", "-o", "{d}/f.yaml",
       inputs=["log.mcap"]),
    _c("fit", "nominal length -1", "{d}/rec.csv", "--fit", "force", "--nominal-length", "-1", "-o", "{d}/f.yaml",
       inputs=["rec.csv"]),
    _c("fit", "output = parameter file", "{d}/log.mcap", "--fit", "friction", "--params", "{d}/params.yaml", "-o",
       "{d}/params.yaml", inputs=["log.mcap", "params.yaml"]),
    _c("fit", "plot folder under a file", "{d}/log.mcap", "--fit", "friction", "--plot", "{d}/small.yaml/p", "-o",
       "{d}/f.yaml", inputs=["log.mcap", "small.yaml"]),
    _c("compare", "plot folder under a file", "{d}/log.mcap", "{d}/log.mcap", "--plot", "{d}/small.yaml/p",
       inputs=["log.mcap", "small.yaml"]),
    _c("compare", "input not UTF-8 / not MCAP", "{d}/bad.yaml", "{d}/log.mcap", inputs=["log.mcap"]),
    _c("compare", "plot folder = input", "{d}/log.mcap", "{d}/log.mcap", "--plot", "{d}/log.mcap",
       inputs=["log.mcap"]),
    _c("metrics", "start nan", "{d}/log.mcap", "--start", "nan", inputs=["log.mcap"]),
    _c("metrics", "input is YAML", "{d}/small.yaml", inputs=["small.yaml"]),
    _c("metrics", "pressure-only recording", "{d}/pressure.mcap", inputs=["pressure.mcap"]),
    _c("metrics", "start after the end", "{d}/log.mcap", "--start", "1e9", inputs=["log.mcap"]),
    _c("report", "output under a file", "-o", "{d}/small.yaml/r", "--only", "square-4bar", "--no-progress",
       inputs=["small.yaml"]),
    _c("report", "only an unknown experiment", "-o", "{d}/r", "--only", "nosuch", "--no-progress"),
    _c("report", "output = input (a file)", "-o", "{d}/small.yaml", "--only", "square-4bar", "--no-progress",
       inputs=["small.yaml"]),
    _c("render", "output is a directory", "{d}/log.mcap", "-o", "{d}/dir.png", "--frame", "0.01", "--no-progress", inputs=["log.mcap"]),
    _c("render", "output folder missing", "{d}/log.mcap", "-o", "{d}/nodir/x.png", "--frame", "0.01",
       "--no-progress", inputs=["log.mcap"]),
    _c("render", "log = scenario", "{d}/small.yaml", "-o", "{d}/x.mp4", "--log", "{d}/small.yaml", "--no-progress",
       inputs=["small.yaml"]),
    _c("render", "output = input (a PNG still)", "{d}/small.yaml", "-o", "{d}/still.png", "--frame", "0.01",
       "--params", "{d}/still.png", "--no-progress", inputs=["still.png"]),
    _c("sweep", "sweep file not UTF-8", "{d}/bad.yaml", "-o", "{d}/s", "--no-progress"),
    _c("sweep", "output under a file", "robustness", "-o", "{d}/small.yaml/s", "--no-progress", "--max-runs", "1",
       inputs=["small.yaml"]),
    _c("sweep", "output = input", "{d}/tiny.yaml", "-o", "{d}/tiny.yaml", "--no-progress", inputs=["tiny.yaml"]),
    _c("sweep", "axis of 1e9 points", "{d}/big.yaml", "-o", "{d}/s", "--no-progress", inputs=["big.yaml"]),
    _c("sweep", "folder holds another CSV", "robustness", "-o", "{d}/other", "--no-progress", "--max-runs", "1",
       inputs=["other/results.csv"]),
    _c("bench", "seconds 0", "--seconds", "0"),
    _c("bench", "seconds nan", "--seconds", "nan"),
    _c("bench", "seconds inf", "--seconds", "inf"),
    _c("bench", "seconds 1e9", "--seconds", "1e9"),
    _c("bench", "seconds 1e-9", "--seconds", "1e-9"),
    _c("synth", "horizon 0", "--horizon", "0"),
    _c("synth", "region unknown", "--region", "ellipse:1"),
    _c("synth", "export = input", "--params", "{d}/params.yaml", "--export", "{d}/params.yaml",
       inputs=["params.yaml"]),
    # bounded by construction: small inputs that stood for unbounded memory or time
    _c("run", "alias bomb in controller settings", "{d}/bomb.yaml", "-o", "{d}/x.mcap", "--no-progress", inputs=["bomb.yaml"]),
    _c("run", "parameter file alias bomb", "small.yaml", "--params", "{d}/bomb-params.yaml", "-o", "{d}/x.mcap",
       "--no-progress", inputs=["bomb-params.yaml"]),
    _c("run", "nested 5000 deep", "{d}/deep.yaml", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "5000-digit integer", "{d}/bigint.yaml", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "--set alias bomb", "small.yaml", "--set", "params.arm.payload_kg=" + "[&a [1,1,1,1,1,1,1,1,1], "
       + ", ".join(f"&a{i} [" + ", ".join([f"*a{i - 1}" if i > 1 else "*a"] * 9) + "]" for i in range(1, 9)) + "]",
       "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "closed loop 36000 s", "square-4bar", "--duration", "36000", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "pace 1e-9", "small.yaml", "--live", "--port", "0", "--pace", "1e-9", "-o", "{d}/x.mcap",
       "--no-progress"),
    _c("run", "pace 1e-300", "small.yaml", "--live", "--port", "0", "--pace", "1e-300", "-o", "{d}/x.mcap",
       "--no-progress"),
    _c("run", "wait-timeout 1e9", "small.yaml", "--wait-timeout", "1e9", "--port", "0", "-o", "{d}/x.mcap",
       "--no-progress"),
    _c("run", "name ../escaped", "small.yaml", "--set", "name=../escaped", "--no-progress"),
    _c("run", "name absolute", "small.yaml", "--set", "name={d}/abs", "--no-progress"),
    _c("run", "name empty", "small.yaml", "--set", "name=", "--no-progress"),
    _c("run", "name with a control character", "small.yaml", "--set", "name=a\x1bb", "--no-progress"),
    _c("sweep", "sweep file alias bomb", "{d}/bomb-sweep.yaml", "-o", "{d}/s", "--no-progress",
       inputs=["bomb-sweep.yaml"]),
    _c("import", "3 rows over 1e4 s at dt 1 ms", "{d}/span.csv", *MAP, "--dt", "0.001", "-o", "{d}/x.mcap",
       inputs=["span.csv"]),
    _c("play", "pace 1e-9", "{d}/log.mcap", "--live", "--port", "0", "--pace", "1e-9", inputs=["log.mcap"]),
    _c("play", "pace inf", "{d}/log.mcap", "--live", "--port", "0", "--pace", "inf", inputs=["log.mcap"]),
    _c("play", "wait-timeout 1e9", "{d}/log.mcap", "--live", "--port", "0", "--wait-timeout", "1e9",
       inputs=["log.mcap"]),
    _c("calibrate", "--doc = -o", "--no-fit", "-o", "{d}/same.yaml", "--doc", "{d}/same.yaml", "--no-progress"),
    _c("calibrate", "--doc is a binary file", "--no-fit", "--doc", "{d}/still.png", "--no-progress",
       inputs=["still.png"]),
    _c("calibrate", "parameter file alias bomb", "--no-fit", "--params", "{d}/bomb-params.yaml", "--no-progress",
       inputs=["bomb-params.yaml"]),
    _c("synth", "export over the user's pam_cascade.c", "--export", "{d}/mine", inputs=["mine/pam_cascade.c"]),
    # no content echoed: files that are not pamtwin's, long keys and values
    _c("run", "scenario is a password file", "{d}/shadow", "-o", "{d}/x.mcap", "--no-progress", inputs=["shadow"]),
    _c("run", "parameter file is a password file", "small.yaml", "--params", "{d}/shadow", "-o", "{d}/x.mcap",
       "--no-progress", inputs=["shadow"]),
    _c("run", "scenario is one token", "{d}/token", "-o", "{d}/x.mcap", "--no-progress", inputs=["token"]),
    _c("run", "a 100-character unknown key", "{d}/longkey.yaml", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "a 100-character value", "{d}/longvalue.yaml", "-o", "{d}/x.mcap", "--no-progress"),
    _c("run", "signal table is a password file", "{d}/table.yaml", "-o", "{d}/x.mcap", "--no-progress",
       inputs=["passwd"]),
    _c("import", "CSV is a password file", "{d}/passwd", "--map", "time=t_s", "-o", "{d}/x.mcap", inputs=["passwd"]),
    _c("import", "a cell that is a password line", "{d}/cell.csv", *MAP, "-o", "{d}/x.mcap", inputs=["cell.csv"]),
    _c("sweep", "sweep file is a password file", "{d}/shadow", "-o", "{d}/s", "--no-progress", inputs=["shadow"]),
    _c("metrics", "log is a password file", "{d}/shadow", inputs=["shadow"]),
    # concurrency: an output in use by a live process (the lock files hold this process's pid)
    _c("sweep", "folder in use by another sweep", "{d}/tiny.yaml", "-o", "{d}/busy", "--max-runs", "0",
       "--no-progress", inputs=["busy/.pamtwin-sweep.lock", "busy/results.csv"]),
    _c("run", "output being written by another run", "small.yaml", "-o", "{d}/busy.mcap", "--no-progress",
       inputs=["busy.mcap", ".busy.mcap.lock"]),
)

#: The commands that write files; each has an "output = input" case above (tests/test_error_boundary.py checks).
WRITING_COMMANDS = ("run", "import", "export", "replay", "fit", "compare", "report", "render", "sweep", "synth")


def make_inputs(d: pathlib.Path) -> None:
    """The scratch folder's files: scenarios, a parameter file, logs (one of pressures only, one whose time
    stalls), CSVs, a non-UTF-8 file, folders, a text file where a default output goes, another CSV table."""
    import numpy as np

    from pamtwin.log import write_log
    from pamtwin.params import DEFAULT_PARAMS
    (d / "small.yaml").write_text(SMALL_SCENARIO)
    (d / "named.yaml").write_text(NAMED_SCENARIO)
    (d / "notes.mcap").write_text("not a log: notes that happen to have the default output's name\n")
    (d / "big.yaml").write_text(BIG_SWEEP)
    (d / "tiny.yaml").write_text(TINY_SWEEP)
    (d / "bad.yaml").write_bytes(NOT_UTF8)
    (d / "bomb.yaml").write_text(BOMB_SCENARIO)
    (d / "bomb-params.yaml").write_text(BOMB_PARAMS)
    (d / "bomb-sweep.yaml").write_text(BOMB_SWEEP)
    (d / "deep.yaml").write_text(DEEP_SCENARIO)
    (d / "bigint.yaml").write_text(BIG_INT_SCENARIO)
    (d / "span.csv").write_text(SPAN_CSV)
    (d / "mine").mkdir()
    (d / "mine" / "pam_cascade.c").write_text("/* the user's own controller, not an export */\nint main(void) { return 0; }\n")
    (d / "still.png").write_bytes(b"\x89PNG\r\n\x1a\n an earlier still")
    for name in ("dir.mcap", "dir.csv", "dir.png", "other"):
        (d / name).mkdir()
    (d / "other" / "results.csv").write_text("sample,value\n1,2\n")
    (d / "shadow").write_text(SHADOW)
    (d / "passwd").write_text(PASSWD)
    (d / "token").write_text(f"ghp_{SECRET}0123456789abcdefghijklmnopqrstuvwxyz\n")
    (d / "longkey.yaml").write_text(SMALL_SCENARIO + "x" * 60 + SECRET + "y" * 34 + ": 1\n")
    (d / "longvalue.yaml").write_text(SMALL_SCENARIO.replace("value: 5.5", "value: " + "v" * 70 + SECRET))
    (d / "table.yaml").write_text(SMALL_SCENARIO.replace(
        "{type: constant, value: 5.5}", "{type: table, path: passwd, time_column: t, value_column: v}"))
    (d / "cell.csv").write_text(f"time,theta\n0,0\nroot:x:0:0:{SECRET}:/root:/bin/bash,1\n")
    (d / "busy").mkdir()                       # a sweep's folder and a run's log, both in use by this process
    (d / "busy" / ".pamtwin-sweep.lock").write_text(f"{os.getpid()}\n")
    (d / "busy" / "results.csv").write_text("")
    (d / ".busy.mcap.lock").write_text(f"{os.getpid()}\n")
    shutil.copyfile(DEFAULT_PARAMS, d / "params.yaml")
    subprocess.run([sys.executable, "-m", "pamtwin", "run", str(d / "small.yaml"), "-o", str(d / "log.mcap"),
                    "--no-progress"], check=True, capture_output=True, cwd=d)
    shutil.copyfile(d / "log.mcap", d / "busy.mcap")
    (d / "rec.csv").write_text("time,theta,empty\n" + "".join(f"{0.01 * k:.2f},{0.1 * k:.2f},\n" for k in range(20)))
    t = np.arange(20) * 1e-3
    write_log(d / "pressure.mcap", {"t_s": t, "p1_pa": 3e5 + 0 * t, "p2_pa": 2e5 + 0 * t}, {"name": "p"}, {})
    stuck = np.concatenate([t[:10], t[9:19]])              # sample 10 repeats the time of sample 9
    write_log(d / "stuck.mcap", {"t_s": stuck, "angle_rad": 0 * stuck, "p1_pa": 3e5 + 0 * stuck,
                                 "p2_pa": 3e5 + 0 * stuck, "u1_v": 5 + 0 * stuck, "u2_v": 5 + 0 * stuck},
              {"name": "stuck"}, {})


def digest(path: pathlib.Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def _session_members(sid: int) -> list[int]:
    """Processes of session ``sid`` (from /proc; none where there is no /proc)."""
    out = []
    try:
        names = os.listdir("/proc")
    except OSError:
        return out
    for name in names:
        if name.isdigit():
            try:
                stat = pathlib.Path(f"/proc/{name}/stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                out.append(int(name))
    return out


def classify(case: Case, d: pathlib.Path, timeout_s: float = 60.0) -> tuple[str, str]:
    """(outcome, the first line of stderr) of one case."""
    before = {f: digest(d / f) for f in case.inputs}
    argv = [a.format(d=d) for a in case.argv]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # its own session: a process it leaves running after it exits (an orphan) is found by the session id
    p = subprocess.Popen([sys.executable, "-m", "pamtwin", case.command, *argv], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=d, env=env, start_new_session=True)
    try:
        out, errtext = p.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        return "unbounded", f"still running after {timeout_s:.0f} s"
    left = _session_members(p.pid)
    if left:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except OSError:
            pass
    err = errtext.strip()
    first = err.splitlines()[0] if err else ""
    if any(digest(d / f) != h for f, h in before.items()):
        return "destroyed", first
    if "Traceback" in errtext:
        return "traceback", err.splitlines()[-1]
    if left:
        return "orphans", f"{len(left)} process(es) left running; {first}"
    if SECRET in errtext + out:
        return "echoed", first
    if p.returncode == 2 and err.count("\n") == 0 and err:
        return "clean", first
    return f"exit {p.returncode}", first


def run_cases(commands=None, timeout_s: float = 60.0):
    """Yield (case, outcome, message) for the chosen subcommands (all by default); each case in a fresh copy
    of the scratch folder."""
    with tempfile.TemporaryDirectory() as tmp:
        base = pathlib.Path(tmp)
        template = base / "template"
        template.mkdir()
        make_inputs(template)
        for i, case in enumerate(c for c in CASES if not commands or c.command in commands):
            d = base / f"case{i}"
            shutil.copytree(template, d)
            outcome, msg = classify(case, d, timeout_s)
            yield case, outcome, msg


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("commands", nargs="*", help="subcommands to try (default: all)")
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds before a case counts as unbounded")
    args = ap.parse_args(argv)
    rows: dict[str, dict[str, int]] = {}
    for case, outcome, msg in run_cases(args.commands, args.timeout):
        print(f"{case.command:8s} {case.label:34s} {outcome:10s} {msg[:110]}", flush=True)
        r = rows.setdefault(case.command, {})
        r["cases"] = r.get("cases", 0) + 1
        r[outcome] = r.get(outcome, 0) + 1
    print()
    kinds = ("clean", "traceback", "destroyed", "unbounded", "exit 0", "orphans", "echoed")
    print("| command | cases | exit 2, one line | traceback | destroyed | unbounded | wrong exit 0 | orphans "
          "| echoed | other |")
    print("| --- " * 10 + "|")
    total = {"cases": 0}
    for cmd, r in [*rows.items(), ("all", total)]:
        if cmd != "all":
            for k, v in r.items():
                total[k] = total.get(k, 0) + v
        other = r["cases"] - sum(r.get(k, 0) for k in kinds)
        print(f"| {cmd} | {r['cases']} | " + " | ".join(str(r.get(k, 0)) for k in kinds) + f" | {other} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
