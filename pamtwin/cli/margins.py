"""`pamtwin margins`: each loop of the cascade measured on the twin (crossover, gain and phase margins)."""
from __future__ import annotations

import json
import math

from pamtwin.cli.params_option import add_params_options, params_file
from pamtwin.errors import ScenarioError


def _check_plot_dir(path: str) -> None:
    import pathlib
    p = pathlib.Path(path)
    if p.exists() and not p.is_dir():
        raise ScenarioError(f"--plot {path}: exists and is not a folder")
    if not p.exists() and not p.parent.is_dir():
        raise ScenarioError(f"--plot {path}: its parent folder {p.parent} does not exist")


def _cmd_margins(args) -> int:
    from pamtwin.analysis.margins import format_report, measure_margins
    from pamtwin.progress import Progress
    from pamtwin.run.scenario import load_scenario
    sc = load_scenario(args.scenario, args.set or ())
    if args.plot is not None:
        _check_plot_dir(args.plot)
    if not (math.isfinite(args.settle) and 0.0 <= args.settle <= 60.0):
        raise ScenarioError(f"--settle = {args.settle:g}: must be in 0..60 s")
    if not 1 <= args.periods <= 20:
        raise ScenarioError(f"--periods = {args.periods}: must be in 1..20")
    with Progress(4, "margins", enabled=False if args.json or args.no_progress else None) as bar:
        report = measure_margins(sc, params_file(args), at_s=args.at, settle_s=args.settle, periods=args.periods,
                                 rms_scale=args.amplitude, progress=lambda k, name: bar.update(k, name))
    if args.plot is not None:
        from pamtwin.analysis.margins import plot_bode
        paths = plot_bode(report, args.plot)
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    else:
        print(format_report(report))
        if args.plot is not None:
            print("plots: " + ", ".join(str(p) for p in paths))
    return 0


def add_parsers(sub) -> None:
    m = sub.add_parser("margins", help="measure each loop of the cascade on the twin: crossover, gain and phase margins",
                       description="Loop analysis on the twin: at an operating point of the scenario a small "
                                   "multisine is added at each loop's break point (the pressure loops' desired rate, "
                                   "the torque reference, the GPC's acceleration command) and the loop's frequency "
                                   "response is identified from the run, with the twin's full physics. Prints "
                                   "crossover, gain margins (upper and lower) and phase margin per loop, with the "
                                   "design's linear model beside them, and the cascade's separation.")
    m.add_argument("scenario", nargs="?", default="square-4bar", help="closed-loop scenario with the cascade "
                                                                      "(default square-4bar)")
    m.add_argument("--at", type=float, default=0.0, help="operating point: the scenario's time, s; from there its "
                                                         "reference is held (default 0)")
    m.add_argument("--settle", type=float, default=1.0, help="s of rest before the excitation (default 1)")
    m.add_argument("--periods", type=int, default=3, help="2 s multisine periods averaged (default 3, after one "
                                                          "of warm-up)")
    m.add_argument("--amplitude", type=float, default=1.0, help="scale of the excitation against its default RMS "
                                                                "(default 1)")
    m.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key or a parameter")
    add_params_options(m)
    m.add_argument("--json", action="store_true", help="print the figures as JSON (loops.<name>.crossover_hz, ...)")
    m.add_argument("--plot", metavar="DIR", help="write a Bode plot (PNG) per loop into DIR")
    m.add_argument("-q", "--quiet", "--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    m.set_defaults(func=_cmd_margins)
