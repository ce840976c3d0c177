"""``pamtwin fit`` of a robot's log (the Delta's, a joint-space robot's): the twin's physics parameters fitted by
least squares over open-loop replays of the log on that robot's twin.

Groups
    Those of :data:`pamtwin.analysis.fit.GROUPS` that act on every robot's muscles, valves and gas
    (:data:`ROBOT_GROUPS`: ``valve``, ``force``, ``volume``, ``hysteresis``, ``damping``, ``tendon``, ``gamma``,
    ``offset`` = every one of the robot's muscles' ``muscles.NAME.length_offset_m``), or a numeric dotted
    parameter of those sections.  The testbed's arm (``inertia``, ``friction``, ``joint``, ``arm.*``) is not a
    robot's: its links are its MJCF and its ``mechanics``.
Replays
    :func:`pamtwin.robot.replay.replay_robot`, ``open`` mode (the default: the recorded valve commands) or
    ``pressure`` mode (the recorded pressures; then only the angles are fitted).  The parameters are those of
    the replay (the robot's file, the log's recorded overrides, ``--set``), except that a recorded override of
    a fitted parameter is left out: the fit starts from the file's value (or ``--set``'s), not from the value
    the log ran with (a twin log made with ``--set`` of a fitted parameter would otherwise start at the answer).
Residuals
    Every joint's angle ``q_rad`` and, in open mode, every muscle's pressure ``p_pa``, the twin's taken at the
    recording's times (linear interpolation on the twin's grid), each divided by that signal's standard
    deviation over the recording (so every signal weighs like its NRMSE fit, as the testbed's fit weighs
    its angle and pressures); a signal that does not vary (standard deviation 0) is left out; at most
    :data:`pamtwin.analysis.fit.MAX_SAMPLES_PER_SIGNAL` samples per signal, evenly strided.
Parameterization and bounds
    As the testbed's (:func:`pamtwin.analysis.fit.fit_parameter`): scale factors on the start values, within
    the range the physics file (or the robot's file) states beside a value, else the scale box and the field's
    own validation bounds.  ``scipy.optimize.least_squares`` (trust-region reflective, finite differences).
Output
    A robot parameter file (:func:`write_robot_params`): the robot file's sections (its ``base_file`` merged
    in) with ``physics_file`` naming a complete copy of its physics file written beside it
    (``<OUT stem>.physics.yaml``), the fitted values and the overrides the fit ran with set in whichever of the
    two files holds them (``muscles.*``, the robot's own ``arm`` keys and ``mechanics.*`` in OUT, the rest in
    the physics file); both are checked by loading them and then renamed into place.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import pathlib
import shutil
import tempfile
import time
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np
import yaml
from scipy.optimize import least_squares

from pamtwin.analysis.compare import fit_percent
from pamtwin.analysis.fit import (GROUPS, MAX_SAMPLES_PER_SIGNAL, DynamicFit, FitError, check_fit_options,
                                  expand_groups, fit_parameter, replay_residuals, stated_ranges)
from pamtwin.config import load_yaml, nearest, set_dotted
from pamtwin.errors import ParameterError, PamtwinError
from pamtwin.log.robot import read_robot
from pamtwin.params import MuscleEntry, TestbedParams
from pamtwin.robot import load_robot
from pamtwin.robot.replay import ROBOT_MODES, aligned, log_name, log_robot, replay_robot, replay_setup, robot_setup

__all__ = ["ROBOT_GROUPS", "RobotFit", "check_robot_groups", "expected_robot_replays", "fit_robot_log",
           "format_robot_fit", "write_robot_params", "physics_path_of", "check_fit_output"]

#: the groups of :data:`pamtwin.analysis.fit.GROUPS` a robot's log can fit (its muscles', valves', gas's)
ROBOT_GROUPS = ("valve", "force", "volume", "hysteresis", "damping", "tendon", "gamma", "offset")
#: sections of the twin's physics a dotted name of a robot's fit may name
ROBOT_SECTIONS = ("gas", "muscle", "valve", "line", "sensors", "tendon", "muscles")


@dataclasses.dataclass
class RobotFit(DynamicFit):
    """:func:`fit_robot_log`'s result: :class:`pamtwin.analysis.fit.DynamicFit`'s fields (``before``/``after``
    by signal: ``<joint>.q`` and ``<muscle>.p``), the robot, the recorded overrides of the fitted parameters
    that the fit's start left out, and the fitted robot's parameter file's inputs."""
    robot: str = ""
    params_file: str = ""
    left_out_overrides: dict = dataclasses.field(default_factory=dict)
    overrides: dict = dataclasses.field(default_factory=dict)     # those the fit ran with (recorded + --set)
    JSON_KEYS: ClassVar[tuple[str, ...]] = (
        "input", "kind", "robot", "mode", "params_file", "scenario_overrides", "left_out_overrides", "samples",
        "residuals", "signals_fitted", "parameters", "correlation", "cost_before", "cost_after", "nfev", "status",
        "recovered", "before", "after", "wall_s")


def check_robot_groups(groups: str | Sequence[str], robot: str) -> list[str]:
    """The items of ``groups`` (``"valve,force"``), each a robot's group or a dotted name of a section of the
    twin's muscles, valves and gas; a testbed-only group or ``arm.*`` is refused in one line."""
    items = [s.strip() for s in (groups.split(",") if isinstance(groups, str) else groups) if s.strip()]
    for it in items:
        if it in GROUPS and it not in ROBOT_GROUPS or it == "force_poly":
            raise FitError(f"--fit {it}: fits the testbed's arm, not a robot's; a log of robot {robot} fits "
                           f"{', '.join(ROBOT_GROUPS)} or a dotted parameter of {', '.join(ROBOT_SECTIONS)}")
        if it not in GROUPS and ("." not in it or it.split(".")[0] not in ROBOT_SECTIONS):
            raise FitError(f"--fit {it}: not a group or a parameter of the muscles, valves or gas; a log of robot "
                           f"{robot} fits {', '.join(ROBOT_GROUPS)} or a dotted parameter of "
                           f"{', '.join(ROBOT_SECTIONS)}{nearest(it, ROBOT_GROUPS)}")
    return items


def _at(tree: Mapping, dotted: str):
    cur: Any = tree
    for part in dotted.split("."):
        cur = cur[part]
    return cur


def _unit_of(physics_raw: dict, robot_raw: dict, name: str) -> str:
    for raw in (robot_raw, physics_raw):
        try:
            leaf = _at(raw, name)
        except (KeyError, TypeError):
            continue
        if isinstance(leaf, dict) and isinstance(leaf.get("unit"), str):
            return leaf["unit"]
    parts = name.split(".")
    if len(parts) == 3 and parts[0] == "muscles":     # a muscle's entry: its field's unit
        for g in dataclasses.fields(MuscleEntry):
            if g.name == parts[2]:
                return g.metadata.get("unit") or ""
    return ""


def _resolved_robot_file(path: pathlib.Path) -> dict:
    """A robot parameter file's sections, its ``base_file``'s merged under them (as the robot's loader does)."""
    raw = load_yaml(path, ParameterError)
    if isinstance(raw, dict) and "base_file" in raw:
        base = load_yaml(path.parent / str(raw["base_file"]), ParameterError)
        raw = {**base, **{k: v for k, v in raw.items() if k != "base_file"}}
    return copy.deepcopy(raw)


def physics_path_of(out) -> pathlib.Path:
    """The physics file written beside a fitted robot parameter file ``out``: ``<stem>.physics.yaml``."""
    out = pathlib.Path(out)
    return out.with_name(f"{out.stem}.physics.yaml")


#: the first line of the two files a robot fit writes: such a file may be replaced by another fit
HEADS = ("# pamtwin robot parameters fitted by `pamtwin fit`", "# pamtwin physics of ")


def check_fit_output(out, inputs=()) -> None:
    """``out`` may take a fit's two files: a YAML name, neither file an input (``inputs``: the recording, the
    base parameter file and its physics file), and each either absent or written by an earlier fit."""
    out = pathlib.Path(out)
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise FitError(f"-o {out}: a fitted robot parameter file is YAML; name it .yaml or .yml")
    for target in (out, physics_path_of(out)):
        for inp in inputs:
            if inp is not None and target.resolve() == pathlib.Path(inp).resolve():
                raise FitError(f"-o {out}: would write {target}, an input of this fit; choose another output")
        if target.exists():
            try:
                first = target.read_text(errors="replace").split("\n", 1)[0]
            except OSError:
                first = ""
            if not first.startswith(HEADS):
                raise FitError(f"-o {out}: {target} exists and is not a file `pamtwin fit` wrote; choose another "
                               f"output or remove it")


def _scores(rec: Mapping[str, np.ndarray], twin: Mapping[str, np.ndarray], units: Mapping[str, str]) -> dict:
    out = {}
    for k, x in rec.items():
        ok = np.isfinite(x) & np.isfinite(twin[k])
        e = twin[k][ok] - x[ok]
        out[k] = {"rmse": float(np.sqrt(np.mean(e ** 2))) if e.size else math.nan,
                  "fit_pct": fit_percent(x[ok], twin[k][ok]), "unit": units[k]}
    return out


def fit_robot_log(log, groups, params=None, overrides: Mapping[str, Any] | None = None, mode: str = "open",
                  max_nfev: int = 60, progress=None) -> RobotFit:
    """Fit ``groups`` to a robot's ``log`` (read by :func:`pamtwin.log.read_log`) by least squares over open
    replays on its robot's twin (see the module docstring).  ``params``: the robot's parameter file (default:
    the file the replay would use), ``overrides``: dotted ``--set`` overrides of the twin's parameters.
    ``progress``: a :class:`pamtwin.progress.Progress` updated after each replay, or None."""
    w0 = time.perf_counter()
    check_fit_options(max_nfev=max_nfev)
    name, robot = log_name(log), log_robot(log)
    if mode not in ROBOT_MODES:
        raise FitError(f"--mode {mode}: a log of robot {robot} is fitted on replays in the modes "
                       f"{', '.join(ROBOT_MODES)}")
    items = check_robot_groups(groups, robot)
    spec = load_robot(robot)
    user = dict(overrides or {})
    setup, path, ov = replay_setup(log, spec, params, user)
    names = expand_groups(items, setup.params.to_dict())
    recorded = {k: v for k, v in ov.items() if k not in user}
    left_out = {k: v for k, v in recorded.items() if k in names}
    start_ov = {k: v for k, v in ov.items() if k not in left_out}
    if left_out:
        setup = robot_setup(spec, path, start_ov)
    base: TestbedParams = setup.params
    bdict = base.to_dict()
    path = pathlib.Path(path)
    robot_raw = _resolved_robot_file(path)
    physics_file = path.parent / str(robot_raw["physics_file"])
    ranges = {**stated_ranges(physics_file), **stated_ranges(path)}
    fps = [fit_parameter(n, _at(bdict, n), bdict, ranges) for n in names]

    rl = aligned(read_robot(log))
    t = np.asarray(rl.joints[next(iter(spec.joints))]["t_s"], float)
    tr = t - t[0]
    rec, units = {}, {}
    for j in spec.joints:
        rec[f"{j}.q"], units[f"{j}.q"] = np.asarray(rl.joints[j]["q_rad"], float), "rad"
    if mode == "open":
        for m in spec.muscles:
            rec[f"{m}.p"], units[f"{m}.p"] = np.asarray(rl.muscles[m]["p_pa"], float), "Pa"
    targets = []
    for k, x in rec.items():
        ok = np.isfinite(x)
        sd = float(np.std(x[ok])) if ok.any() else 0.0
        if sd > 0:
            targets.append((k, x, ok, sd))
    if not targets:
        raise FitError(f"{name}: no varying joint angle or muscle pressure to fit on")
    pick = np.unique(np.linspace(0, len(t) - 1, int(min(len(t), MAX_SAMPLES_PER_SIGNAL))).round().astype(int))
    nfev = [0]

    def values_at(theta) -> dict:
        return {f.name: f.value(th) for f, th in zip(fps, theta)}

    def sim_at(theta) -> dict:
        res = replay_robot(log, mode, params=path, overrides={**start_ov, **values_at(theta)}, progress=False)
        grid = res["signals"]["t_s"]
        out = {}
        for k in rec:
            who, _, what = k.rpartition(".")
            y = res["joints"][who]["q_rad"] if what == "q" else res["muscles"][who]["p_pa"]
            out[k] = np.interp(tr, grid, y, right=math.nan)
        return out

    residuals = replay_residuals(sim_at, targets, pick, nfev, progress)

    x0 = np.ones(len(fps))
    r0 = residuals(x0)
    sol = least_squares(residuals, x0, bounds=(np.array([f.lo for f in fps]), np.array([f.hi for f in fps])),
                        diff_step=1e-3, x_scale=1.0, max_nfev=max_nfev, xtol=1e-8, ftol=1e-10, gtol=1e-10)
    theta, J = sol.x, sol.jac
    m, n = J.shape
    s2 = float(np.sum(sol.fun ** 2) / max(1, m - n))
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
        sd_theta = np.sqrt(np.clip(np.diag(cov), 0, None))
        corr = (cov / np.outer(sd_theta, sd_theta)).tolist() if np.all(sd_theta > 0) else None
    except np.linalg.LinAlgError:
        sd_theta, corr = np.full(n, math.nan), None
    before, after = sim_at(x0), sim_at(theta)
    pars = []
    for f, th, sd in zip(fps, theta, sd_theta):
        row = {"name": f.name, "base": f.base, "value": f.value(th)}
        if f.scaled:
            row.update(scale=float(th), scale_std=float(sd))
        row.update(std=f.std(float(sd)), unit=_unit_of(load_yaml(physics_file, ParameterError), robot_raw, f.name),
                   bounds_by=f.bounded_by)
        if f.value_bounds is not None:
            row["bounds"] = list(f.value_bounds)
        row["theta_bounds"] = [float(f.lo), float(f.hi)]      # of the scale (or the fraction of a zero's bounds)
        row["at_bound"] = bool(min(th - f.lo, f.hi - th) <= 1e-6 * max(1.0, f.hi - f.lo))
        pars.append(row)
    fitted = robot_setup(spec, path, {**start_ov, **values_at(theta)})
    return RobotFit(name if not getattr(log, "path", None) else str(log.path), mode, dict(recorded), int(len(t)),
                    int(m), [k for k, *_ in targets], pars, corr, float(0.5 * np.sum(r0 ** 2)), float(sol.cost),
                    nfev[0], sol.message, bool(getattr(log, "recovered", False)), _scores(rec, before, units),
                    _scores(rec, after, units), time.perf_counter() - w0, params=fitted.params, recording=rec,
                    replay_after=after, robot=spec.name, params_file=str(path), left_out_overrides=left_out,
                    overrides={**start_ov, **values_at(theta)})


def expected_robot_replays(groups, robot: str, max_nfev: int) -> int:
    """The most replays a fit of ``groups`` to a log of ``robot`` runs (as
    :func:`pamtwin.analysis.fit.expected_replays`: each evaluation, one per parameter for each Jacobian), and the
    two that score the start and the fit."""
    n_muscles = len(load_robot(robot).muscles)
    n = sum(sum(n_muscles if ".*." in k else 1 for k in GROUPS.get(g, (g,))) for g in check_robot_groups(groups, robot))
    return 3 + max(1, max_nfev) * (n + 1)


def _fmt(v) -> str:
    return f"[{', '.join(f'{x:.5g}' for x in v)}]" if isinstance(v, (list, tuple)) else f"{v:.6g}"


def format_robot_fit(res: RobotFit) -> str:
    """What ``pamtwin fit`` prints of a robot's fit: each parameter's start, fitted value and bounds, the cost
    before and after, each signal's fit % and RMSE before and after."""
    lines = [f"fit to {res.input} (robot {res.robot}, {res.mode} replays of {res.samples} samples, {res.nfev} "
             f"replays, {res.wall_s:.1f} s)"]
    if res.left_out_overrides:
        lines.append("  started from the parameter file, not the log's recorded "
                     + ", ".join(f"{k}={v}" for k, v in res.left_out_overrides.items()))
    for p in res.parameters:
        lo, hi = p.get("bounds", p["theta_bounds"])
        scale = f" (scale {p['scale']:.5f} +/- {p['scale_std']:.2g})" if "scale" in p else ""
        edge = " (at its bound)" if p.get("at_bound") else ""
        what = "bounds" if "bounds" in p else "scale within"
        lines.append(f"  {p['name']}: {_fmt(p['base'])} -> {_fmt(p['value'])} {p['unit']}{scale}, {what} "
                     f"[{_fmt(lo)}, {_fmt(hi)}] ({p['bounds_by']}){edge}")
    lines.append(f"  cost {res.cost_before:.6g} -> {res.cost_after:.6g} ({res.residuals} residuals; {res.status})")
    w = max(8, max(len(k) for k in res.after))
    lines.append(f"  {'signal':{w}s} {'fit % before':>13s} {'after':>8s} {'RMSE before':>12s} {'after':>10s}")
    for k, a in res.after.items():
        b = res.before.get(k, {})
        lines.append(f"  {k:{w}s} {b.get('fit_pct', math.nan):13.2f} {a['fit_pct']:8.2f} "
                     f"{b.get('rmse', math.nan):12.4g} {a['rmse']:10.4g} {a['unit']}")
    return "\n".join(lines)


def _place(robot_raw: dict, physics_raw: dict, key: str) -> tuple[dict, str, Any]:
    """Which file holds dotted ``key``: (that file's tree, the key within it, the class checking its names)."""
    head, _, rest = key.partition(".")
    if head == "mechanics":
        return robot_raw.setdefault("mechanics", {}), rest, None
    if head == "muscles" or (head == "arm" and rest in (robot_raw.get("arm") or {})):
        return robot_raw, key, None
    return physics_raw, key, TestbedParams


def write_robot_params(res: RobotFit, out) -> pathlib.Path:
    """Write the fitted robot parameter file ``out`` and its physics file beside it (:func:`physics_path_of`):
    the fitted leaves as ``{value, unit, range (where the file stated one), source}``, the overrides the fit ran
    with set; both checked by loading them (the robot's own loader), then renamed into place."""
    out = pathlib.Path(out)
    src = pathlib.Path(res.params_file)
    robot_raw = _resolved_robot_file(src)
    physics_src = src.parent / str(robot_raw["physics_file"])
    physics_raw = load_yaml(physics_src, ParameterError)
    fitted = {p["name"]: p for p in res.parameters}
    for k, v in res.overrides.items():
        if k not in fitted:
            tree, key, cls = _place(robot_raw, physics_raw, k)
            set_dotted(tree, key, v, ParameterError, cls)
    what = f"fit to {pathlib.Path(res.input).name} (robot {res.robot}, {res.mode} replays)"
    for k, p in fitted.items():
        tree, key, cls = _place(robot_raw, physics_raw, k)
        set_dotted(tree, key, p["value"], ParameterError, cls)
        parts = key.split(".")
        sec = _at(tree, ".".join(parts[:-1])) if len(parts) > 1 else tree
        leaf = sec[parts[-1]]
        val = p["value"]
        new = {"value": [float(x) for x in val] if isinstance(val, (list, tuple)) else float(val)}
        if p.get("unit"):
            new["unit"] = p["unit"]
        if isinstance(leaf, dict) and "range" in leaf:
            new["range"] = leaf["range"]
        how = (f"scale {p['scale']:.5g} +/- {p['scale_std']:.2g} (1 sigma) on the start value" if "scale" in p
               else f"{val:.6g} +/- {p['std']:.2g} (1 sigma)")
        new["source"] = f"{what}: {how}"
        sec[parts[-1]] = new
    phys_out = physics_path_of(out)
    check_fit_output(out, [res.input, src, physics_src, src.parent / str(robot_raw.get("base_file", src.name))])
    robot_raw["physics_file"] = phys_out.name
    names = ", ".join(fitted)
    heads = (f"{HEADS[0]} to {pathlib.Path(res.input).name}\n"
             f"# base: {src.name}; physics: {phys_out.name}; fitted: {names}\n",
             f"{HEADS[1]}{out.name}, fitted by `pamtwin fit` to {pathlib.Path(res.input).name}\n"
             f"# base: {physics_src.name}; fitted: {names}\n")
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent))
    try:
        (tmp / out.name).write_text(heads[0] + yaml.safe_dump(robot_raw, sort_keys=False, width=110))
        (tmp / phys_out.name).write_text(heads[1] + yaml.safe_dump(physics_raw, sort_keys=False, width=110))
        try:
            robot_setup(load_robot(res.robot), tmp / out.name)   # the robot loads it as it is
        except PamtwinError as exc:
            raise FitError(f"the fitted parameters are not a valid parameter file of robot {res.robot} "
                           f"({str(exc).replace(str(tmp), str(out.parent))}); {out} was not written") from None
        (tmp / phys_out.name).replace(phys_out)
        (tmp / out.name).replace(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out
