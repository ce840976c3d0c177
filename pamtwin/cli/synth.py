"""Subcommand `synth`: design the cascade's H-infinity pressure loop and GPC position loop, and print them.

The settings are those of a scenario's ``controller:`` section (same
defaults and bounds, :class:`pamtwin.run.closed_loop.ControllerSettings`),
the parameters those of the twin (``--params``, ``--set``): the sampling
period and the supply pressure come from them.
"""
from __future__ import annotations

import json
import math
import time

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
    params = load_params(args.params, overrides)
    return cs, params


def synthesize(args) -> dict:
    """Run both syntheses; the JSON document of ``pamtwin synth --json``."""
    from controllers import HinfPlant, LMIRegion, SynthesisInfeasible, design_gpc, synthesize_hinf
    from controllers.export import first_stable_horizon_bisect, gpc_to_dict, hinf_to_dict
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
        hinf = synthesize_hinf(plant=plant, region=region, sample_time_s=ts)
    except SynthesisInfeasible as exc:
        raise ScenarioError(f"--region {' & '.join(args.region or [])}: synthesis infeasible: {exc}") from None
    t_hinf = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the GPC as the cascade builds it at run time (controllers.CascadeController)
    design = design_gpc(horizon=cs.gpc_horizon, lam=cs.gpc_lambda, error_units=cs.gpc_error_units)
    t_gpc = time.perf_counter() - t0
    gpc = gpc_to_dict(design, ts, cs.gpc_error_units, cs.preview)
    n_max = max(2 * cs.gpc_horizon, 400)
    gpc["stable_from_horizon"] = first_stable_horizon_bisect(cs.gpc_lambda, cs.gpc_error_units, n_max)
    gpc["stable_checked_up_to"] = n_max
    return {"hinf": hinf_to_dict(hinf, plant), "gpc": gpc,
            "pm_bar": cs.pm_bar, "pm_pa": params.gas.atmospheric_pa + cs.pm_bar * BAR_PA,
            "synthesis_s": {"hinf": t_hinf, "gpc": t_gpc}}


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
    doc = synthesize(args)
    print(json.dumps(doc, indent=2) if args.json else summary(doc))
    return 0


def add_parsers(sub) -> None:
    """Add `synth`."""
    s = sub.add_parser("synth", help="design the cascade's H-infinity pressure loop and GPC and print them",
                       description="Synthesize the LMI H-infinity pressure controller (eq. 37 plant, pole region) "
                                   "and the GPC position controller (eqs. 25-36) as the cascade uses them.")
    s.add_argument("--json", action="store_true", help="print every matrix and polynomial as JSON")
    s.add_argument("--region", action="append", metavar="KIND:VALUES",
                   help="pole region of the pressure loop, repeat to intersect: disk:-100,15 (default), "
                        "halfplane:-50 (Re s < -50), sector:45 (degrees)")
    s.add_argument("--pm-bar", type=float, help="average pressure, bar gauge (default 4)")
    s.add_argument("--horizon", type=int, help="GPC horizon N (default 300)")
    s.add_argument("--lambda", dest="lam", type=float, help="GPC control weighting (default 0.09)")
    s.add_argument("--error-units", choices=("rad", "deg"), help="GPC error units (default rad)")
    s.add_argument("--params", help="parameter file (default models/testbed.yaml)")
    s.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a parameter (sim.control_dt_s=0.002) or a controller setting (controller.preview=false)")
    s.set_defaults(func=_cmd_synth)
