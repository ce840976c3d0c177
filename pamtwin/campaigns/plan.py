"""A sweep's plan: its points in a stable order, each resolved into a validated scenario with a run id.

The run id is a hash of the resolved scenario and of the twin's resolved
parameters (a robot's: its twin's and its own section,
``pamtwin.robot.run.resolved_robot_run``), so points that resolve to the same
run share one id, and a restart into the same directory runs only the ids
that have no row yet.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import pathlib
import random
from typing import Any

from pamtwin.campaigns.spec import Mismatch, SweepError, SweepSpec
from pamtwin.config import build
from pamtwin.errors import ParameterError, ScenarioError
from pamtwin.params import with_overrides
from pamtwin.run.scenario import load_scenario, resolved, scenario_from_dict


@dataclasses.dataclass(frozen=True)
class PointTask:
    """What a worker gets for one run (picklable; ``pamtwin.campaigns.worker.run_point``)."""
    run_id: str
    raw: dict                       # the resolved scenario mapping
    base_dir: str
    metrics: dict                   # MetricSettings keyword arguments the sweep file gives
    atmospheric_pa: float
    angle_limit_rad: float
    controller_type: str
    scenario: str
    kind: str
    duration_s: float
    log: str | None = None          # the MCAP log to write (--keep-logs)
    robot: str | None = None        # a robot base's robot (delta, arm2, ...): the point is base + sets, below
    base: str = ""                  # robot base: the scenario (bundled name or file) ...
    sets: tuple[str, ...] = ()      # ... its --set strings ...
    given_duration_s: float | None = None   # ... and the sweep's duration_s (pamtwin.robot.run.load_robot_scenario)


@dataclasses.dataclass(frozen=True)
class PlanEntry:
    index: int
    study: str
    point: dict                     # swept key -> value (this point's own values)
    run_id: str
    task: PointTask


def points(spec: SweepSpec) -> list[tuple[str, dict]]:
    """Every (study, point) of the sweep, in a stable order: grid blocks in file order, random samples crossed."""
    grid_pts: list[tuple[str, dict]] = []
    for study in spec.grid:
        keys = list(study.axes)
        for combo in itertools.product(*(study.axes[k] for k in keys)):
            grid_pts.append((study.name, dict(zip(keys, combo))))
    if spec.random is None:
        return grid_pts
    rng = random.Random(spec.random.seed)
    samples = []
    for _ in range(spec.random.samples):
        pt = {}
        for k, d in spec.random.keys.items():
            if d.uniform is not None:
                lo, hi = d.uniform
                pt[k] = lo + (hi - lo) * rng.random()
            else:
                pt[k] = d.choice[rng.randrange(len(d.choice))]
        samples.append(pt)
    if not grid_pts:
        return [("random", s) for s in samples]
    return [(study, {**g, **s}) for study, g in grid_pts for s in samples]


def set_text(v: Any) -> str:
    """A value as ``--set`` text (``pamtwin.config.parse_scalar`` reads it back exactly)."""
    return v if isinstance(v, str) else json.dumps(v)


def canonical(x):
    """Canonical form for hashing: ints as floats, so that 0 and 0.0 give one id."""
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, dict):
        return {str(k): canonical(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [canonical(v) for v in x]
    return x


def run_id_of(resolved_scenario: dict, params_dict: dict) -> str:
    """Stable id of a run: sha256 of its resolved scenario and its twin's resolved parameters."""
    blob = json.dumps({"v": 1, "scenario": canonical(resolved_scenario), "params": canonical(params_dict)},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def point_key(study: str, point: dict) -> str:
    """One point's identity in the table (its study and values, 0 and 0.0 alike)."""
    return json.dumps([study, canonical(point)], sort_keys=True)


def resolve_point(base: str, point: dict, duration_s: float | None = None):
    """A validated scenario for ``point`` (sweep keys -> values) on ``base``; returns (Scenario, TestbedParams).

    Plain keys are applied as ``--set key=value``; ``noise.*`` as ``controller.noise.*``;
    ``controller.nominal.KEY`` and ``mismatch.*_pct`` become entries of the controller's dotted
    ``nominal`` overrides (a mismatch of x % is the twin's value times 1 + x/100; 0 % sets nothing).
    """
    # closed_loop and loop import MuJoCo: only when points are resolved, so that load_sweep,
    # points and load_results stay light
    from pamtwin.run.closed_loop import ControllerSettings
    from pamtwin.run.loop import scenario_params
    sets, nominal, given = [], {}, {}
    for k, v in point.items():
        if k.startswith("mismatch."):
            given[k[len("mismatch."):]] = v
        elif k.startswith("noise."):
            sets.append(f"controller.{k}={set_text(v)}")
        elif k.startswith("controller.nominal."):
            nominal[k[len("controller.nominal."):]] = v
        else:
            sets.append(f"{k}={set_text(v)}")
    mismatch = build(Mismatch, given, "mismatch", SweepError)
    sc = load_scenario(base, sets, duration_s=duration_s)
    p = scenario_params(sc)
    needs_closed_loop(sc, nominal, given)
    factors = {k: 1.0 + getattr(mismatch, k) / 100.0 for k in given if getattr(mismatch, k) != 0}
    if nominal or factors:
        raw = copy.deepcopy(sc.raw)
        ctrl = raw.get("controller") or {}
        raw["controller"] = ctrl
        nom = dict(ctrl.get("nominal") or {})
        nom.update(nominal)
        for k, f in factors.items():
            if k == "valve_pct":
                nom["valve.phi_coeffs"] = [c * f for c in p.valve.phi_coeffs]
                nom["valve.psi_coeffs"] = [c * f for c in p.valve.psi_coeffs]
                nom["valve.sonic_conductance_m3_s_pa"] = p.valve.sonic_conductance_m3_s_pa * f
            elif k == "force_pct":
                nom["muscle.force_coeffs"] = [c * f for c in p.muscle.force_coeffs]
            elif k == "volume_pct":
                nom["muscle.volume_coeffs"] = [c * f for c in p.muscle.volume_coeffs]
            elif k == "inertia_pct":
                nom["arm.arm_inertia_kg_m2"] = p.arm.arm_inertia_kg_m2 * f
                nom["arm.arm_mass_kg"] = p.arm.arm_mass_kg * f
                nom["arm.pulley_mass_kg"] = p.arm.pulley_mass_kg * f
                cs0 = build(ControllerSettings, ctrl, "controller", ScenarioError)
                ctrl["nominal_payload_kg"] = cs0.nominal_payload_kg * f
        ctrl["nominal"] = nom
        sc = scenario_from_dict(raw, sc.base_dir)
    if sc.kind == "closed-loop":   # the driver validates these only when the run starts: check them now
        cs = build(ControllerSettings, sc.controller, "controller", ScenarioError)
        if cs.nominal and not cs.nominal_params_file:
            with_overrides(p, cs.nominal)
    return sc, p


def resolve_robot_point(base: str, point: dict, duration_s: float | None = None):
    """A robot base's point: every key is a ``--set key=value`` of its scenario (``params.*`` a parameter
    override); returns (scenario, its ``--set`` strings, resolved scenario, resolved parameters)."""
    # the robot stage imports MuJoCo: only when points are resolved
    from pamtwin.robot.run import load_robot_scenario, resolved_robot_run
    sets = tuple(f"{k}={set_text(v)}" for k, v in point.items())
    sc = load_robot_scenario(base, sets, duration_s)
    scenario, params = resolved_robot_run(sc)
    return sc, sets, scenario, params


def robot_controller_type(sc) -> str:
    return "open-loop" if sc.kind != "closed-loop" else str(sc.controller.type)


def needs_closed_loop(sc, nominal: dict, mismatch: dict) -> None:
    """``controller.nominal.*`` and ``mismatch.*`` keys change a controller: the base must have one."""
    if (nominal or mismatch) and sc.kind != "closed-loop":
        key = f"controller.nominal.{next(iter(nominal))}" if nominal else f"mismatch.{next(iter(mismatch))}"
        raise SweepError(f"{key}: needs a closed-loop base scenario; {sc.name!r} is {sc.kind}")


def controller_type(sc) -> str:
    if sc.kind != "closed-loop":
        return "open-loop"
    return str((sc.controller or {}).get("type", "cascade"))


def log_path(outdir: pathlib.Path | None, rid: str, keep_logs: bool) -> str | None:
    """``DIR/logs/RUNID.mcap`` with ``--keep-logs``, else None."""
    return str((outdir / "logs" / f"{rid}.mcap").resolve()) if keep_logs and outdir else None


def make_plan(spec: SweepSpec, outdir: pathlib.Path | None = None, keep_logs: bool = False) -> list[PlanEntry]:
    """Resolve every point; bad values raise one-line ``SweepError`` naming the point."""
    plan = []
    where = f"{spec.path}: " if spec.path else ""
    for i, (study, pt) in enumerate(points(spec)):
        try:
            if spec.robot is not None:
                sc, sets, scenario, params = resolve_robot_point(spec.base, {**spec.sets, **pt}, spec.duration_s)
            else:
                sc, p = resolve_point(spec.base, {**spec.sets, **pt}, spec.duration_s)
        except (ScenarioError, ParameterError, SweepError) as exc:
            shown = ", ".join(f"{k}={set_text(v)}" for k, v in pt.items())
            raise SweepError(f"{where}point {i} ({shown}): {exc}") from None
        if spec.robot is not None:
            rid = run_id_of(scenario, params)
            task = PointTask(run_id=rid, raw={}, base_dir=sc.base_dir, metrics={}, atmospheric_pa=math.nan,
                             angle_limit_rad=math.nan, controller_type=robot_controller_type(sc), scenario=sc.name,
                             kind=sc.kind, duration_s=sc.duration_s, log=log_path(outdir, rid, keep_logs),
                             robot=spec.robot, base=spec.base, sets=sets, given_duration_s=spec.duration_s)
            plan.append(PlanEntry(i, study, pt, rid, task))
            continue
        rid = run_id_of(resolved(sc), p.to_dict())
        log = log_path(outdir, rid, keep_logs)
        task = PointTask(run_id=rid, raw=sc.raw, base_dir=sc.base_dir, metrics=spec.metrics.given(),
                         atmospheric_pa=p.gas.atmospheric_pa, angle_limit_rad=p.arm.angle_limit_rad,
                         controller_type=controller_type(sc), scenario=sc.name, kind=sc.kind,
                         duration_s=sc.duration_s, log=log)
        plan.append(PlanEntry(i, study, pt, rid, task))
    return plan
