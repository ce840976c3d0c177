"""Try bad inputs on every subcommand and tabulate how the command line answers.

Each case runs ``python -m pamtwin ...`` in a scratch folder and is
classified as: ``clean`` (exit 2, one line on stderr, no traceback),
``traceback`` (a Python traceback reached the user), ``exit N`` (any
other exit status where an error was due), ``destroyed`` (an input file
changed or vanished), ``unbounded`` (still running at the time limit).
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
import subprocess
import sys
import tempfile

#: a scenario small enough to run in a fraction of a second
SMALL_SCENARIO = """name: small
kind: open-loop
duration_s: 0.05
valves: [{type: constant, value: 5.5}, {type: mirror, of: 0}]
"""
MAP = ("--map", "time=t_s,theta=angle_rad")
NOT_UTF8 = b"name: \xff\xfe bad\n\x80\x81\n"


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
    _c("import", "output = input", "{d}/rec.csv", *MAP, "-o", "{d}/rec.csv", inputs=["rec.csv"]),
    _c("import", "output folder missing", "{d}/rec.csv", *MAP, "-o", "{d}/nodir/x.mcap"),
    _c("import", "input not UTF-8", "{d}/bad.yaml", "-o", "{d}/x.mcap"),
    _c("import", "dt 1e-12", "{d}/rec.csv", *MAP, "--dt", "1e-12", "-o", "{d}/x.mcap"),
    _c("import", "const nan", "{d}/rec.csv", *MAP, "--const", "payload_kg=nan", "-o", "{d}/x.mcap"),
    _c("export", "output = input", "{d}/log.mcap", "-o", "{d}/log.mcap", inputs=["log.mcap"]),
    _c("export", "output is a directory", "{d}/log.mcap", "-o", "{d}/dir.csv", inputs=["log.mcap"]),
    _c("export", "input is YAML", "{d}/small.yaml", "-o", "{d}/x.csv", inputs=["small.yaml"]),
    _c("replay", "output = input", "{d}/log.mcap", "--mode", "open", "-o", "{d}/log.mcap", inputs=["log.mcap"]),
    _c("replay", "output under a file", "{d}/log.mcap", "--mode", "open", "-o", "{d}/log.mcap/x.mcap",
       inputs=["log.mcap"]),
    _c("fit", "output = input", "{d}/log.mcap", "--fit", "friction", "-o", "{d}/log.mcap", inputs=["log.mcap"]),
    _c("fit", "max-nfev 0", "{d}/log.mcap", "--fit", "friction", "--max-nfev", "0", "-o", "{d}/f.yaml",
       inputs=["log.mcap"]),
    _c("compare", "plot folder under a file", "{d}/log.mcap", "{d}/log.mcap", "--plot", "{d}/small.yaml/p",
       inputs=["log.mcap", "small.yaml"]),
    _c("compare", "input not UTF-8 / not MCAP", "{d}/bad.yaml", "{d}/log.mcap", inputs=["log.mcap"]),
    _c("metrics", "start nan", "{d}/log.mcap", "--start", "nan", inputs=["log.mcap"]),
    _c("metrics", "input is YAML", "{d}/small.yaml", inputs=["small.yaml"]),
    _c("report", "output under a file", "-o", "{d}/small.yaml/r", "--only", "square-4bar", "--no-progress",
       inputs=["small.yaml"]),
    _c("report", "only an unknown experiment", "-o", "{d}/r", "--only", "nosuch", "--no-progress"),
    _c("render", "output is a directory", "{d}/log.mcap", "-o", "{d}/dir.png", "--frame", "0.01", "--no-progress", inputs=["log.mcap"]),
    _c("render", "output folder missing", "{d}/log.mcap", "-o", "{d}/nodir/x.png", "--frame", "0.01",
       "--no-progress", inputs=["log.mcap"]),
    _c("sweep", "sweep file not UTF-8", "{d}/bad.yaml", "-o", "{d}/s", "--no-progress"),
    _c("sweep", "output under a file", "robustness", "-o", "{d}/small.yaml/s", "--no-progress", "--max-runs", "1",
       inputs=["small.yaml"]),
    _c("bench", "seconds 0", "--seconds", "0"),
    _c("bench", "seconds nan", "--seconds", "nan"),
    _c("bench", "seconds inf", "--seconds", "inf"),
    _c("bench", "seconds 1e9", "--seconds", "1e9"),
    _c("synth", "horizon 0", "--horizon", "0"),
    _c("synth", "region unknown", "--region", "ellipse:1"),
)


def make_inputs(d: pathlib.Path) -> None:
    """The scratch folder's files: a scenario, a parameter file, a log, a CSV, a non-UTF-8 file, a folder."""
    (d / "small.yaml").write_text(SMALL_SCENARIO)
    (d / "bad.yaml").write_bytes(NOT_UTF8)
    for name in ("dir.mcap", "dir.csv", "dir.png"):
        (d / name).mkdir()
    import shutil

    from pamtwin.params import DEFAULT_PARAMS
    shutil.copyfile(DEFAULT_PARAMS, d / "params.yaml")
    subprocess.run([sys.executable, "-m", "pamtwin", "run", str(d / "small.yaml"), "-o", str(d / "log.mcap"),
                    "--no-progress"], check=True, capture_output=True, cwd=d)
    (d / "rec.csv").write_text("time,theta\n" + "".join(f"{0.01 * k:.2f},{0.1 * k:.2f}\n" for k in range(20)))


def digest(path: pathlib.Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def classify(case: Case, d: pathlib.Path, timeout_s: float = 60.0) -> tuple[str, str]:
    """(outcome, the first line of stderr) of one case."""
    before = {f: digest(d / f) for f in case.inputs}
    argv = [a.format(d=d) for a in case.argv]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    try:
        r = subprocess.run([sys.executable, "-m", "pamtwin", case.command, *argv], capture_output=True, text=True,
                           cwd=d, timeout=timeout_s, env=env)
    except subprocess.TimeoutExpired:
        return "unbounded", f"still running after {timeout_s:.0f} s"
    err = r.stderr.strip()
    first = err.splitlines()[0] if err else ""
    if any(digest(d / f) != h for f, h in before.items()):
        return "destroyed", first
    if "Traceback" in r.stderr:
        return "traceback", err.splitlines()[-1]
    if r.returncode == 2 and err.count("\n") == 0 and err:
        return "clean", first
    return f"exit {r.returncode}", first


def run_cases(commands=None, timeout_s: float = 60.0):
    """Yield (case, outcome, message) for the chosen subcommands (all by default)."""
    with tempfile.TemporaryDirectory() as tmp:
        base = pathlib.Path(tmp)
        for i, case in enumerate(c for c in CASES if not commands or c.command in commands):
            d = base / f"case{i}"
            d.mkdir()
            make_inputs(d)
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
    print("| command | cases | exit 2, one line | traceback | destroyed | unbounded | other |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for cmd, r in rows.items():
        other = r["cases"] - sum(r.get(k, 0) for k in ("clean", "traceback", "destroyed", "unbounded"))
        print(f"| {cmd} | {r['cases']} | {r.get('clean', 0)} | {r.get('traceback', 0)} | {r.get('destroyed', 0)} "
              f"| {r.get('unbounded', 0)} | {other} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
