"""Subcommand `synth`: design the cascade's H-infinity pressure loop and GPC position loop, and print them.

The settings are those of a scenario's ``controller:`` section (same
defaults and bounds, :class:`pamtwin.run.closed_loop.ControllerSettings`),
the parameters those of the twin (``--params``, ``--set``): the sampling
period and the supply pressure come from them.

``--export DIR`` also writes the cascade built on that design (with the
nominal plant the twin's closed loop gives its controller) as a deployable
controller: ``cascade.json`` and its schema, and C99 sources of one step
(:mod:`controllers.deploy`).

``controllers`` (cvxpy, scipy) is imported inside the functions, so that
building the command line parser stays light.
"""
from __future__ import annotations

import json
import math
import os
import pathlib
import sys
import time
from typing import NamedTuple

from pamtwin.cli.params_option import add_params_options, params_file
from pamtwin.errors import ScenarioError

#: --region kinds: name -> (number of values, meaning)
REGION_KINDS = {"disk": (2, "disk:CENTER,RADIUS in rad/s"), "halfplane": (1, "halfplane:X for Re(s) < X, rad/s"),
                "sector": (1, "sector:DEG, half-angle from the negative real axis, degrees")}


def parse_region(text: str):
    """One ``--region`` value as an :class:`controllers.LMIRegion`."""
    from controllers import ControllerConfigError, LMIRegion
    allowed = "; ".join(m for _, m in REGION_KINDS.values())
    kind, sep, rest = text.partition(":")
    if not sep or kind not in REGION_KINDS:
        raise ScenarioError(f"--region {text!r}: unknown region; allowed: {allowed}")
    n, meaning = REGION_KINDS[kind]
    try:
        values = [float(x) for x in rest.split(",")]
    except ValueError:
        values = []
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ScenarioError(f"--region {text!r}: needs {n} finite number(s): {meaning}")
    try:
        if kind == "disk":
            region = LMIRegion.disk(values[0], values[1])
            if values[0] + values[1] >= 0:
                raise ScenarioError(f"--region {text!r}: the disk must lie in the left half plane "
                                    f"(center + radius < 0)")
            return region
        if kind == "halfplane":
            if values[0] >= 0:
                raise ScenarioError(f"--region {text!r}: X must be < 0 (a stable half plane Re(s) < X)")
            return LMIRegion.half_plane(-values[0])
        from pamtwin.units import deg_to_rad
        return LMIRegion.sector(deg_to_rad(values[0]))
    except ControllerConfigError as exc:
        raise ScenarioError(f"--region {text!r}: {exc}") from None


def _settings(args):
    """Controller settings and parameters from the command line."""
    from pamtwin.config import build, parse_scalar
    from pamtwin.params import load_params
    from pamtwin.run.closed_loop import ControllerSettings
    raw: dict = {"type": "cascade"}
    for key, value in (("pm_bar", args.pm_bar), ("gpc_horizon", args.horizon), ("gpc_lambda", args.lam),
                       ("gpc_error_units", args.error_units)):
        if value is not None:
            raw[key] = value
    overrides = {}
    for item in args.set or ():
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ScenarioError(f"--set {item!r}: expected KEY=VALUE (a parameter such as sim.control_dt_s=0.001, "
                                f"or controller.KEY=VALUE)")
        if key.startswith("controller."):
            raw[key[len("controller."):]] = parse_scalar(value)
        else:
            overrides[key.removeprefix("params.")] = parse_scalar(value)
    cs = build(ControllerSettings, raw, "controller", ScenarioError)
    params = load_params(params_file(args), overrides)
    return cs, params


class Synthesis(NamedTuple):
    """Both designs of one ``pamtwin synth`` call and what they were made from."""
    settings: object        # pamtwin.run.closed_loop.ControllerSettings
    params: object          # pamtwin.params.TestbedParams
    plant: object           # controllers.HinfPlant
    hinf: object            # controllers.HinfResult
    gpc: object             # controllers.gpc.GPCDesign
    seconds: dict           # synthesis wall times: {"hinf": s, "gpc": s}


def design(args) -> Synthesis:
    """Run both syntheses for the command line's settings."""
    from controllers import HinfPlant, LMIRegion, SynthesisInfeasible, design_gpc, synthesize_hinf
    from controllers.pressure_loop import shipped_design
    from pamtwin.units import BAR_PA
    cs, params = _settings(args)
    supply_bar = (params.valve.supply_pa - params.gas.atmospheric_pa) / BAR_PA
    if not 0.2 <= cs.pm_bar <= supply_bar - 0.2:
        raise ScenarioError(f"--pm-bar {cs.pm_bar}: must lie between 0.2 bar and the supply less 0.2 bar "
                            f"({supply_bar - 0.2:.2f} bar gauge), so both muscles can move around it")
    ts = params.sim.control_dt_s
    regions = [parse_region(r) for r in args.region] if args.region else [LMIRegion.disk(cs.disk_center, cs.disk_radius)]
    region = regions[0] if len(regions) == 1 else LMIRegion.intersect(*regions)
    plant = HinfPlant.paper_pressure_plant()
    t0 = time.perf_counter()
    try:
        # the design the twin's cascade runs on: the shipped one where it answers (the paper's disk at 1 ms; a
        # test pins it to a fresh synthesis), so that what is printed and exported is what was validated on the
        # twin, whatever the SDP solver's release makes of a fresh solve (1e-8 apart from one to another)
        hinf = shipped_design(region, ts) or synthesize_hinf(plant=plant, region=region, sample_time_s=ts)
    except SynthesisInfeasible as exc:
        raise ScenarioError(f"--region {' & '.join(args.region or [])}: synthesis infeasible: {exc}") from None
    t_hinf = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the GPC as the cascade builds it at run time (controllers.CascadeController)
    gpc = design_gpc(horizon=cs.gpc_horizon, lam=cs.gpc_lambda, error_units=cs.gpc_error_units)
    t_gpc = time.perf_counter() - t0
    return Synthesis(cs, params, plant, hinf, gpc, {"hinf": t_hinf, "gpc": t_gpc})


def synthesize(args, syn: Synthesis | None = None) -> dict:
    """The JSON document of ``pamtwin synth --json`` (of ``syn``, or of a new :func:`design`)."""
    from controllers.export import first_stable_horizon_bisect, gpc_to_dict, hinf_to_dict
    from pamtwin.units import BAR_PA
    syn = design(args) if syn is None else syn
    cs, params = syn.settings, syn.params
    gpc = gpc_to_dict(syn.gpc, params.sim.control_dt_s, cs.gpc_error_units, cs.preview)
    n_max = max(2 * cs.gpc_horizon, 400)
    gpc["stable_from_horizon"] = first_stable_horizon_bisect(cs.gpc_lambda, cs.gpc_error_units, n_max)
    gpc["stable_checked_up_to"] = n_max
    return {"hinf": hinf_to_dict(syn.hinf, syn.plant), "gpc": gpc,
            "pm_bar": cs.pm_bar, "pm_pa": params.gas.atmospheric_pa + cs.pm_bar * BAR_PA,
            "synthesis_s": dict(syn.seconds)}


def cascade_controller(syn: Synthesis):
    """The cascade the twin's closed loop would build for these settings, on this H-infinity design.

    The configuration is that of :func:`pamtwin.run.closed_loop.make_controller`
    (the tests compare the two), the nominal plant that of
    :class:`pamtwin.run.closed_loop.ClosedLoopDriver`; the GPC is designed
    again by the controller, from the same settings, as at run time.
    """
    from controllers import CascadeConfig, CascadeController, ControllerConfigError
    from pamtwin.params import load_params
    from pamtwin.run.closed_loop import nominal_plant
    from pamtwin.units import BAR_PA
    cs, params = syn.settings, syn.params
    if cs.type != "cascade":
        raise ScenarioError(f"controller.type = {cs.type!r}: --export writes the GPC cascade; allowed: 'cascade'")
    if cs.nominal:
        raise ScenarioError(f"controller.nominal = {cs.nominal!r}: --export takes the nominal plant from the "
                            f"parameters (--params, --set) or controller.nominal_params_file")
    nom_p = load_params(cs.nominal_params_file) if cs.nominal_params_file else params
    nominal = nominal_plant(nom_p, cs.nominal_payload_kg, cs.nominal_tube)
    dt = params.sim.control_dt_s
    try:
        return CascadeController(nominal, CascadeConfig(
            sample_time_s=dt, pm_pa=params.gas.atmospheric_pa + cs.pm_bar * BAR_PA, gpc_horizon=cs.gpc_horizon,
            gpc_lambda=cs.gpc_lambda, gpc_error_units=cs.gpc_error_units, gpc_preview=cs.preview,
            v_limit_rad_s2=cs.v_limit_rad_s2, hinf_result=syn.hinf, pressure_feedforward=cs.pressure_feedforward,
            valve_centre_compensation=cs.valve_centre_compensation))
    except ControllerConfigError as exc:
        raise ScenarioError(f"--export: {exc}") from None


def export_folder(text: str) -> pathlib.Path:
    """Check the ``--export`` folder before any work: an existing writable folder, or one that can be made."""
    allowed = "a folder that exists or can be created, and can be written"
    if not text.strip():
        raise ScenarioError(f"--export {text!r}: empty folder name; allowed: {allowed}")
    path = pathlib.Path(text)
    if path.exists() and not path.is_dir():
        raise ScenarioError(f"--export {text}: is a file; allowed: {allowed}")
    existing = next(p for p in (path, *path.absolute().parents) if p.exists())
    if not existing.is_dir():
        raise ScenarioError(f"--export {text}: {existing} is a file, not a folder; allowed: {allowed}")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ScenarioError(f"--export {text}: folder {existing} is not writable; allowed: {allowed}")
    return path


#: The most bytes read of a file in the --export folder to tell whether an earlier export wrote it.
_EXPORT_READ_LIMIT = 16 * 1024 * 1024
#: The line pam_cascade_data.h carries (controllers.deploy.c_data_header).
_DATA_HEADER_MARK = "Generated by `pamtwin synth --export`"


def _written_by_export(path: pathlib.Path, name: str) -> bool:
    """Whether ``path`` is a file an export writes, unchanged: ``cascade.json`` of the export's format,
    ``pam_cascade_data.h`` with its generated-file line, a C source or the schema exactly as the package's
    own (an edited copy is the user's work: not replaced without ``--force``)."""
    from controllers.deploy import FORMAT, template_text
    try:
        if path.stat().st_size > _EXPORT_READ_LIMIT:
            return False
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    if name == "cascade.json":
        try:
            doc = json.loads(text)
        except ValueError:
            return False
        return isinstance(doc, dict) and doc.get("format") == FORMAT
    if name == "pam_cascade_data.h":
        return _DATA_HEADER_MARK in text[:1000]
    return text == template_text(name)


def check_export_files(folder: pathlib.Path, force: bool) -> None:
    """Before any work: each file the export writes into ``folder`` is absent, or one an earlier export
    wrote (:func:`_written_by_export`), or ``--force`` is given; never a folder."""
    from controllers.deploy import TEMPLATE_FILES
    for name in ("cascade.json", "pam_cascade_data.h", *TEMPLATE_FILES):
        path = folder / name
        if not (path.exists() or path.is_symlink()):
            continue
        if path.is_dir():
            raise ScenarioError(f"--export {folder}: {path} is a folder; the export writes a file of that name")
        if not force and not _written_by_export(path, name):
            raise ScenarioError(f"--export {folder}: {path} exists and is not a file an earlier export wrote (or was "
                                f"edited since); move it away, or pass --force to replace it")


def summary(doc: dict) -> str:
    h, g = doc["hinf"], doc["gpc"]
    poles = ", ".join(f"{re:.2f}{im:+.2f}j" if im else f"{re:.2f}" for re, im in h["closed_loop_poles"])
    stable = (f"stable for N >= {g['stable_from_horizon']} (checked up to {g['stable_checked_up_to']})"
              if g["stable_from_horizon"] else f"no stable horizon up to {g['stable_checked_up_to']}")
    return "\n".join([
        f"H-infinity pressure loop: gamma = {h['gamma']:.4g} (optimum {h['gamma_opt']:.4g}), region "
        f"{h['region']['description']}",
        f"  closed-loop poles (rad/s): {poles}; discrete poles in the region: {h['discrete_poles_in_region']}",
        f"  controller u = K(s) y: D = {h['D'][0][0]:.5g}, order {len(h['A'])}; Tustin at Ts = {h['Ts']:g} s",
        f"GPC position loop: N = {g['horizon']}, lambda = {g['lambda']:g}, units {g['error_units']}, "
        f"preview {g['preview']}",
        f"  spectral radius {g['spectral_radius']:.5f} (slowest decay {g['closed_loop_decay_rad_s']:.2f} rad/s); {stable}",
        f"synthesis: H-infinity {doc['synthesis_s']['hinf']:.2f} s, GPC {doc['synthesis_s']['gpc']:.3f} s",
    ])


def _cmd_synth(args) -> int:
    folder = export_folder(args.export) if args.export is not None else None
    if folder is not None:
        check_export_files(folder, args.force)
    syn = design(args)
    ctrl = cascade_controller(syn) if folder is not None else None
    doc = synthesize(args, syn)
    print(json.dumps(doc, indent=2) if args.json else summary(doc))
    if folder is not None:
        from controllers.deploy import export_cascade
        try:
            folder.mkdir(parents=True, exist_ok=True)
            written = export_cascade(ctrl, folder)
        except OSError as exc:
            raise ScenarioError(f"--export {args.export}: cannot write ({exc.strerror or exc}: "
                                f"{exc.filename or folder})") from None
        out = sys.stderr if args.json else sys.stdout   # --json keeps stdout one JSON document
        for path in written:
            print(f"wrote {path}", file=out)
    return 0


def add_parsers(sub) -> None:
    """Add `synth`."""
    s = sub.add_parser("synth", help="design the cascade's H-infinity pressure loop and GPC and print them",
                       description="Synthesize the LMI H-infinity pressure controller (eq. 37 plant, pole region) "
                                   "and the GPC position controller (eqs. 25-36) as the cascade uses them.")
    s.add_argument("--json", action="store_true", help="print every matrix and polynomial as JSON")
    s.add_argument("--export", metavar="DIR",
                   help="also write the cascade as a deployable controller into DIR (created if missing): "
                        "cascade.json with its schema, and C99 sources of one step (pam_cascade.[ch])")
    s.add_argument("--force", action="store_true",
                   help="--export: replace files of the export's names in DIR that an earlier export did not "
                        "write (or that were edited since)")
    s.add_argument("--region", action="append", metavar="KIND:VALUES",
                   help="pole region of the pressure loop, repeat to intersect: disk:-100,15 (default), "
                        "halfplane:-50 (Re s < -50), sector:45 (degrees)")
    s.add_argument("--pm-bar", type=float, help="average pressure, bar gauge (default 4)")
    s.add_argument("--horizon", type=int, help="GPC horizon N (default 300)")
    s.add_argument("--lambda", dest="lam", type=float, help="GPC control weighting (default 0.09)")
    s.add_argument("--error-units", choices=("rad", "deg"), help="GPC error units (default: the scenario controller's, rad)")
    add_params_options(s, "parameter file (default models/testbed/params/bench.yaml)")
    s.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a parameter (sim.control_dt_s=0.002) or a controller setting (controller.preview=false)")
    s.set_defaults(func=_cmd_synth)
