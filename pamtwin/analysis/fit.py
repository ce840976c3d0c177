"""Grey-box identification of twin parameters from a recording: ``pamtwin fit``.

Dynamic fits (an MCAP run log, e.g. an imported hardware recording)
    ``scipy.optimize.least_squares`` (trust-region reflective, finite-
    difference Jacobian) over replays of the recording (``pamtwin.analysis.replay``):
    ``open`` mode where the recording has valve voltages, else ``pressure``
    mode; open needs angle_rad, p1_pa, p2_pa, u1_v, u2_v, pressure needs
    p1_pa, p2_pa (and fits on angle_rad when recorded: a recording of time
    and angle only cannot be fitted).  Residuals: the recorded angle and, in open mode, both pressures,
    each divided by its standard deviation over the recording (so every
    signal weighs like its NRMSE fit), on at most 4000 samples per signal
    (evenly strided), samples flagged ``gap`` left out.
Static fits (a force-map CSV: ``length_m, pressure_Pa, force_N`` per row, or
the wide table ``pressure_Pa, F_N_at_L_<L>_m...``)
    ``F = (p - p0) g(s)`` of eq. (6) against the measured force at each
    non-zero point; pressures in the map are gauge.  A map of another muscle
    length is moved to the twin's muscle at equal contraction:
    ``s = rest_length_m * L / L0`` with ``L0`` the map's nominal length
    (taken from a ``DMSP-<bore>-<length>`` file name, or ``nominal_length_m``).
    Zero-force entries are censored (no tension at that contraction), left
    out of the fit and reported as violations where the fit predicts more
    than 5 % of the map's largest force.

Parameters are fitted as **scale factors** on the base file's values (start
1): a whole coefficient vector (``muscle.force_coeffs``,
``muscle.volume_coeffs``) is scaled as one number, because its six (four)
raw polynomial coefficients are strongly correlated and ill-conditioned
(condition number > 1e10 in the raw basis).  The static map alone also
allows ``force_poly``: all six force coefficients, solved in the centred,
scaled basis ``x = (s - sc)/ss`` and converted back.

Groups: ``force`` (scale on ``muscle.force_coeffs``), ``force_poly`` (static
only), ``volume`` (scale on ``muscle.volume_coeffs``), ``valve``
(``valve.sonic_conductance_m3_s_pa`` and ``valve.critical_pressure_ratio``),
``friction`` (``arm.viscous_friction_nm_s_rad``, ``arm.coulomb_friction_nm``),
``inertia`` (``arm.arm_inertia_kg_m2``), ``gamma`` (``gas.gamma``); the
optional non-idealities: ``hysteresis`` (the braid's Dahl friction
``muscle.friction_n``, ``muscle.friction_n_per_pa``,
``muscle.friction_stiffness_n_m``), ``damping`` (``muscle.damping_n_s_m``),
``joint`` (the LuGre joint: ``arm.coulomb_friction_nm``, ``arm.stiction_nm``,
``arm.stribeck_velocity_rad_s``, ``arm.bristle_stiffness_nm_rad``,
``arm.bristle_damping_nm_s_rad``, ``arm.viscous_friction_nm_s_rad``; the base
must have ``arm.friction_model: lugre``), ``tendon`` (``tendon.stiffness_n_m``,
``tendon.damping_n_s_m``), ``offset`` (every muscle's
``muscles.NAME.length_offset_m``); or any numeric dotted parameter name.

Bounds: a parameter whose base file states a plausible range (``{value,
range: [lo, hi]}``, :func:`stated_ranges`) is searched within it (the fitted
file keeps the range).  Otherwise within the 0.05-20 scale box (tighter for
``valve.critical_pressure_ratio``, ``gas.gamma``, the inertia) and within the
field's own validation bounds.  A base of 0 cannot be scaled: it is searched
over its bounds' width (``value = unit (theta - 1)``), which needs finite
bounds (a range).

Uncertainty: ``cov = s^2 (J^T J)^-1`` with ``s^2 = sum(r^2) / (m - n)``, at
the solution, in scale-factor space, times the base value (or the unit of a
zero base).  Samples 1 ms apart are not independent, so these are lower
bounds on the real uncertainty (they assume white residuals); a parameter at
its bound (``at_bound``) has no meaningful one.

Held out: ``holdout=True`` (``pamtwin fit --holdout``) replays the whole
recording from its first sample with the fitted parameters and scores the
samples outside the fitted slice (``--start``/``--duration``), and, for
comparison, those inside it; ``pamtwin replay --window START:END`` scores any
replay over a window of the recording.

The output is a parameter file the twin loads as it is: the base file's
YAML with the fitted leaves replaced by ``{value, unit, source: "fit to
..."}``.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib
import re
import time
import typing
from typing import Any, ClassVar, Mapping, NamedTuple, Sequence

import numpy as np
import yaml
from scipy.optimize import least_squares

from pamtwin.analysis.compare import Comparison, compare_signals, fit_percent
from pamtwin.analysis.modes import FIT_MODES
from pamtwin.analysis.replay import (mode_check, on_recording_times, prepare, replay, replay_params,
                                     scenario_overrides, simulate)
from pamtwin.config import load_yaml, nearest, set_dotted
from pamtwin.errors import ParameterError, PamtwinError, SimulationDiverged
from pamtwin.log import RunLog, finite_signal, read_log
from pamtwin.log.csvio import read_table
from pamtwin.outputs import atomic_output, save_figure
from pamtwin.params import DEFAULT_PARAMS, MuscleEntry, TestbedParams, load_params, params_from_dict, with_overrides
from pamtwin.physics.muscle import force_gain_m2

GROUPS: dict[str, tuple[str, ...]] = {
    "force": ("muscle.force_coeffs",),
    "volume": ("muscle.volume_coeffs",),
    "valve": ("valve.sonic_conductance_m3_s_pa", "valve.critical_pressure_ratio"),
    "friction": ("arm.viscous_friction_nm_s_rad", "arm.coulomb_friction_nm"),
    "inertia": ("arm.arm_inertia_kg_m2",),
    "gamma": ("gas.gamma",),
    # the optional non-idealities (pamtwin.physics.friction, pamtwin.physics.tendon)
    "hysteresis": ("muscle.friction_n", "muscle.friction_n_per_pa", "muscle.friction_stiffness_n_m"),
    "damping": ("muscle.damping_n_s_m",),
    "joint": ("arm.coulomb_friction_nm", "arm.stiction_nm", "arm.stribeck_velocity_rad_s",
              "arm.bristle_stiffness_nm_rad", "arm.bristle_damping_nm_s_rad", "arm.viscous_friction_nm_s_rad"),
    "tendon": ("tendon.stiffness_n_m", "tendon.damping_n_s_m"),
    # each muscle's length offset (``*``: every entry of the base's ``muscles``): the angle's zero and the
    # pretension, for a recording whose encoder zero is not the twin's
    "offset": ("muscles.*.length_offset_m",),
}
#: groups whose parameters act only with a setting of the base file: (dotted setting, value, why)
REQUIRES: dict[str, tuple[str, str, str]] = {
    "joint": ("arm.friction_model", "lugre", "the LuGre joint friction's parameters"),
}
STATIC_GROUPS = ("force", "force_poly")
MAX_SAMPLES_PER_SIGNAL = 4000


class FitError(PamtwinError, ValueError):
    """Bad fit request (unknown group, nothing to fit on)."""


class _FitResult:
    """JSON of a fit result: the keys of ``JSON_KEYS`` in order, then ``plots`` and ``output`` where set."""
    JSON_KEYS: ClassVar[tuple[str, ...]] = ()

    def to_json(self) -> dict:
        out = {k: getattr(self, k) for k in self.JSON_KEYS}
        held = getattr(self, "holdout", None)
        if held is not None:
            out["holdout"] = {k: v for k, v in held.items() if k != "replay"}
        for k in ("plots", "output"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        return out


@dataclasses.dataclass
class DynamicFit(_FitResult):
    """:func:`fit_log`'s result: ``parameters`` rows (name, base, value, scale, scale_std, std, unit),
    per-signal ``before``/``after`` (rmse, fit_pct, unit), the fitted ``params`` and its replay."""
    input: str
    mode: str
    scenario_overrides: dict
    samples: int
    residuals: int
    signals_fitted: list[str]
    parameters: list[dict]
    correlation: list | None
    cost_before: float
    cost_after: float
    nfev: int
    status: str
    recovered: bool
    before: dict
    after: dict
    wall_s: float
    params: TestbedParams = dataclasses.field(repr=False)          # the fitted parameters
    recording: dict = dataclasses.field(repr=False)                # the fitted slice of the recording
    replay_after: dict = dataclasses.field(repr=False)             # the fitted twin on the recording's times
    plots: list[str] | None = None
    output: str | None = None
    holdout: dict | None = None   # with holdout=True: the whole recording's replay scored outside the slice
    kind: ClassVar[str] = "dynamic"
    JSON_KEYS: ClassVar[tuple[str, ...]] = (
        "input", "kind", "mode", "scenario_overrides", "samples", "residuals", "signals_fitted", "parameters",
        "correlation", "cost_before", "cost_after", "nfev", "status", "recovered", "before", "after", "wall_s")


class ForceMap(NamedTuple):
    """A static force map's points and the twin muscle's length at each (equal contraction)."""
    length_m: np.ndarray
    pressure_pa: np.ndarray   # gauge
    force_n: np.ndarray
    s_m: np.ndarray


@dataclasses.dataclass
class StaticFit(_FitResult):
    """:func:`fit_forcemap`'s result: the force law's ``parameters`` row, ``before``/``after`` errors
    (rms_n, max_error_n, fit_pct, censored_violations), the fitted ``params`` and the map."""
    input: str
    nominal_length_m: float
    rest_length_m: float
    points: int
    nonzero_points: int
    parameters: list[dict]
    before: dict
    after: dict
    wall_s: float
    params: TestbedParams = dataclasses.field(repr=False)
    data: ForceMap = dataclasses.field(repr=False)
    plots: list[str] | None = None
    output: str | None = None
    kind: ClassVar[str] = "static"
    mode: ClassVar[None] = None
    JSON_KEYS: ClassVar[tuple[str, ...]] = (
        "input", "kind", "nominal_length_m", "rest_length_m", "points", "nonzero_points", "parameters", "before",
        "after", "wall_s")


def _get(d: dict, dotted: str):
    cur = d
    for part in dotted.split("."):
        if not isinstance(cur, dict) or part not in cur:
            raise KeyError(dotted)
        cur = cur[part]
    return cur


def expand_groups(spec: str | Sequence[str], base_dict: dict, static: bool = False) -> list[str]:
    """``"force,valve"`` -> dotted parameter names (``force_poly`` kept as it is)."""
    items = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec) if s.strip()]
    if not items:
        raise FitError("--fit: name at least one parameter group (" + ", ".join(list(GROUPS) + ["force_poly"]) + ")")
    names: list[str] = []
    for it in items:
        if it == "force_poly":
            if not static:
                raise FitError("--fit force_poly: only for a static force map (CSV); a dynamic fit scales the "
                               "coefficients with 'force'")
            names.append(it)
            continue
        if static and it not in STATIC_GROUPS:
            raise FitError(f"--fit {it}: a static force map can only fit force (a scale) or force_poly")
        if it in GROUPS:
            if it in REQUIRES:
                key, want, what = REQUIRES[it]
                have = _get(base_dict, key)
                if have != want:
                    raise FitError(f"--fit {it}: fits {what}, which act only with {key} = {want}; the base has "
                                   f"{key} = {have} (set it in the base file, or --set {key}={want})")
            for n in GROUPS[it]:
                if ".*." in n:
                    head, tail = n.split(".*.")
                    names.extend(f"{head}.{k}.{tail}" for k in base_dict[head])
                else:
                    names.append(n)
            continue
        try:
            v = _get(base_dict, it)
        except KeyError:
            raise FitError(f"--fit {it}: not a group or a parameter{nearest(it, list(GROUPS) + ['force_poly'])}") from None
        if isinstance(v, bool) or not (isinstance(v, (int, float)) or
                                       (isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) for x in v))):
            raise FitError(f"--fit {it}: {it} = {v!r} is not numeric")
        names.append(it)
    out = []
    for n in names:
        if n not in out:
            out.append(n)
    return out


def _bounds(name: str, base, pdict: dict) -> tuple[float, float]:
    b = float(np.max(np.abs(base))) if isinstance(base, (list, tuple)) else float(base)
    if name == "valve.critical_pressure_ratio":
        return 0.01 / b, 0.95 / b
    if name == "gas.gamma":
        return 1.0 / b, 1.67 / b
    if name == "arm.arm_inertia_kg_m2":
        a = pdict["arm"]
        return 1.01 * a["arm_mass_kg"] * a["arm_com_m"] ** 2 / b, 20.0
    return 0.05, 20.0


def _scaled(base, s: float):
    return [float(x) * s for x in base] if isinstance(base, (list, tuple)) else float(base) * s


def stated_ranges(path=None) -> dict[str, tuple[float, float]]:
    """The plausible ranges a parameter file states beside its values (``{value, range: [lo, hi]}``),
    by dotted name (default file: ``models/testbed/params/bench.yaml``)."""
    raw = load_yaml(path or DEFAULT_PARAMS, ParameterError)
    out: dict[str, tuple[float, float]] = {}

    def walk(node, prefix):
        if not isinstance(node, dict):
            return
        if "value" in node:
            if "range" in node:
                lo, hi = node["range"]
                out[prefix] = (float(lo), float(hi))
            return
        for k, v in node.items():
            walk(v, f"{prefix}.{k}" if prefix else str(k))
    walk(raw, "")
    return out


def _field_of(name: str):
    """The dataclass and field name of a dotted parameter (``sec.key`` or ``muscles.NAME.key``), or None."""
    parts = name.split(".")
    if len(parts) == 3 and parts[0] == "muscles":
        return MuscleEntry, parts[2]
    cls = typing.get_type_hints(TestbedParams).get(parts[0]) if len(parts) == 2 else None
    return (cls, parts[1]) if cls is not None and dataclasses.is_dataclass(cls) else None


def _with(base: TestbedParams, values: Mapping[str, Any]) -> TestbedParams:
    """``with_overrides``, the per-muscle entries (``muscles.NAME.key``) set in the plain tree directly."""
    tree = base.to_dict()
    rest = {}
    for k, v in values.items():
        parts = k.split(".")
        if len(parts) == 3 and parts[0] == "muscles":
            tree["muscles"][parts[1]][parts[2]] = v
        else:
            rest[k] = v
    return params_from_dict(tree, rest)


def _field_limits(name: str) -> tuple[float, float]:
    """The validation bounds of a dotted parameter (its dataclass field's ``lo``/``hi``), -inf/inf where none;
    an open lower bound is moved up by a relative 1e-9 (or 1e-12 at 0) so that it is allowed."""
    f = _field_of(name)
    if f is None:
        return -math.inf, math.inf
    for g in dataclasses.fields(f[0]):
        if g.name == f[1]:
            lo, hi = g.metadata.get("lo"), g.metadata.get("hi")
            lo = -math.inf if lo is None else float(lo)
            if g.metadata.get("lo_open") and math.isfinite(lo):
                lo = lo + (abs(lo) * 1e-9 if lo else 1e-12)
            return lo, math.inf if hi is None else float(hi)
    return -math.inf, math.inf


@dataclasses.dataclass(frozen=True)
class FitParameter:
    """One fitted parameter: ``value = base + unit (theta - 1)``, theta starting at 1.

    ``unit`` is the base value (so theta is the scale factor on it, as it always was) unless the base
    is 0; then it is the width of the parameter's bounds, and theta - 1 the fraction of it.  ``lo``/``hi``
    bound theta: the base file's stated range where it has one, else the field's validation bounds
    within the scale box of :func:`_bounds`.
    """
    name: str
    base: Any
    unit: float
    lo: float
    hi: float
    bounded_by: str            # "range" (the base file's), "field" (validation) or "scale" (the 0.05-20 box)
    value_bounds: tuple[float, float] | None

    @property
    def scaled(self) -> bool:
        return isinstance(self.base, (list, tuple)) or self.base != 0

    def value(self, theta: float):
        if isinstance(self.base, (list, tuple)):
            return _scaled(self.base, theta)
        b = float(self.base)
        v = b * theta if self.unit == b else b + self.unit * (theta - 1.0)
        if self.value_bounds is not None:   # theta's bound, mapped back, may be 1 ulp outside
            v = min(max(v, self.value_bounds[0]), self.value_bounds[1])
        return v

    def std(self, sd_theta: float):
        if isinstance(self.base, (list, tuple)):
            return _scaled([abs(float(x)) for x in self.base], sd_theta)
        return abs(self.unit) * sd_theta


def fit_parameter(name: str, base, pdict: dict, ranges: Mapping[str, tuple[float, float]] | None = None) -> FitParameter:
    """The parameterization and bounds of one fitted parameter (see :class:`FitParameter`)."""
    if isinstance(base, (list, tuple)):
        lo, hi = _bounds(name, base, pdict)
        return FitParameter(name, base, 1.0, lo, hi, "scale", None)
    b = float(base)
    rng = (ranges or {}).get(name)
    if rng is not None:
        vlo, vhi = rng
        how = "range"
    else:
        flo, fhi = _field_limits(name)
        if b > 0:   # the scale box of _bounds, within the field's bounds (the box's own numbers where inside)
            slo, shi = _bounds(name, b, pdict)
            tlo = slo if b * slo >= flo else flo / b
            thi = shi if b * shi <= fhi else fhi / b
            how = "scale" if (tlo, thi) == (slo, shi) else "field"
            return FitParameter(name, b, b, tlo, thi, how, (max(b * slo, flo), min(b * shi, fhi)))
        if b < 0:
            slo, shi = _bounds(name, b, pdict)
            vlo, vhi = max(b * shi, flo), min(b * slo, fhi)
            how = "field"
        else:
            vlo, vhi = flo, fhi
            how = "field"
    if not (math.isfinite(vlo) and math.isfinite(vhi) and vlo < vhi):
        raise FitError(f"--fit {name}: its base value is {b:g} and it has no finite bounds to search: give it a "
                       f"start value (--set {name}=...) or a range in the base file ({{value, range: [lo, hi]}})")
    if not vlo <= b <= vhi:
        raise FitError(f"--fit {name}: the base value {b:g} is outside the bounds searched [{vlo:g}, {vhi:g}]")
    unit = b if b != 0 else vhi - vlo
    t = sorted((1.0 + (vlo - b) / unit, 1.0 + (vhi - b) / unit))
    return FitParameter(name, b, unit, t[0], t[1], how, (vlo, vhi))


# ---- dynamic ----------------------------------------------------------------------
#: The most replays a dynamic fit may ask for (each is one whole replay of the recording).
MAX_NFEV = 10_000


def check_fit_options(max_nfev: int | None = None, start_s: float | None = None, duration_s: float | None = None,
                      nominal_length_m: float | None = None) -> None:
    """The fit's numbers, checked before any work (one line naming the option, the value and what is allowed)."""
    if max_nfev is not None and (isinstance(max_nfev, bool) or not isinstance(max_nfev, int)
                                 or not 1 <= max_nfev <= MAX_NFEV):
        raise FitError(f"--max-nfev = {max_nfev!r}: must be a whole number of replays in [1, {MAX_NFEV}]")
    for opt, v, lo in (("--start", start_s, 0.0), ("--duration", duration_s, None)):
        if v is not None and not (math.isfinite(v) and (v >= lo if lo is not None else v > 0)):
            raise FitError(f"{opt} = {v!r}: must be a finite time, s" + (" >= 0" if lo is not None else " > 0"))
    if nominal_length_m is not None and not (math.isfinite(nominal_length_m) and 0 < nominal_length_m <= 10):
        raise FitError(f"--nominal-length = {nominal_length_m!r}: must be the muscle's nominal length in (0, 10] m")


def expected_replays(groups, params, max_nfev: int) -> int:
    """The most replays a dynamic fit of ``groups`` runs: each residual evaluation, and one per
    fitted parameter for each finite-difference Jacobian (at most one per evaluation)."""
    n = len(expand_groups(groups, params.to_dict()))
    return 1 + max(1, max_nfev) * (n + 1)


def replay_residuals(sim_at, targets, pick, nfev: list, progress=None):
    """``residuals(theta)`` of a fit by replays: each target signal's (name, recording, finite mask, scale)
    against ``sim_at(theta)[name]`` at the samples ``pick``, divided by its scale; a replay that diverges or
    whose parameters are invalid, and a non-finite residual, count 10 scales (``nfev[0]`` counts replays)."""
    n_res = sum(int(ok[pick].sum()) for _, _, ok, _ in targets)

    def residuals(theta):
        nfev[0] += 1
        if progress is not None:
            progress.update(nfev[0], f"{nfev[0]} replays")
        try:
            out = sim_at(theta)
        except (SimulationDiverged, ParameterError):
            return np.full(n_res, 10.0)
        r = np.concatenate([((out[f][pick] - x[pick]) / sd)[ok[pick]] for f, x, ok, sd in targets])
        return np.where(np.isfinite(r), r, 10.0)
    return residuals


def fit_log(log, groups, params=None, mode: str | None = None, max_nfev: int = 60,
            start_s: float | None = None, duration_s: float | None = None, progress=None,
            ranges: Mapping[str, tuple[float, float]] | None = None, holdout: bool = False) -> DynamicFit:
    """Fit ``groups`` to a run log (a :class:`RunLog` or a path) by least squares over replays; see the
    module docstring and :class:`DynamicFit` (its JSON: ``docs/hardware-data.md``).

    ``ranges``: the plausible ranges by dotted name (:func:`stated_ranges`); by default those the
    parameter file ``params`` states (none when ``params`` is a :class:`TestbedParams`).
    ``holdout``: after the fit, replay the whole recording with the fitted parameters and score the
    samples outside the fitted slice (``DynamicFit.holdout``).
    ``progress``: a :class:`pamtwin.progress.Progress` whose total is the expected number of
    replays (updated after each), or None."""
    w0 = time.perf_counter()
    check_fit_options(max_nfev=max_nfev, start_s=start_s, duration_s=duration_s)
    if not isinstance(log, RunLog):
        log = read_log(log)
    from pamtwin.robot.replay import is_robot_log, log_robot
    if is_robot_log(log):
        raise FitError(f"fit: {pathlib.Path(str(log.path)).name} is a log of robot {log_robot(log)}; fit reads "
                       f"the testbed's recordings (one joint, two muscles); a robot's log is fitted by "
                       f"pamtwin.robot.fit.fit_robot_log (pamtwin fit LOG sends it there)")
    if ranges is None:
        ranges = {} if isinstance(params, TestbedParams) else stated_ranges(params)
    base = replay_params(log, params)  # + the recording's scenario overrides (its physical setup)
    bdict = base.to_dict()
    names = expand_groups(groups, bdict)
    if holdout and start_s is None and duration_s is None:
        raise FitError("--holdout: fit a slice (--start, --duration) so that the rest of the recording is held out")
    sig = _slice(log.signals, start_s, duration_s)
    has_u = all(finite_signal(sig, k, complete=True) is not None for k in ("u1_v", "u2_v"))
    mode = mode or ("open" if has_u else "pressure")
    if mode not in FIT_MODES:
        raise FitError(f"--mode {mode!r}: a fit replays open loop ('open') or on recorded pressures ('pressure')")
    mode_check(sig, mode, pathlib.Path(str(log.path)).name, modes=FIT_MODES, error=FitError)
    inp = prepare(sig, mode, base.sim.control_dt_s, name=pathlib.Path(str(log.path)).name,
                  smooth_initial=log.source == "hardware")
    fields = ["angle_rad"] + (["p1_pa", "p2_pa"] if mode == "open" else [])
    t_rec = inp.t_rec
    usable = np.ones(len(t_rec), bool)
    if sig.get("gap") is not None:
        usable &= ~(np.nan_to_num(sig["gap"]) > 0.5)
    targets = []
    for f in fields:
        x = finite_signal(sig, f)
        if x is None:
            continue
        ok = usable & np.isfinite(x)
        sd = float(np.std(x[ok]))
        if not sd > 0:
            continue
        targets.append((f, x, ok, sd))
    if not targets:
        raise FitError(f"{inp.name}: no varying angle or pressure to fit on")
    m_each = int(min(len(t_rec), MAX_SAMPLES_PER_SIGNAL))
    pick = np.unique(np.linspace(0, len(t_rec) - 1, m_each).round().astype(int))
    bases = [_get(bdict, n) for n in names]
    fps = [fit_parameter(n, b, bdict, ranges) for n, b in zip(names, bases)]
    lo, hi = [f.lo for f in fps], [f.hi for f in fps]
    nfev = [0]

    def params_at(theta):
        return _with(base, {f.name: f.value(th) for f, th in zip(fps, theta)})

    def sim_at(theta):
        return on_recording_times(simulate(inp, params_at(theta)), t_rec)

    residuals = replay_residuals(sim_at, targets, pick, nfev, progress)

    x0 = np.ones(len(names))
    r0 = residuals(x0)
    sol = least_squares(residuals, x0, bounds=(np.array(lo), np.array(hi)), diff_step=1e-3, x_scale=1.0,
                        max_nfev=max_nfev, xtol=1e-8, ftol=1e-10, gtol=1e-10)
    theta = sol.x
    J = sol.jac
    m, n = J.shape
    s2 = float(np.sum(sol.fun ** 2) / max(1, m - n))
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
        sd_theta = np.sqrt(np.clip(np.diag(cov), 0, None))
        corr = cov / np.outer(sd_theta, sd_theta) if np.all(sd_theta > 0) else None
    except np.linalg.LinAlgError:
        sd_theta = np.full(n, math.nan)
        corr = None
    before = sim_at(x0)
    after = sim_at(theta)
    sig_rec = {"t_s": t_rec, **{k: v for k, v in sig.items() if k != "t_s"}}
    cmp_b = compare_signals(sig_rec, before)
    cmp_a = compare_signals(sig_rec, after)
    pars = []
    pmeta = _units(names)
    for f, th, sd in zip(fps, theta, sd_theta):
        row = {"name": f.name, "base": f.base, "value": f.value(th)}
        if f.scaled:
            row.update(scale=float(th), scale_std=float(sd))
        row.update(std=f.std(float(sd)), unit=pmeta.get(f.name, ""), bounds_by=f.bounded_by)
        if f.value_bounds is not None:
            row["bounds"] = list(f.value_bounds)
            row["at_bound"] = bool(min(th - f.lo, f.hi - th) <= 1e-6 * max(1.0, f.hi - f.lo))
        pars.append(row)
    fitted = params_at(theta)
    held = None
    if holdout:
        held = holdout_scores(log, fitted, mode, sig_rec["t_s"][0], sig_rec["t_s"][-1])
    res = DynamicFit(str(log.path), mode, scenario_overrides(log), int(len(t_rec)), int(m), [f for f, *_ in targets],
                     pars, corr.tolist() if corr is not None else None, float(0.5 * np.sum(r0 ** 2)),
                     float(sol.cost), nfev[0], sol.message, bool(log.recovered), _short(cmp_b), _short(cmp_a),
                     time.perf_counter() - w0, params=fitted, recording=sig_rec, replay_after=after)
    res.holdout = held
    return res


def window_scores(recording: Mapping[str, np.ndarray], twin: Mapping[str, np.ndarray], keep: np.ndarray) -> dict:
    """Per-signal RMSE and NRMSE fit of ``twin`` against ``recording`` (both on the recording's times)
    over the samples ``keep``; gap-flagged samples left out."""
    keep = np.asarray(keep, bool).copy()
    if recording.get("gap") is not None:
        keep &= ~(np.nan_to_num(np.asarray(recording["gap"], float)) > 0.5)
    a = {k: np.asarray(v)[keep] for k, v in recording.items() if np.ndim(v) == 1 and len(v) == len(keep)}
    b = {k: np.asarray(v)[keep] for k, v in twin.items() if np.ndim(v) == 1 and len(v) == len(keep)}
    return _short(compare_signals(a, b))


def parse_window(text: str, flag: str = "--window") -> tuple[float, float]:
    """``"10:28"`` (seconds from the recording's start; either side may be empty) -> ``(start, end)``."""
    lo, sep, hi = str(text).partition(":")
    try:
        a = float(lo) if lo.strip() else 0.0
        b = float(hi) if hi.strip() else math.inf
    except ValueError:
        a = b = math.nan
    if not sep or not (math.isfinite(a) and a >= 0 and b > a) or math.isnan(b):
        raise FitError(f"{flag} {text!r}: must be START:END in seconds from the recording's start, "
                       f"0 <= START < END (either may be left out), e.g. 10:28")
    return a, b


def holdout_scores(log, params, mode: str, fit_t0: float, fit_t1: float) -> dict:
    """Replay the whole recording with ``params`` (from its first sample) and score the samples outside
    the fitted slice ``[fit_t0, fit_t1]`` (absolute times) and, for comparison, those inside it."""
    rep = replay(log, mode, params=params)
    sig = log.signals
    t = np.asarray(sig["t_s"], float)
    inside = (t >= fit_t0 - 1e-12) & (t <= fit_t1 + 1e-12)
    t_rel = t - t[0]
    out_t = t_rel[~inside]
    if out_t.size < 2:
        raise FitError("--holdout: the fitted slice covers the whole recording; nothing is held out")
    return {"fitted_window_s": [float(fit_t0 - t[0]), float(fit_t1 - t[0])],
            "held_out_window_s": [float(out_t[0]), float(out_t[-1])], "held_out_samples": int(out_t.size),
            "held_out": window_scores(sig, rep["signals"], ~inside),
            "in_sample": window_scores(sig, rep["signals"], inside),
            "replay_wall_s": float(rep["wall_s"]), "replay": rep["signals"]}


def _short(c: Comparison) -> dict:
    return {k: {"rmse": v.rmse, "fit_pct": v.fit_pct, "unit": v.unit} for k, v in c.signals.items()
            if k in ("angle", "velocity", "p1", "p2", "f1", "f2")}


def _slice(sig: dict, start_s, duration_s) -> dict:
    t = sig["t_s"]
    keep = np.ones(len(t), bool)
    t0 = t[0] + (start_s or 0.0)
    if start_s is not None:
        keep &= t >= t0 - 1e-12
    if duration_s is not None:
        keep &= t <= t0 + duration_s + 1e-12
    if keep.sum() < 2:
        raise FitError(f"the slice start {start_s} s, duration {duration_s} s holds fewer than 2 samples")
    return {k: np.asarray(v)[keep] for k, v in sig.items()}


def _units(names) -> dict[str, str]:
    """Units of dotted parameter names, from the parameter dataclasses' field metadata."""
    out = {}
    for n in names:
        f = _field_of(n)
        if f is not None:
            for g in dataclasses.fields(f[0]):
                if g.name == f[1]:
                    out[n] = g.metadata.get("unit") or ""
    return out


# ---- static force map ---------------------------------------------------------------
def read_forcemap(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(length_m, pressure_pa_gauge, force_n) from a long or wide force-map CSV."""
    tab = read_table(path)
    if all(c in tab.names for c in ("length_m", "pressure_Pa", "force_N")):
        cols = [tab.numbers(tab.column(c)[0], c) for c in ("length_m", "pressure_Pa", "force_N")]
        return cols[0], cols[1], cols[2]
    wide = [(c, re.match(r"F_N_at_L_([0-9.]+)_m$", c)) for c in tab.names]
    wide = [(c, float(m.group(1))) for c, m in wide if m]
    if "pressure_Pa" in tab.names and wide:
        p = tab.numbers(tab.column("pressure_Pa")[0], "pressure_Pa")
        L, P, F = [], [], []
        for c, length in wide:
            f = tab.numbers(tab.column(c)[0], c)
            L.append(np.full(len(p), length))
            P.append(p)
            F.append(f)
        return np.concatenate(L), np.concatenate(P), np.concatenate(F)
    raise FitError(f"{pathlib.Path(path).name}: not a force map: needs columns length_m, pressure_Pa, force_N "
                   f"(or pressure_Pa and F_N_at_L_<length>_m); has {', '.join(tab.names)}")


def fit_forcemap(path, groups="force", params=None, nominal_length_m: float | None = None) -> StaticFit:
    """Fit the force law to a static force map (see the module docstring and :class:`StaticFit`)."""
    w0 = time.perf_counter()
    check_fit_options(nominal_length_m=nominal_length_m)
    base = params if isinstance(params, TestbedParams) else load_params(params)
    names = expand_groups(groups, base.to_dict(), static=True)
    if len(names) != 1:
        raise FitError("--fit: a force map fits either force (a scale) or force_poly, not both")
    L, pg, F = read_forcemap(path)
    if nominal_length_m is None:
        m = re.search(r"DMSP-\d+-(\d+)", pathlib.Path(path).name)
        if not m:
            raise FitError(f"{pathlib.Path(path).name}: cannot tell the muscle's nominal length from the file name: "
                           f"give --nominal-length (m)")
        nominal_length_m = int(m.group(1)) / 1000.0
    rest = base.muscle.rest_length_m
    s = rest * L / nominal_length_m
    nz = F > 0
    if nz.sum() < 2:
        raise FitError(f"{pathlib.Path(path).name}: fewer than 2 non-zero force entries")
    c0 = np.array(base.muscle.force_coeffs, float)
    fmax = float(F.max())

    def model(c):
        return np.maximum(pg * force_gain_m2(s, c), 0.0)

    sc, ss = 0.5 * (s[nz].min() + s[nz].max()), 0.5 * (s[nz].max() - s[nz].min())
    # raw coefficients of the centred basis x^k, x = (s - sc)/ss
    T = np.zeros((6, 6))
    for k in range(6):
        pk = np.polynomial.Polynomial([-sc / ss, 1.0 / ss]) ** k
        T[:len(pk.coef), k] = pk.coef
    if names[0] == "force_poly":
        # eq. (6) separates: F/p at each length is g(s), so the map fixes g at its distinct
        # lengths only; the degree is capped there (6 coefficients through 5 lengths are singular)
        deg = int(min(5, len(np.unique(s[nz])) - 1))
        A = pg[nz, None] * ((s[nz, None] - sc) / ss) ** np.arange(deg + 1)
        sol = least_squares(lambda x: A @ x - F[nz], np.zeros(deg + 1), method="lm")
        J = sol.jac
        s2 = float(np.sum(sol.fun ** 2) / max(1, J.shape[0] - J.shape[1]))
        cov_x = s2 * np.linalg.pinv(J.T @ J)
        Td = T[:, :deg + 1]
        c_fit = Td @ sol.x
        cov = Td @ cov_x @ Td.T
        std = np.sqrt(np.clip(np.diag(cov), 0, None))
        par = {"name": "muscle.force_coeffs", "base": c0.tolist(), "value": c_fit.tolist(), "std": std.tolist(),
               "degree": deg, "std_centred_basis": np.sqrt(np.clip(np.diag(cov_x), 0, None)).tolist(),
               "centre_m": sc, "half_range_m": ss, "unit": "N/Pa, s in m",
               "cond_raw": float(np.linalg.cond(pg[nz, None] / 1e5 * s[nz, None] ** np.arange(deg + 1))),
               "cond_centred": float(np.linalg.cond(A / 1e5))}
    else:
        g0 = pg[nz] * force_gain_m2(s[nz], c0)
        sol = least_squares(lambda th: th[0] * g0 - F[nz], [1.0], method="lm")
        J = sol.jac
        s2 = float(np.sum(sol.fun ** 2) / max(1, J.shape[0] - 1))
        sd = float(math.sqrt(s2 / float(J[:, 0] @ J[:, 0])))
        th = float(sol.x[0])
        c_fit = c0 * th
        par = {"name": "muscle.force_coeffs", "base": c0.tolist(), "value": c_fit.tolist(), "scale": th,
               "scale_std": sd, "std": (np.abs(c0) * sd).tolist(), "unit": "N/Pa, s in m"}
    f_before, f_after = model(c0), model(c_fit)
    rep = {}
    for tag, fm in (("before", f_before), ("after", f_after)):
        e = fm[nz] - F[nz]
        rep[tag] = {"rms_n": float(np.sqrt(np.mean(e ** 2))), "max_error_n": float(np.max(np.abs(e))),
                    "fit_pct": fit_percent(F[nz], fm[nz]),
                    "censored_violations": int(np.sum((~nz) & (fm > 0.05 * fmax)))}
    fitted = with_overrides(base, {"muscle.force_coeffs": list(map(float, c_fit))})
    return StaticFit(str(path), nominal_length_m, rest, int(len(F)), int(nz.sum()), [par], rep["before"],
                     rep["after"], time.perf_counter() - w0, params=fitted, data=ForceMap(L, pg, F, s))


def plot_forcemap(res: StaticFit, path) -> pathlib.Path:
    """Force against pressure at each length: the map's points and the law before and after the fit."""
    from pamtwin.analysis.plots import pyplot  # matplotlib only where a plot is drawn
    plt = pyplot()
    L, pg, F, s = res.data
    c0 = np.array(res.parameters[0]["base"])
    c1 = np.array(res.parameters[0]["value"])
    fig, ax = plt.subplots(figsize=(7, 4.4), constrained_layout=True)
    for i, length in enumerate(sorted(set(L.tolist()), reverse=True)):
        k = L == length
        order = np.argsort(pg[k])
        pp, ff, sv = pg[k][order], F[k][order], s[k][0]
        col = f"C{i}"
        ax.plot(pp / 1e3, ff, "o", ms=3.5, color=col, label=f"L = {length:.3f} m (s = {sv:.3f} m)")
        ax.plot(pp / 1e3, np.maximum(pp * force_gain_m2(sv, c1), 0), "-", lw=1.2, color=col)
        ax.plot(pp / 1e3, np.maximum(pp * force_gain_m2(sv, c0), 0), ":", lw=1.0, color=col)
    ax.set_xlabel("pressure (kPa, gauge)")
    ax.set_ylabel("force (N)")
    a = res.after
    ax.set_title(f"{pathlib.Path(res.input).name}: fitted (solid) rms {a['rms_n']:.1f} N, fit {a['fit_pct']:.1f} %; "
                 f"base (dotted)", fontsize=9)
    ax.legend(fontsize=7, frameon=False)
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=80)
    plt.close(fig)
    return path


# ---- parameter file -------------------------------------------------------------------
def write_params(res: DynamicFit | StaticFit, out, base_path=None,
                 overrides: Mapping[str, Any] | None = None) -> pathlib.Path:
    """The base parameter file's YAML (with ``overrides``) and the fitted leaves replaced by
    ``{value, unit, source: "fit to ..."}``; checked by loading it back."""
    raw = load_yaml(base_path or DEFAULT_PARAMS, ParameterError)
    for k, v in (overrides or {}).items():
        set_dotted(raw, k, v, ParameterError, TestbedParams)
    note = f", base overrides {', '.join(f'{k}={v}' for k, v in overrides.items())}" if overrides else ""
    src_name = pathlib.Path(res.input).name
    for par in res.parameters:
        path = par["name"].split(".")
        sec = raw
        for part in path[:-1]:
            sec = sec.setdefault(part, {})
        key = path[-1]
        leaf = sec.get(key)
        unit = leaf.get("unit") if isinstance(leaf, dict) else par.get("unit") or None
        if "scale" in par:
            how = f"scale {par['scale']:.5g} +/- {par['scale_std']:.2g} (1 sigma) on the base value"
        elif not isinstance(par["value"], (list, tuple)):
            how = f"{par['value']:.6g} +/- {par['std']:.2g} (1 sigma), from a base of 0"
        else:
            how = "all coefficients refitted (centred basis); 1 sigma " + ", ".join(f"{x:.3g}" for x in par["std"])
        what = f"{res.kind} fit" + (f", {res.mode} replay" if res.mode else "")
        val = par["value"]
        new = {"value": [float(x) for x in val] if isinstance(val, (list, tuple)) else float(val)}
        if unit:
            new["unit"] = unit
        if isinstance(leaf, dict) and "range" in leaf:
            new["range"] = leaf["range"]   # still refused outside it
        new["source"] = f"fit to {src_name} ({what}{note}): {how}"
        sec[key] = new
    out = pathlib.Path(out)
    head = (f"# pamtwin parameters fitted by `pamtwin fit` to {src_name}\n"
            f"# base: {pathlib.Path(base_path or DEFAULT_PARAMS).name}; fitted: "
            + ", ".join(p["name"] for p in res.parameters) + "\n")
    with atomic_output(out) as tmp:   # an existing file is replaced only by one the twin loads
        tmp.write_text(head + yaml.safe_dump(raw, sort_keys=False, width=110))
        try:
            load_params(tmp)  # the twin loads it as it is
        except ParameterError as exc:
            raise FitError(f"the fitted parameters are not a valid parameter file ({str(exc).replace(str(tmp), str(out))}); "
                           f"{out} was not written") from None
    return out


def format_fit(res: DynamicFit | StaticFit) -> str:
    lines = [f"{res.kind} fit to {res.input}" + (f" ({res.mode} replay, {res.samples} samples, "
                                                 f"{res.nfev} replays, {res.wall_s:.1f} s)"
                                                 if isinstance(res, DynamicFit) else
                                                 f" ({res.nonzero_points} non-zero of {res.points} points, "
                                                 f"L0 = {res.nominal_length_m} m)")]
    for p in res.parameters:
        edge = " (at its bound)" if p.get("at_bound") else ""
        if "scale" in p:
            v = p["value"]
            vs = (f"[{', '.join(f'{x:.5g}' for x in v)}]" if isinstance(v, list)
                  else f"{v:.6g} +/- {p['std']:.2g}")
            lines.append(f"  {p['name']}: scale {p['scale']:.5f} +/- {p['scale_std']:.2g} -> {vs} {p['unit']}{edge}")
        elif not isinstance(p["value"], list):
            lines.append(f"  {p['name']}: {p['value']:.6g} +/- {p['std']:.2g} {p['unit']} (from 0){edge}")
        else:
            lines.append(f"  {p['name']}: [{', '.join(f'{x:.6g}' for x in p['value'])}] {p['unit']}")
    if isinstance(res, DynamicFit):
        lines.append(f"  {'signal':8s} {'fit % before':>13s} {'after':>8s} {'RMSE before':>12s} {'after':>10s}")
        for k in res.after:
            b, a = res.before.get(k, {}), res.after[k]
            lines.append(f"  {k:8s} {b.get('fit_pct', math.nan):13.2f} {a['fit_pct']:8.2f} "
                         f"{b.get('rmse', math.nan):12.4g} {a['rmse']:10.4g} {a['unit']}")
        if res.holdout is not None:
            h = res.holdout
            w0, w1 = h["held_out_window_s"]
            f0, f1 = h["fitted_window_s"]
            lines.append(f"  whole recording replayed with the fitted parameters ({h['replay_wall_s']:.1f} s): "
                         f"fit % in sample ({f0:.3f}-{f1:.3f} s) / held out ({w0:.3f}-{w1:.3f} s)")
            for k, a in h["held_out"].items():
                i = h["in_sample"].get(k, {})
                lines.append(f"  {k:8s} {i.get('fit_pct', math.nan):13.2f} {a['fit_pct']:8.2f}")
    else:
        b, a = res.before, res.after
        lines.append(f"  rms {b['rms_n']:.1f} -> {a['rms_n']:.1f} N, max {b['max_error_n']:.1f} -> "
                     f"{a['max_error_n']:.1f} N, fit {b['fit_pct']:.2f} -> {a['fit_pct']:.2f} %, censored "
                     f"violations {b['censored_violations']} -> {a['censored_violations']}")
    return "\n".join(lines)
