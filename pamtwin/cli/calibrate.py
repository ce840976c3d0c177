"""`pamtwin calibrate`: fit the bench's uncertain parameters, within their stated ranges, to the paper's claims."""
from __future__ import annotations

import json
import pathlib
import re
import sys

from pamtwin.cli.params_option import add_params_options, params_file
from pamtwin.cli.signals import UNKNOWN, file_outcome, interruptible, snapshot
from pamtwin.analysis import claims
from pamtwin.config import decode_text
from pamtwin.errors import ParameterError
from pamtwin.outputs import check_output, jsonable, write_text
from pamtwin.progress import Progress

START, END = "<!-- scoreboard:start -->", "<!-- scoreboard:end -->"


def _names(text: str | None) -> list[str]:
    if text is None:
        return list(claims.DEFAULT_FIT)
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names and text.strip():
        raise ParameterError(f"--fit = {text!r}: name parameters, comma-separated (e.g. muscle.damping_n_s_m)")
    return names


def _doc(path: pathlib.Path, section: str) -> None:
    """Put ``section`` between the scoreboard markers of a markdown file (appended if it has none)."""
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    block = f"{START}\n{section}\n{END}"
    if START in text and END in text:
        text = re.sub(re.escape(START) + ".*?" + re.escape(END), lambda _: block, text, flags=re.S)
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    write_text(path, text)


def _same_path(a: pathlib.Path, b: pathlib.Path) -> bool:
    import os
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


def _check_doc(path: pathlib.Path) -> None:
    """``--doc`` before the calibration: a markdown file that does not exist yet, or one that can be read as
    text (its scoreboard section is replaced, the rest kept)."""
    if not path.exists():
        return
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ParameterError(f"--doc {path}: cannot be read ({exc.strerror or exc})") from None
    text = decode_text(data, f"--doc {path}", "a markdown file", ParameterError)
    if (START in text) != (END in text):
        raise ParameterError(f"--doc {path}: holds {'only ' + (START if START in text else END)}; the scoreboard "
                             f"goes between {START} and {END} (both, or neither: then it is appended)")


def _left(args) -> str:
    """What an interrupted calibration left: its outputs are written at its end, read back here."""
    parts = [file_outcome(path, getattr(args, "before", {}).get(flag, UNKNOWN)).replace(str(path), f"{flag} {path}", 1)
             for flag, path in (("-o", args.output), ("--doc", args.doc)) if path]
    return "; ".join(parts) if parts else "no file was to be written"


def _check_testbed_file(base: pathlib.Path) -> None:
    """Refuse a robot's parameter file in one line: calibration fits the testbed to the paper's claims."""
    from pamtwin.config import load_yaml
    from pamtwin.params import is_robot_file
    if base.is_file() and is_robot_file(load_yaml(base, ParameterError)):
        raise ParameterError(f"--params {base}: a robot's parameter file (physics_file, models/<robot>/params); "
                             f"calibrate fits the testbed to the paper's claims and takes the testbed's "
                             f"(models/testbed/params/*.yaml)")


@interruptible("calibrate", _left)
def _cmd_calibrate(args) -> int:
    from pamtwin.params import DEFAULT_PARAMS, load_params
    args.before = {flag: snapshot(path) for flag, path in (("-o", args.output), ("--doc", args.doc)) if path}
    base = pathlib.Path(params_file(args) or DEFAULT_PARAMS)
    _check_testbed_file(base)
    load_params(base)       # one-line errors for a bad base file before any run
    names = _names(args.fit)
    if args.max_evals < 1 or args.max_evals > 1000:
        raise ParameterError(f"--max-evals = {args.max_evals}: must be in 1..1000")
    if not 1 <= args.workers <= 16:
        raise ParameterError(f"--workers = {args.workers}: must be in 1..16")
    if args.batch is not None and not 1 <= args.batch <= claims.MAX_BATCH:
        raise ParameterError(f"--batch = {args.batch}: must be in 1..{claims.MAX_BATCH} (members of one batch of twins)")
    out = check_output(args.output, [base]) if args.output else None
    doc = check_output(args.doc, [base], flag="--doc") if args.doc else None
    if doc is not None:
        if out is not None and _same_path(out, doc):
            raise ParameterError(f"--doc {doc}: is also the -o output (the calibrated parameter file); the "
                                 f"scoreboard and the parameters need two files")
        _check_doc(doc)
    from pamtwin.config import load_yaml
    raw = load_yaml(base, ParameterError)
    for n in names:
        claims.bounds_of(raw, n)
    sets = list(args.set or [])
    quiet = args.no_progress
    if args.no_fit:
        names = []
    def note(text):
        print(f"pamtwin: calibrate --batch: {text}", file=sys.stderr)
    with Progress(max(1, args.max_evals if names else 1), "calibrate", enabled=None if not quiet else False) as bar:
        values, scores, cost, n = claims.calibrate(base, names, args.max_evals, args.workers,
                                                   lambda k, c: bar.update(k, f"cost {c:.3g}"), sets,
                                                   batch=args.batch, updating=args.updating, note=note)
    result = {"base": str(base), "updating": args.updating, "fitted": values, "evaluations": n, "cost": cost,
              "claims_held": sum(s.holds for s in scores), "claims": [s.__dict__ for s in scores], "sets": sets}
    rel = base.resolve()
    try:
        from pamtwin.params import MODELS_DIR
        shown = "models/" + str(rel.relative_to(pathlib.Path(MODELS_DIR).resolve()))
    except ValueError:
        shown = str(base)
    tag = json.dumps({"params": shown, "sets": sets, "fitted": bool(values)})
    section = [f"<!-- calibrate: {tag} -->", f"Parameters: `{base.name}`" + (f", scenario settings {', '.join(f'`{x}`' for x in sets)}" if sets else "")
               + (f"; calibrated ({n} evaluations, cost {cost:.3g}): "
                  + ", ".join(f"`{k}` = {v:.4g}" for k, v in values.items()) if values else "") + ".", "",
               claims.scoreboard_markdown(scores)]
    if args.ablation:
        fitted = base
        tmpdir = None
        if values:
            import tempfile
            tmpdir = tempfile.TemporaryDirectory(prefix="pamtwin-ablation-")
            fitted = pathlib.Path(tmpdir.name) / "fitted.yaml"
            claims.write_params(claims.with_values(raw, values), fitted, "")
        with Progress(len(claims.ABLATION) + 1, "ablation", enabled=None if not quiet else False) as bar:
            table = claims.ablation(fitted, args.workers, sets, bar.update, batch=args.batch, note=note)
        if tmpdir:
            tmpdir.cleanup()
        result["ablation"] = {k: [s.__dict__ for s in v] for k, v in table.items()}
        section += ["", "Ablation (each non-ideality switched off in turn, the rest as above):", "",
                    claims.ablation_markdown(table)]
    if out:
        header = (f"# Calibrated by `pamtwin calibrate` from {base.name}: {', '.join(names)} fitted within their\n"
                  f"# stated ranges to the paper's claims ({result['claims_held']} of 14 hold).\n")
        with_vals = claims.with_values(raw, values)
        from pamtwin.outputs import atomic_output
        with atomic_output(out) as tmp:
            claims.write_params(with_vals, tmp, header)
    if doc:
        _doc(doc, "\n".join(section))
    if args.json:
        print(json.dumps(jsonable(result), indent=2))
    else:
        print("\n".join(section))
    return 0


def add_parsers(sub) -> None:
    c = sub.add_parser("calibrate", help="fit the uncertain parameters, within their stated ranges, to the paper's "
                                         "14 claims; print (and write) the scoreboard")
    add_params_options(c, "base parameter file (default: models/testbed/params/bench.yaml, the bench profile)")
    c.add_argument("--fit", help="comma-separated parameters to fit (each needs a stated range in the file); "
                                 f"default {','.join(claims.DEFAULT_FIT)}")
    c.add_argument("--no-fit", action="store_true", help="only measure the scoreboard of the base file")
    c.add_argument("--max-evals", type=int, default=150,
                   help="scoreboard evaluations at most (default 150: differential evolution over the fitted ranges)")
    c.add_argument("--workers", type=int, default=2, help="processes running the scenarios (results do not depend on it)")
    c.add_argument("--batch", type=int, metavar="N",
                   help=f"run the scenarios of the candidates known together N at a time as batches of twins "
                        f"(pamtwin.batch; 1..{claims.MAX_BATCH}; the same results)")
    c.add_argument("--updating", choices=claims.UPDATING, default="immediate",
                   help="differential evolution's trials: one at a time, each accepted before the next "
                        "(immediate, the default), or a generation at once (deferred: what --batch can run together)")
    c.add_argument("--set", action="append", metavar="KEY=VALUE", help="a scenario setting for every run "
                                                                       "(controller.gpc_error_units=deg)")
    c.add_argument("--ablation", action="store_true", help="also the scoreboard with each non-ideality switched off")
    c.add_argument("-o", "--output", help="write the calibrated parameter file (YAML)")
    c.add_argument("--doc", help="write the scoreboard into this markdown file, between scoreboard markers")
    c.add_argument("--json", action="store_true", help="print the result as JSON")
    c.add_argument("-q", "--quiet", "--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    c.set_defaults(func=_cmd_calibrate)
