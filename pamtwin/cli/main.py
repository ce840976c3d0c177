"""Command line: ``pamtwin run|scenarios|bench|...``, and its one error boundary.

Exit status, the same for every command (README, "Exit status"):

====  ====================================================================
0     done
1     a run diverged or failed (its log is finalized; a failure: an error
      in a controller plug-in, or a command it must not give), or
      ``compare`` found a signal outside its tolerance
2     bad input: a file, a key, a value, an output path (one line on
      stderr naming it and what is allowed); also any unexpected error,
      as one line (``--debug`` shows its traceback)
130   interrupted (SIGINT/SIGTERM); what was written is finalized
====  ====================================================================
"""
from __future__ import annotations

import argparse
import importlib
import json
import signal
import sys

from pamtwin.cli.params_option import add_params_options, params_file
from pamtwin.cli.signals import (UNKNOWN, catch_startup, ignore_further_interrupts, interrupt_received, interruptible,
                                 log_outcome, reason, restore, snapshot)
from pamtwin.errors import PamtwinError, RunFailed, SimulationDiverged


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other input error
        sys.stderr.write(f"pamtwin: error: {message}\n")
        sys.exit(2)


@interruptible("run", lambda a: log_outcome(a.output, getattr(a, "log_before", UNKNOWN)))
def _cmd_run(args) -> int:
    from pamtwin.log.live import LiveOptions
    LiveOptions(args.host, args.port, args.pace, wait_timeout_s=args.wait_timeout)   # bounds, before any work
    if args.wait or args.wait_timeout is not None:
        args.live = True                          # waiting is for a live viewer
    if args.output is not None:
        args.log_before = snapshot(args.output)   # to say, if interrupted, what this run left there
    live = _live_options(args)
    from pamtwin.robot.scenario import scenario_robot
    robot = scenario_robot(args.scenario)
    if robot is not None and robot.name != "testbed":
        return _cmd_run_robot(args, live)
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.scenario import load_scenario
    sc = load_scenario(args.scenario, args.set or (), duration_s=args.duration)
    if args.output is None:
        args.output = f"{sc.name}.mcap"
        args.log_before = snapshot(args.output)
    res = run_scenario(sc, args.output, params=params_file(args), progress=None if not args.no_progress else False, live=live)
    s = res.summary
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        line = (f"{sc.name}: {res.samples} samples, {s['duration_s']:.3f} s simulated in {s['wall_s']:.2f} s "
                f"({s['real_time_factor']:.1f}x real time); final angle {s['final_angle_deg']:.3f} deg, pressures "
                + ", ".join(f"{x:.3f}" for x in s["final_pressures_bar_gauge"]) + " bar gauge")
        if "max_abs_error_deg" in s:
            line += f"; max |error| {s['max_abs_error_deg']:.3f} deg"
        if "controller_us_per_step" in s:
            line += f"; controller {s['controller_us_per_step']:.1f} us per step"
        print(line)
        print(f"log: {args.output}")
    return 0


def _cmd_run_robot(args, live) -> int:
    """``run`` of a scenario of any robot but the testbed (:mod:`pamtwin.robot.run`)."""
    from pamtwin.outputs import jsonable
    from pamtwin.robot.run import format_robot_summary, load_robot_scenario, run_robot_scenario
    sc = load_robot_scenario(args.scenario, args.set or (), duration_s=args.duration)
    if args.output is None:
        args.output = f"{sc.name}.mcap"
        args.log_before = snapshot(args.output)
    res = run_robot_scenario(sc, args.output, params=params_file(args, robot=sc.robot),
                             progress=None if not args.no_progress else False, live=live)
    if args.json:
        print(json.dumps(jsonable(res.summary), indent=2))
        return 0
    print(format_robot_summary(res))
    print(f"log: {args.output}")
    return 0


def _live_options(args):
    """The ``--live`` options of ``run`` (None without ``--live``), printing the address once it listens."""
    if not args.live:
        return None
    from pamtwin.log.live import LiveOptions
    wait = args.wait or args.wait_timeout is not None
    # the address goes to stdout, as soon as the server listens (stderr with --json: stdout is one document)
    shown = sys.stderr if args.json else sys.stdout

    def announce(url: str) -> None:
        waiting = ""
        if wait:
            waiting = "; waiting for a viewer to subscribe" + (
                f" (up to {args.wait_timeout:g} s)" if args.wait_timeout is not None else " (Ctrl-C to stop)")
        print(f"live: {url} (Foxglove: Open connection, Foxglove WebSocket){waiting}", file=shown, flush=True)
    return LiveOptions(args.host, args.port, args.pace, wait=wait, wait_timeout_s=args.wait_timeout,
                       announce=announce)


def _cmd_scenarios(args) -> int:
    rows = scenario_rows()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    robot = None
    for r in rows:
        if r["robot"] != robot:
            robot = r["robot"]
            print(f"{'' if r is rows[0] else chr(10)}{robot}:")
        print(f"  {r['name']:22s} {r['kind']:11s} {r['duration_s']:6.1f} s  {r['description']}")
    return 0


def scenario_rows() -> list[dict]:
    """Every bundled scenario, grouped by robot (the testbed's first): name, robot, kind, duration_s, description."""
    from pamtwin.robots.delta.drivers import plate_path
    from pamtwin.robots.delta.scenario import bundled as delta_bundled, load_delta_scenario
    from pamtwin.run.scenario import bundled, load_scenario
    rows = [{"name": sc.name, "robot": "testbed", "kind": sc.kind, "duration_s": sc.duration_s,
             "description": sc.description} for sc in (load_scenario(name) for name in bundled())]
    for name in delta_bundled():
        sc = load_delta_scenario(name)
        dt = 1e-3    # only to count the path's length: the duration does not depend on the period chosen
        duration = sc.duration_s if sc.duration_s is not None else len(plate_path(sc, dt).t_s) * dt
        rows.append({"name": sc.name, "robot": "delta", "kind": sc.kind, "duration_s": round(duration, 6),
                     "description": sc.description})
    from pamtwin.robot.scenario import joint_robots, load_joint_scenario
    for spec in joint_robots().values():
        for name in spec.bundled():
            sc = load_joint_scenario(name)
            rows.append({"name": sc.name, "robot": spec.name, "kind": sc.kind, "duration_s": sc.duration_s,
                         "description": sc.description})
    return rows


def _cmd_bench(args) -> int:
    from pamtwin.cli.bench import main as bench_main
    return bench_main(args)


def build_parser() -> argparse.ArgumentParser:
    from pamtwin import __version__
    ap = _Parser(prog="pamtwin", description="Digital twin of a pneumatic-artificial-muscle testbed",
                 epilog="exit status: 0 done, 1 diverged or out of tolerance, 2 bad input, 130 interrupted")
    ap.add_argument("--version", action="version", version=f"pamtwin {__version__}")
    ap.add_argument("--debug", action="store_true", help="show the traceback of an unexpected error")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a scenario (bundled name or YAML file) and log it to MCAP")
    r.add_argument("scenario", nargs="?", default="square-4bar",
                   help="bundled name (see `pamtwin scenarios`) or a YAML file (default: square-4bar, the "
                        "paper's Table I experiment with the cascade controller)")
    r.add_argument("-o", "--output", help="output MCAP file (default: SCENARIO.mcap); an existing file is replaced "
                                          "only if it is an MCAP file, and only by a finalized log")
    r.add_argument("--duration", type=float, help="override duration_s, s")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key (initial.angle_deg=5) or a parameter (params.arm.payload_kg=1)")
    add_params_options(r, "parameter file (default models/testbed/params/bench.yaml)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON")
    r.add_argument("-q", "--quiet", "--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    r.add_argument("--live", action="store_true",
                   help="also stream the run over the Foxglove WebSocket protocol (subprotocol foxglove.sdk.v1) "
                        "while the log is written; prints 'live: ws://HOST:PORT' once it listens (on stderr "
                        "with --json)")
    r.add_argument("--host", default="127.0.0.1", help="--live: address to serve on (default loopback only)")
    r.add_argument("--port", type=int, default=8765, help="--live: port (default 8765; 0 = any free port, the "
                                                          "one bound is printed)")
    r.add_argument("--pace", type=float, default=1.0,
                   help="--live: simulated s per wall s (1.0 = real time, 0 = no wait; else 0.001..1000)")
    r.add_argument("--wait", action="store_true",
                   help="--live: start the run only once a viewer has subscribed (no log is written before; "
                        "implies --live)")
    r.add_argument("--wait-timeout", type=float, metavar="S",
                   help="--live --wait: give up after S seconds without a viewer: exit 2, nothing run "
                        "(implies --live --wait; default: wait until one comes or Ctrl-C)")
    r.set_defaults(func=_cmd_run)
    s = sub.add_parser("scenarios", help="list the bundled scenarios")
    s.add_argument("--json", action="store_true", help="print the list as JSON")
    s.set_defaults(func=_cmd_scenarios)
    b = sub.add_parser("bench", help="benchmark the twin against bare MuJoCo stepping")
    b.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per measurement")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=_cmd_bench)
    for mod in _SUBCOMMAND_MODULES:
        importlib.import_module(f"pamtwin.{mod}").add_parsers(sub)
    return ap


#: Modules that add subcommands: each has ``add_parsers(subparsers)``; a
#: subcommand sets ``func(args) -> int`` with ``set_defaults``.
_SUBCOMMAND_MODULES = ("cli.calibrate", "cli.experiments", "cli.hardware", "cli.margins", "cli.params", "cli.play",
                       "cli.render", "cli.sweep", "cli.synth")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _interrupted_at_start(exc: BaseException | None = None) -> int:
    """The one line of an interrupt before the command began (while the modules were imported)."""
    ignore_further_interrupts()
    signum = interrupt_received()
    why = f"interrupted by signal {signum} ({signal.Signals(signum).name})" if signum else (
        reason(exc) if exc is not None else "interrupted")
    sys.stderr.write(f"pamtwin: {why} while starting; nothing was run or written\n")
    return 130


def main(argv=None) -> int:
    """Run the command line ``argv`` (default: the process's); returns the exit status.

    Called for the process's own command line (``argv`` None), the process ends right after: an
    interrupt from then on is ignored (the command's status stands); called from a program, its
    signal handlers are put back.
    """
    old_handlers = catch_startup()     # an interrupt while the command's modules are imported: one line, 130
    try:
        return _main(argv)
    finally:
        if argv is None:
            ignore_further_interrupts()
        else:
            restore(old_handlers)


def _main(argv) -> int:
    try:
        ap = build_parser()
        args = ap.parse_args(argv)
    except KeyboardInterrupt as exc:
        return _interrupted_at_start(exc)
    except Exception:
        if interrupt_received():       # a C extension's import turned the interrupt into ImportError
            return _interrupted_at_start()
        raise
    try:
        return args.func(args)
    except (SimulationDiverged, RunFailed) as exc:
        sys.stderr.write(f"pamtwin: error: {_one_line(exc)}\n")
        return 1
    except PamtwinError as exc:
        sys.stderr.write(f"pamtwin: error: {_one_line(exc)}\n")
        return 2
    except KeyboardInterrupt as exc:
        reason = _one_line(exc) or "interrupted"
        sys.stderr.write(f"pamtwin: {reason}; what was written is finalized\n")
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:      # a file the checks could not foresee (disk full, permissions changed)
        if args.debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"pamtwin: error: {where}{_one_line(exc.strerror or exc)}\n")
        return 2
    except Exception as exc:    # the final guard: a bug, said in one line
        if interrupt_received():   # an interrupt turned into another exception (an import under way)
            ignore_further_interrupts()
            sys.stderr.write(f"pamtwin: interrupted by signal {interrupt_received()} "
                             f"({signal.Signals(interrupt_received()).name})\n")
            return 130
        if args.debug:
            raise
        sys.stderr.write(f"pamtwin: error: unexpected {type(exc).__name__}: {_one_line(exc)} "
                         f"(run with --debug for the traceback)\n")
        return 2


if __name__ == "__main__":
    sys.exit(main())
