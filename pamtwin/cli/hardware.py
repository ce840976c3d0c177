"""Subcommands `import`, `export`, `compare`, `replay` and `fit` (see pamtwin.cli and docs/hardware-data.md).

Exit status: 0 done; 1 ``compare`` outside its tolerances; 2 a bad input
(one line on stderr naming the file, row, column or value).  A log that was
not finalized (no MCAP summary) is recovered from its chunks with a
one-line notice on stderr.
"""
from __future__ import annotations

import json
import math
import pathlib
import sys

from pamtwin.cli.params_option import add_params_options, params_file
from pamtwin.cli.signals import interruptible
from pamtwin.outputs import check_csv_output, check_log_output, check_output, jsonable


def read_log_noted(path, label: str = ""):
    """``read_log`` with a one-line notice on stderr when the file had to be recovered."""
    from pamtwin.log import read_log
    log = read_log(path)
    if log.recovered:
        t = log.signals["t_s"]
        sys.stderr.write(f"pamtwin: notice: {path}{label} was not finalized (no MCAP summary): recovered "
                         f"{len(log)} samples up to t = {t[-1]:.4f} s from its chunks\n")
    return log


def _pairs(items, what):
    from pamtwin.log.csvio import parse_pairs
    return parse_pairs(items, what)


def _file_input(text):
    """A command-line input that names a file (not a bundled name), for the output checks."""
    return text if text and pathlib.Path(text).exists() else None


def _finite(value, flag: str, error, lo_open: float | None = None):
    if value is not None and not (math.isfinite(value) and (lo_open is None or value > lo_open)):
        raise error(f"{flag} = {value!r}: must be a finite number" + (f" > {lo_open:g}" if lo_open is not None else ""))


@interruptible("import", lambda a: f"{a.output} was not written")
def _cmd_import(args) -> int:
    from pamtwin.log.csvio import HardwareImportError, import_csv
    check_log_output(args.output, inputs=[args.csv, params_file(args), _file_input(args.scenario)])
    for flag, v, lo in (("--dt", args.dt, 0.0), ("--gap-factor", args.gap_factor, 1.0), ("--start", args.start, None),
                        ("--duration", args.duration, 0.0)):
        _finite(v, flag, HardwareImportError, lo)
    consts = {}
    for k, v in _pairs(args.const, "--const").items():
        try:
            consts[k] = float(v)
        except ValueError:
            raise HardwareImportError(f"--const {k}={v}: the value must be a number (SI)") from None
        if not math.isfinite(consts[k]):
            raise HardwareImportError(f"--const {k}={v}: the value must be a finite number (SI)")
    scenario = None
    if args.scenario:
        from pamtwin.run.scenario import load_scenario, resolved
        scenario = resolved(load_scenario(args.scenario))
    res = import_csv(args.csv, _pairs(args.map, "--map"), _pairs(args.units, "--units"), args.output,
                     params=params_file(args), constants=consts, scenario=scenario, dt_s=args.dt,
                     gap_factor=args.gap_factor, gap_policy=args.gap_policy, start_s=args.start,
                     duration_s=args.duration)
    info = res.info
    if args.json:
        print(json.dumps(jsonable(info), indent=2))
    else:
        how = (f"resampled to {info['period_s']:.6g} s" if info["resampled"]
               else f"regular at {info['period_s']:.6g} s, kept as recorded")
        print(f"{args.csv}: {info['samples_in']} rows -> {info['samples']} samples ({how}); "
              f"{len(info['gaps_s'])} gap(s), {info['gap_samples']} sample(s) flagged; "
              f"NaN (absent): {', '.join(info['nan_fields']) or 'none'}")
        print(f"log: {args.output}")
    return 0


@interruptible("export", lambda a: f"{a.output} was not written")
def _cmd_export(args) -> int:
    from pamtwin.log.csvio import export_csv
    check_csv_output(args.output, inputs=[args.log])
    log = read_log_noted(args.log)
    export_csv(log, args.output)
    if log.skipped_fields:   # a CSV of numbers cannot hold them: said, not silently dropped
        sys.stderr.write(f"pamtwin: notice: {args.log}: field(s) {', '.join(log.skipped_fields)} are not numbers "
                         f"and are not in {args.output}\n")
    if args.json:
        print(json.dumps({"log": args.log, "samples": len(log), "columns": sorted(log.signals),
                          "output": args.output}, indent=2))
    else:
        print(f"{args.log}: {len(log)} samples, {len(log.signals)} columns -> {args.output}")
    return 0


def _cmd_compare(args) -> int:
    from pamtwin.analysis.compare import compare_logs, format_result, parse_tolerance
    tols = [parse_tolerance(t) for t in args.tolerance or ()]
    if args.plot is not None:
        check_output(args.plot, inputs=[args.a, args.b], flag="--plot", folder=True)
    if not (args.max_lag > 0):
        from pamtwin.analysis.compare import CompareError
        raise CompareError(f"--max-lag {args.max_lag}: must be > 0 s")
    a = read_log_noted(args.a)
    b = read_log_noted(args.b)
    res = compare_logs(a, b, lag=args.lag, max_lag_s=args.max_lag, tolerances=tols, plot_dir=args.plot)
    print(json.dumps(jsonable(res.to_json()), indent=2) if args.json else format_result(res))
    return 0 if res.passed else 1


def _overrides(sets):
    from pamtwin.config import parse_key_value, parse_scalar
    from pamtwin.errors import ParameterError
    out = {}
    for item in sets or ():
        k, v = parse_key_value(item, "--set", ParameterError, "key=value", " (a dotted parameter, e.g. arm.payload_kg=1)")
        out[k] = parse_scalar(v)
    return out


@interruptible("replay", lambda a: f"{a.output} was not written")
def _cmd_replay(args) -> int:
    from pamtwin.analysis.replay import replay
    check_log_output(args.output, inputs=[args.recording, params_file(args)])
    window = None
    if args.window is not None:
        from pamtwin.analysis.fit import parse_window
        window = parse_window(args.window)
    log = read_log_noted(args.recording)
    from pamtwin.robot.replay import is_robot_log, log_robot
    params = params_file(args)
    if is_robot_log(log):       # replayed on its robot's twin: --profile names that robot's profile
        if window is not None:
            from pamtwin.errors import ReplayError
            raise ReplayError(f"--window: scores the testbed's one joint; {args.recording} is a log of robot "
                              f"{log_robot(log)}: compare its replay with pamtwin compare {args.recording} "
                              f"{args.output}")
        params = params_file(args, robot=log_robot(log))
    keep = _window_mask(log, window, args.recording) if window is not None else None   # checked before the work
    res = replay(log, args.mode, out=args.output, params=params, overrides=_overrides(args.set),
                 progress=False if args.no_progress else None)
    rate = res["simulated_s"] / res["wall_s"] if res["wall_s"] > 0 else math.inf
    line = (f"{args.recording}: {args.mode} replay, {res['samples']} samples, {res['simulated_s']:.3f} s simulated "
            f"in {res['wall_s']:.2f} s ({rate:.1f}x real time)")
    scores = None
    if keep is not None:
        from pamtwin.analysis.fit import window_scores
        tr = log.signals["t_s"] - log.signals["t_s"][0]
        scores = {"window_s": [float(tr[keep][0]), float(tr[keep][-1])], "samples": int(keep.sum()),
                  "signals": window_scores(log.signals, res["signals"], keep)}
    if args.json:
        out = {"recording": args.recording, "output": args.output, "mode": args.mode,
               "samples": res["samples"], "simulated_s": res["simulated_s"], "wall_s": res["wall_s"]}
        if scores is not None:
            out["window"] = scores
        print(json.dumps(jsonable(out)))
    else:
        print(line)
        if scores is not None:
            w0, w1 = scores["window_s"]
            print(f"against the recording over {w0:.3f}-{w1:.3f} s ({scores['samples']} samples):")
            for k, v in scores["signals"].items():
                print(f"  {k:8s} fit {v['fit_pct']:7.2f} %   RMSE {v['rmse']:.4g} {v['unit']}")
        print(f"log: {args.output}")
    return 0


def _window_mask(log, window, name):
    """The recording's samples within ``window`` (seconds from its start); at least 2 of them."""
    import numpy as np

    from pamtwin.analysis.fit import FitError
    t = np.asarray(log.signals["t_s"], float)
    tr = t - t[0]
    keep = (tr >= window[0] - 1e-9) & (tr <= window[1] + 1e-9)
    if keep.sum() < 2:
        raise FitError(f"--window {window[0]:g}:{window[1]:g}: holds fewer than 2 samples of {name} "
                       f"(0-{tr[-1]:.3f} s)")
    return keep


@interruptible("fit", lambda a: f"{a.output} was not written")
def _cmd_fit(args) -> int:
    from pamtwin.analysis.fit import (check_fit_options, fit_forcemap, fit_log, format_fit, plot_forcemap,
                                      write_params)
    from pamtwin.params import load_params
    check_output(args.output, inputs=[args.input, params_file(args)])
    if args.plot is not None:
        check_output(args.plot, inputs=[args.input, params_file(args), args.output], flag="--plot", folder=True)
    check_fit_options(max_nfev=args.max_nfev, start_s=args.start, duration_s=args.duration,
                      nominal_length_m=args.nominal_length)
    src = pathlib.Path(args.input)
    if src.suffix.lower() not in (".csv", ".txt"):
        log = read_log_noted(src)
        from pamtwin.robot.replay import is_robot_log
        if is_robot_log(log):        # fitted on its robot's twin: --profile names that robot's profile
            return _fit_robot(args, log)
    overrides = _overrides(args.set)
    base = load_params(params_file(args), overrides)
    from pamtwin.analysis.fit import stated_ranges
    ranges = stated_ranges(params_file(args))
    if src.suffix.lower() in (".csv", ".txt"):
        if args.holdout:
            from pamtwin.analysis.fit import FitError
            raise FitError("--holdout: only for a dynamic fit (an MCAP recording), not a force map")
        res = fit_forcemap(src, args.fit, base, nominal_length_m=args.nominal_length)
        if args.plot:
            res.plots = [str(plot_forcemap(res, pathlib.Path(args.plot) / f"fit_{src.stem}.png"))]
    else:
        from pamtwin.analysis.fit import expected_replays
        from pamtwin.progress import Progress
        with Progress(expected_replays(args.fit, base, args.max_nfev), "fit",
                      enabled=False if args.no_progress else None) as bar:
            res = fit_log(log, args.fit, base, mode=args.mode, max_nfev=args.max_nfev, start_s=args.start,
                          duration_s=args.duration, progress=bar, ranges=ranges, holdout=args.holdout)
        if args.plot:
            from pamtwin.analysis.compare import compare_logs
            from pamtwin.log import write_log
            out_dir = pathlib.Path(args.plot)
            out_dir.mkdir(parents=True, exist_ok=True)
            twin_path = out_dir / f"fit_{src.stem}_replay.mcap"
            sig = dict(res.replay_after)
            sig["t_s"] = res.recording["t_s"]
            write_log(twin_path, sig, {"name": "fit replay", "kind": "replay"}, res.params.to_dict(), "twin")
            res.plots = compare_logs(log, twin_path, plot_dir=out_dir).plots
    overrides = {**getattr(res, "scenario_overrides", {}), **overrides}
    write_params(res, args.output, base_path=params_file(args), overrides=overrides)
    return _print_fit(args, res, format_fit(res), f"parameters: {args.output}")


def _print_fit(args, res, text: str, written: str) -> int:
    """A fit's result on stdout: its JSON (``--json``), else its text and what it wrote."""
    res.output = args.output
    print(json.dumps(jsonable(res.to_json()), indent=2) if args.json else f"{text}\n{written}")
    return 0


def _fit_robot(args, log) -> int:
    """``pamtwin fit`` of a robot's log: its twin's physics fitted on open replays (pamtwin.robot.fit)."""
    from pamtwin.analysis.fit import FitError
    from pamtwin.progress import Progress
    from pamtwin.robot.fit import (check_fit_output, check_robot_groups, expected_robot_replays, fit_robot_log,
                                   format_robot_fit, physics_path_of, write_robot_params)
    from pamtwin.robot.replay import log_robot
    robot = log_robot(log)
    for flag, given in (("--holdout", args.holdout), ("--plot", args.plot is not None),
                        ("--start", args.start is not None), ("--duration", args.duration is not None),
                        ("--nominal-length", args.nominal_length is not None)):
        if given:
            raise FitError(f"{flag}: not for a log of robot {robot}; a robot's log is fitted whole (--fit, --mode, "
                           f"--params/--profile, --set, --max-nfev)")
    check_robot_groups(args.fit, robot)
    params = params_file(args, robot=robot)
    check_output(args.output, inputs=[args.input, params])
    check_output(physics_path_of(args.output), inputs=[args.input, params], flag="-o (its physics file)")
    check_fit_output(args.output, [args.input, params])     # before the work; the base's own files after it
    with Progress(expected_robot_replays(args.fit, robot, args.max_nfev), "fit", enabled=False if args.no_progress else None) as bar:
        res = fit_robot_log(log, args.fit, params, overrides=_overrides(args.set), mode=args.mode or "open",
                            max_nfev=args.max_nfev, progress=bar)
    write_robot_params(res, args.output)
    return _print_fit(args, res, format_robot_fit(res), f"parameters: {args.output} (physics: {physics_path_of(args.output)})")


def add_parsers(sub) -> None:
    """Add `import`, `export`, `compare`, `replay` and `fit`."""
    from pamtwin.analysis.modes import FIT_MODES, mode_help
    i = sub.add_parser("import", help="import a CSV recording into a run log (source = hardware)")
    i.add_argument("csv", help="CSV file (header row optional; , ; tab or space separated, sniffed; quoted cells, "
                                "a BOM and CRLF accepted)")
    i.add_argument("--map", action="append", metavar="COLUMN=FIELD",
                   help="map a column (header name, or 1-based number without a header) to a log field; "
                        "-FIELD flips the sign; repeat or comma-separate; the field follows the last =, and a "
                        "column name holding a comma is quoted: --map '\"Druck, Kammer 1\"=p1_pa'")
    i.add_argument("--units", action="append", metavar="COLUMN=UNIT",
                   help="unit of a column (COLUMN as in --map): bar kPa Pa psi (gauge), bar_abs kPa_abs Pa_abs "
                        "psi_abs, deg rad, m@R, V, ms s, N, Nm, N@R, ... (default SI, pressures absolute Pa)")
    i.add_argument("--const", action="append", metavar="FIELD=VALUE", help="a constant field (SI), e.g. payload_kg=0")
    i.add_argument("-o", "--output", required=True, help="output MCAP run log")
    add_params_options(i, "parameter file (atmospheric pressure for gauge units; stored in the log)")
    i.add_argument("--scenario", help="the scenario the hardware ran (bundled name or YAML), for replay --mode closed")
    i.add_argument("--dt", type=float, help="resample to this period, s (default: median period if irregular)")
    i.add_argument("--gap-factor", type=float, default=3.0, help="a period > this x the median is a gap (default 3)")
    i.add_argument("--gap-policy", choices=("interpolate", "nan"), default="interpolate",
                   help="inside gaps: interpolate (default) or NaN; flagged gap = 1 either way")
    i.add_argument("--start", type=float, help="keep samples from this time on, s (after the shift to 0)")
    i.add_argument("--duration", type=float, help="keep this many seconds, s")
    i.add_argument("--json", action="store_true", help="print the import report as JSON")
    i.set_defaults(func=_cmd_import)

    e = sub.add_parser("export", help="export a run log as CSV (SI, header = field names)")
    e.add_argument("log", help="MCAP run log")
    e.add_argument("-o", "--output", required=True, help="output CSV; an existing file is replaced only if it is a "
                                                         "CSV export (its first line a header of log fields), and "
                                                         "only by a complete file")
    e.add_argument("--json", action="store_true", help="print what was written as JSON")
    e.set_defaults(func=_cmd_export)

    c = sub.add_parser("compare", help="compare two run logs (A measured, B model): RMSE, max error, NRMSE fit, "
                                       "step metrics; exit 1 outside --tolerance")
    c.add_argument("a", help="run log A (reference, e.g. hardware)")
    c.add_argument("b", help="run log B (model, e.g. twin)")
    c.add_argument("--json", action="store_true", help="print JSON (keys: see pamtwin.analysis.compare)")
    c.add_argument("--plot", metavar="DIR", help="write DIR/compare_<signal>.png")
    c.add_argument("--tolerance", action="append", metavar="SIGNAL=LIMIT",
                   help="angle=0.01 (RMSE <= 0.01 rad), p1=rmse<5000, angle=max<0.05, angle=fit>95, all=fit>95")
    c.add_argument("--lag", action="store_true", help="estimate B's lag by cross-correlation and shift B by it")
    c.add_argument("--max-lag", type=float, default=1.0, help="largest lag searched, s (default 1)")
    c.set_defaults(func=_cmd_compare)

    r = sub.add_parser("replay", help="replay a recording on the twin (closed, open or pressure mode)")
    r.add_argument("recording", help="MCAP run log (hardware or twin)")
    r.add_argument("-o", "--output", required=True, help="output twin run log")
    r.add_argument("--mode", choices=("closed", "open", "pressure"), required=True,
                   help=mode_help())
    add_params_options(r, "parameter file (default models/testbed/params/bench.yaml)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="parameter override, e.g. arm.payload_kg=1")
    r.add_argument("--window", metavar="START:END",
                   help="print the replay's fit %% per signal against the recording over START:END, s from its "
                        "start (e.g. 10:28, or 10: to the end), the held-out part of a fit")
    r.add_argument("--json", action="store_true")
    r.add_argument("-q", "--quiet", "--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_replay)

    f = sub.add_parser("fit", help="fit twin parameters to a recording (MCAP) or a static force map (CSV)")
    f.add_argument("input", help="MCAP run log (dynamic fit; a robot's log on its robot's twin) or force-map CSV "
                                 "(static fit)")
    f.add_argument("--fit", required=True, metavar="GROUPS",
                   help="comma-separated: force, volume, valve, friction, inertia, gamma, hysteresis, damping, "
                        "joint (needs arm.friction_model lugre), tendon, offset, force_poly (static), or dotted "
                        "parameter names; a parameter the base file gives a range is fitted within it; a robot's "
                        "log: valve, force, volume, hysteresis, damping, tendon, gamma, offset")
    f.add_argument("-o", "--output", required=True,
                   help="output parameter file (YAML, loads as models/testbed/params/bench.yaml; a robot's log: a "
                        "robot parameter file, its physics file written beside it as <stem>.physics.yaml)")
    add_params_options(f, "base parameter file (default models/testbed/params/bench.yaml; a robot's log: the "
                          "robot's, default the file the log ran with)")
    f.add_argument("--set", action="append", metavar="KEY=VALUE", help="override of the base parameters")
    f.add_argument("--mode", choices=FIT_MODES, help="replay mode (default: open if valves recorded); "
                   + mode_help(FIT_MODES))
    f.add_argument("--start", type=float, help="fit from this time on, s")
    f.add_argument("--duration", type=float, help="fit this many seconds")
    f.add_argument("--holdout", action="store_true",
                   help="then replay the whole recording with the fitted parameters and report the fit outside "
                        "the fitted slice (--start/--duration): the held-out part")
    f.add_argument("--max-nfev", type=int, default=60, help="most residual evaluations of the optimizer (default 60); "
                   "each also costs one replay per fitted parameter for its Jacobian")
    f.add_argument("-q", "--quiet", "--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    f.add_argument("--nominal-length", type=float, help="force map: the muscle's nominal length, m")
    f.add_argument("--plot", metavar="DIR", help="write before/after plots to DIR")
    f.add_argument("--json", action="store_true", help="print the result as JSON")
    f.set_defaults(func=_cmd_fit)
