"""Subcommand `params`: parameter files.  ``params from-datasheet``: a muscle's and a valve's catalogue
numbers -> a parameter file that ``pamtwin run --params`` loads (:mod:`pamtwin.datasheet`)."""
from __future__ import annotations

import json


def _cmd_from_datasheet(args) -> int:
    from pamtwin.config import load_yaml
    from pamtwin.datasheet import DatasheetError, from_datasheet, load_datasheet, params_yaml
    from pamtwin.errors import ParameterError
    from pamtwin.outputs import check_output, jsonable, write_text
    from pamtwin.params import DEFAULT_PARAMS, profile_path
    base = profile_path(args.profile) if args.profile else (args.params or DEFAULT_PARAMS)
    out = check_output(args.output, [args.datasheet, base])
    sheet = load_datasheet(load_yaml(args.datasheet, DatasheetError), str(args.datasheet))
    try:
        params, report, fit = from_datasheet(sheet, load_yaml(base, ParameterError))
    except DatasheetError as exc:                              # a law the numbers cannot give: name the file
        raise DatasheetError(f"{args.datasheet}: {exc}") from None
    write_text(out, params_yaml(params, args.datasheet))        # beside, then renamed
    if args.json:
        fit = {k: v for k, v in fit.items() if k != "force_points"}
        print(json.dumps(jsonable({"datasheet": str(args.datasheet), "base": str(base), "output": str(out),
                                   "fit": fit, "report": report}), indent=2))
    else:
        print("\n".join(report))
        print(f"parameters: {out}")
    return 0


def add_parsers(sub) -> None:
    from pamtwin.cli.params_option import add_params_options
    p = sub.add_parser("params", help="parameter files: from-datasheet (catalogue numbers -> a parameter file)",
                       description="Parameter files (the layout of models/testbed/params/bench.yaml; SI, absolute pressures).")
    ps = p.add_subparsers(dest="params_cmd", required=True, metavar="{from-datasheet}")   # errors: one line, exit 2
    d = ps.add_parser("from-datasheet", help="a muscle's and a valve's catalogue numbers -> a parameter file",
                      description="Turn a muscle's catalogue numbers (nominal length, maximum contraction, two "
                                  "volume points, force curves) and a valve's (ISO 6358 C and b, or its standard "
                                  "nominal flow and b) into a parameter file, and print the fit errors. Every other "
                                  "entry is the base file's. The written file loads as `pamtwin run --params` does. "
                                  "Example datasheet: docs/examples/mas20-mpye5-datasheet.yaml in the repository.",
                      epilog="exit status: 0 written, 2 bad input (one line naming the key, the value and what "
                             "is allowed; nothing written)")
    d.add_argument("datasheet", help="datasheet YAML: muscle: {nominal_length_m, max_contraction, volume_points, "
                                     "force_curves}, valve: {critical_pressure_ratio, sonic_conductance_l_s_bar or "
                                     "nominal_flow_l_min, supply_bar} (pressures bar gauge, contractions as fractions)")
    d.add_argument("-o", "--output", required=True, help="parameter file to write (never one of the inputs; written "
                                                         "beside and renamed, so an existing file is replaced only "
                                                         "by a complete one)")
    add_params_options(d, "base parameter file: every entry the datasheet does not give (default: the bench "
                          "profile, models/testbed/params/bench.yaml)")
    d.add_argument("--json", action="store_true", help="print the fit errors and the output as JSON")
    d.set_defaults(func=_cmd_from_datasheet)
