"""The sweep file (YAML): reading and validating it into a ``SweepSpec``.

A sweep file names a base scenario, fixed overrides (``sets``), and a
``grid`` (cartesian product per mapping; a list of mappings is a union of
such *studies*) and/or a ``random`` block (seeded samples).  Its fixed
sections are frozen dataclasses checked by ``pamtwin.config.build`` (unit,
bounds, choices and doc on each field); the rules ``build`` cannot express
(a grid's free keys, a value that is a list or a linspace, cross-field
checks) are one small function each below, raising ``SweepError`` with one
line.  See ``docs/campaigns.md``.

Light to import: no MuJoCo, no Dask.
"""
from __future__ import annotations

import copy
import dataclasses
import pathlib
import re
from typing import Any

from pamtwin.config import build, field, load_yaml, nearest, parse_scalar
from pamtwin.errors import PamtwinError
from pamtwin.run.scenario import Scenario, bundled
from pamtwin.resources import data_path

CAMPAIGNS_DIR = data_path("campaigns")

#: Metric keys of ``pamtwin.analysis.metrics.compute`` that the results table has a column for.
METRIC_KEYS = ("max_error_deg", "rms_error_deg", "rise_time_s", "settling_time_s", "steady_state_error_deg",
               "positive_overshoot_pct", "negative_overshoot_pct", "max_error_switching_deg",
               "max_error_tracking_deg")


class SweepError(PamtwinError, ValueError):
    """A sweep file or option is invalid."""


# ------------------------------------------------------------------------------------ validated sections

@dataclasses.dataclass(frozen=True)
class Mismatch:
    """``mismatch.*_pct`` keys: the controller's nominal model is the twin's value times (1 + x/100)."""
    valve_pct: float = field("%", lo=-100, lo_open=True, hi=1e4, default=0.0,
                             doc="valve flow: nominal eq. (5) phi and psi coefficients (and sonic conductance)")
    force_pct: float = field("%", lo=-100, lo_open=True, hi=1e4, default=0.0,
                             doc="muscle force: nominal eq. (6) force coefficients")
    volume_pct: float = field("%", lo=-100, lo_open=True, hi=1e4, default=0.0,
                              doc="muscle volume: nominal eq. (4) volume coefficients")
    inertia_pct: float = field("%", lo=-100, lo_open=True, hi=1e4, default=0.0,
                               doc="mechanics: nominal arm mass and inertia, pulley mass and design payload "
                                   "(nominal inertia and gravity moment both scale)")


@dataclasses.dataclass(frozen=True)
class Metrics:
    """``metrics:``: settings of ``pamtwin.analysis.metrics.MetricSettings``; unset ones keep its defaults."""
    step_threshold_deg: float | None = field("deg", lo=0, default=None)
    settle_band: float | None = field("-", lo=0, lo_open=True, hi=1, default=None, doc="a fraction in (0, 1)")
    steady_window_s: float | None = field("s", lo=0, default=None)
    switch_window_s: float | None = field("s", lo=0, default=None)
    t_start_s: float | None = field("s", lo=0, default=None, doc="metrics from this time on")

    def given(self) -> dict[str, float]:
        """The settings the file gives, as ``MetricSettings`` keyword arguments."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}


@dataclasses.dataclass(frozen=True)
class ReportSettings:
    """``report:``: the robustness report (``pamtwin.campaigns.report``)."""
    type: str = field(choices=("robustness",), default="robustness")
    threshold_deg: float = field("deg", lo=0, lo_open=True, default=3.0,
                                 doc="a controller breaks where the metric exceeds this")
    ratio: float = field("-", lo=1, lo_open=True, default=2.0, doc="also report where the error passes ratio x nominal")
    metric: str = field(choices=METRIC_KEYS, default="max_error_deg")


@dataclasses.dataclass(frozen=True)
class Distribution:
    """One key of a random block: exactly one of ``uniform: [lo, hi]`` or ``choice: [v1, v2, ...]``."""
    uniform: tuple[float, float] | None = field(default=None, doc="lo, hi")
    choice: Any = field(default=None, doc="a non-empty list of values")


@dataclasses.dataclass(frozen=True)
class RandomBlock:
    """``random:``: ``samples`` points drawn with ``random.Random(seed)``."""
    samples: int = field("-", lo=1, doc="times --density")
    keys: dict[str, Distribution] = field(doc="key -> {uniform: [lo, hi]} or {choice: [...]}")
    seed: int = field("-", lo=0, default=0)


@dataclasses.dataclass(frozen=True)
class Linspace:
    """``{linspace: [first, last, count]}``: count evenly spaced values (count refined by --density)."""
    first: float = field()
    last: float = field()
    count: int = field("-", lo=1)


@dataclasses.dataclass(frozen=True)
class SweepFile:
    """The sweep file's keys; ``grid`` is checked by ``grid_studies`` (its keys are free)."""
    base: str = field(doc="a bundled scenario name (of any robot), or a scenario file relative to the sweep file")
    name: str | None = field(default=None, doc="names the report; default: the file name")
    description: str = field(default="")
    duration_s: float | None = field("s", lo=0, lo_open=True, hi=36000, default=None,
                                     doc="overrides the scenario's duration")
    sets: Any = field(default=None, doc="fixed overrides: a mapping, or a list of 'key=value' (see sets_mapping)")
    grid: Any = field(default=None, doc="a mapping of keys to values, or a list of such studies")
    random: RandomBlock | None = field(default=None)
    metrics: Metrics = field(default=Metrics())
    report: ReportSettings | None = field(default=None)


# ---------------------------------------------------------------------------------------------- the spec

@dataclasses.dataclass(frozen=True)
class Study:
    """One grid block: the cartesian product of its axes (key -> values, in file order)."""
    name: str
    axes: dict[str, tuple]


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A validated sweep (``load_sweep``); ``raw`` is the file's mapping as read."""
    name: str
    base: str                              # a bundled scenario name, or an absolute file path
    path: pathlib.Path | None
    robot: str | None = None               # the base's robot where it is not the testbed (delta, arm2, ...)
    duration_s: float | None = None
    description: str = ""
    sets: dict[str, Any] = dataclasses.field(default_factory=dict)
    grid: tuple[Study, ...] = ()
    random: RandomBlock | None = None      # samples already times --density
    metrics: Metrics = Metrics()
    report: ReportSettings | None = None
    raw: dict = dataclasses.field(default_factory=dict, compare=False, repr=False)

    def swept_keys(self) -> list[str]:
        """Every swept key, grid studies first, in file order."""
        keys: list[str] = []
        for study in self.grid:
            keys += [k for k in study.axes if k not in keys]
        for k in (self.random.keys if self.random else {}):
            if k not in keys:
                keys.append(k)
        return keys


def bundled_campaigns() -> dict[str, pathlib.Path]:
    """Bundled campaign names -> files (``pamtwin/campaigns/*.yaml``)."""
    return {p.stem: p for p in sorted(CAMPAIGNS_DIR.glob("*.yaml"))}


def load_sweep(name_or_path: str | pathlib.Path | dict, density: int = 1) -> SweepSpec:
    """Read and validate a sweep file (or bundled campaign name, or a mapping); errors are one line."""
    check_count("--density", density, 1)
    if isinstance(name_or_path, dict):
        raw, path = copy.deepcopy(name_or_path), None
    else:
        path = sweep_path(str(name_or_path))
        raw = load_yaml(path, SweepError)
    try:
        return _spec(raw, path, density)
    except SweepError as exc:
        raise SweepError(f"{path}: {exc}" if path else str(exc)) from None


def _spec(raw: Any, path: pathlib.Path | None, density: int) -> SweepSpec:
    given = dict(raw) if isinstance(raw, dict) else raw
    if isinstance(given, dict):
        if isinstance(given.get("random"), dict):
            given["random"] = numbers_in(given["random"])
        if given.get("report") == {}:
            given["report"] = None          # an empty report block asks for no report
    f = build(SweepFile, given, "", SweepError)
    needs_points(f)
    settle_band_below_one(f.metrics)
    sets = sets_mapping(f.sets)
    grid = grid_studies(f.grid, density) if f.grid is not None else ()
    rnd = random_block(f.random, density) if f.random is not None else None
    base = base_scenario(f.base, path)
    robot = base_robot(base)
    spec = SweepSpec(name=f.name if f.name is not None else (path.stem if path else "sweep"),
                     base=base, path=path, robot=robot, duration_s=f.duration_s,
                     description=f.description, sets=sets, grid=grid, random=rnd, metrics=f.metrics,
                     report=f.report, raw=raw)
    check_plan_size(spec)
    if robot is not None:
        testbed_sections_refused(spec)
    # every key must be a known one; values are checked when the points are resolved
    for key in [*spec.sets, *spec.swept_keys()]:
        if robot is not None:
            robot_key(key, spec)
        else:
            check_key(key)
    return spec


# ------------------------------------------------------------------------------- rules build cannot express

#: The most points a sweep may plan: each is resolved (validated, hashed) before the first run starts.
MAX_POINTS = 100_000


def check_plan_size(spec: SweepSpec) -> None:
    """The number of points (grid blocks crossed with the random samples) is at most :data:`MAX_POINTS`."""
    grid = 0
    for st in spec.grid:
        n = 1
        for values in st.axes.values():
            n *= len(values)
        grid += n
    total = (grid or 1) * (spec.random.samples if spec.random is not None else 1)
    if total > MAX_POINTS:
        where = f"{spec.path}: " if spec.path else ""
        raise SweepError(f"{where}{total} points (grid {grid or '-'} x random "
                         f"{spec.random.samples if spec.random is not None else '-'}); a sweep has at most "
                         f"{MAX_POINTS} points (fewer values, or split it into several sweeps)")


def check_count(option: str, v: Any, lo: int) -> None:
    """A command-line count (``--density``, ``--workers``, ``--max-runs``) is an integer >= lo."""
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise SweepError(f"{option} = {v!r}: must be an integer >= {lo}")


def sweep_path(text: str) -> pathlib.Path:
    """A sweep file, or the file of a bundled campaign of that name."""
    path = pathlib.Path(text)
    if path.exists():
        return path
    table = bundled_campaigns()
    if text in table:
        return table[text]
    raise SweepError(f"sweep {text!r}: not a file or a bundled campaign{nearest(text, table)}")


def robot_bundled() -> dict[str, pathlib.Path]:
    """Every bundled scenario of the robots but the testbed (the Delta's, the joint-space robots'): name -> file."""
    from pamtwin.robot import robots
    out: dict[str, pathlib.Path] = {}
    for name, spec in robots().items():
        if name != "testbed":
            out.update(spec.bundled())
    return out


def base_scenario(base: str, path: pathlib.Path | None) -> str:
    """``base`` is a bundled scenario name (of any robot), or a scenario file (relative to the sweep file): its
    absolute path."""
    table = {**bundled(), **robot_bundled()}
    if base in table:
        return base
    cand = (path.parent / base) if path else pathlib.Path(base)
    if not base or not cand.is_file():
        raise SweepError(f"base = {base!r}: not a bundled scenario or a file{nearest(base, table)}")
    return str(cand.resolve())


def base_robot(base: str) -> str | None:
    """The robot of the base scenario (``base_scenario``'s answer) where it is not the testbed, else None."""
    from pamtwin.robot.scenario import scenario_robot
    spec = scenario_robot(base)
    return spec.name if spec is not None and spec.name != "testbed" else None


#: Sweep keys that only the testbed's scenarios have: key prefix -> what it means.
TESTBED_KEYS = {"mismatch.": "the mismatch of the testbed controller's nominal model",
                "noise.": "the testbed controller's sensor noise (controller.noise.*)",
                "controller.nominal.": "the testbed controller's nominal-model overrides"}


def robot_key(key: str, spec: SweepSpec) -> None:
    """A key of a robot base is one of its scenario's ``--set`` keys (checked when the points are resolved);
    the testbed's own keys are refused."""
    for prefix, what in TESTBED_KEYS.items():
        if key.startswith(prefix):
            raise SweepError(f"{key}: a testbed key ({what}); base {pathlib.Path(spec.base).name!r} is a scenario "
                             f"of robot {spec.robot}, whose keys are its --set keys (scenario fields, params.*)")


def testbed_sections_refused(spec: SweepSpec) -> None:
    """``report`` (the robustness report) and ``metrics`` (the testbed's step metrics) need a testbed base."""
    where = f"base {pathlib.Path(spec.base).name!r} is a scenario of robot {spec.robot}"
    if spec.report is not None:
        raise SweepError(f"report: the robustness report judges the testbed's max error; {where} (remove the "
                         f"report block; the table and plots hold the {spec.robot}'s metrics)")
    if spec.metrics.given():
        raise SweepError(f"metrics: settings of the testbed's step metrics; {where}, whose metrics are its "
                         f"run summary's (remove the metrics block)")


def settle_band_below_one(m: Metrics) -> None:
    """``metrics.settle_band`` is a fraction in (0, 1); ``build`` bounds it to (0, 1]."""
    if m.settle_band == 1:
        raise SweepError(f"metrics.settle_band = {m.settle_band:g}: must be a fraction in (0, 1)")


def needs_points(f: SweepFile) -> None:
    """A sweep has a grid, a random block, or both."""
    if f.grid is None and f.random is None:
        raise SweepError("grid or random: a sweep needs a grid (lists of values per key) or a random block")


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def numbers_in(v: Any) -> Any:
    """YAML 1.1 reads ``1e-4`` as a string: a number is meant (in lists and mappings too)."""
    if isinstance(v, str) and _NUMBER.match(v.strip()):
        return float(v)
    if isinstance(v, list):
        return [numbers_in(x) for x in v]
    if isinstance(v, dict):
        return {k: numbers_in(x) for k, x in v.items()}
    return v


def sets_mapping(v: Any) -> dict[str, Any]:
    """``sets``: a mapping, or a list of ``'key=value'`` strings (values parsed as ``--set`` values are).

    Not a ``dict[str, Any]`` field of ``SweepFile``: ``build`` would read a value such as a
    constant reference ``{type: constant, value: 5}`` as a ``{value: x, unit: u}`` leaf.
    """
    if v is None:
        return {}
    if isinstance(v, dict):
        return {str(k): numbers_in(x) for k, x in v.items()}
    if not isinstance(v, list):
        raise SweepError(f"sets = {v!r}: must be a mapping of keys to values or a list of 'key=value'")
    out = {}
    for item in v:
        if not isinstance(item, str) or "=" not in item:
            raise SweepError(f"sets: {item!r}: must be 'key=value' (or give sets as a mapping)")
        k, x = item.split("=", 1)
        out[k.strip()] = parse_scalar(x)
    return out


def grid_studies(g: Any, density: int) -> tuple[Study, ...]:
    """``grid``: one mapping (study ``grid``) or a non-empty list of mappings with distinct ``study`` names."""
    if isinstance(g, list) and not g:
        raise SweepError("grid = []: needs at least one mapping of keys to lists of values")
    blocks = g if isinstance(g, list) else [g]
    out = []
    for i, b in enumerate(blocks):
        where = "grid" + (f"[{i}]" if isinstance(g, list) else "")
        out.append(study_of(b, where, f"grid{i + 1}" if isinstance(g, list) else "grid", density))
    names = [s.name for s in out]
    dup = sorted({s for s in names if names.count(s) > 1})
    if dup:
        raise SweepError(f"grid: study name {dup[0]!r} is used twice")
    return tuple(out)


def study_of(b: Any, where: str, default_name: str, density: int) -> Study:
    """One grid block: a mapping of keys to values, with an optional ``study`` name."""
    if not isinstance(b, dict) or not b:
        raise SweepError(f"{where} = {b!r}: must be a mapping of keys to lists of values")
    name = b.get("study", default_name)
    if not isinstance(name, str):
        raise SweepError(f"{where}.study = {name!r}: must be a string")
    axes = {str(k): axis_values(v, f"{where}.{k}", density) for k, v in b.items() if k != "study"}
    if not axes:
        raise SweepError(f"{where}: names no key to sweep")
    return Study(name, axes)


def axis_values(v: Any, where: str, density: int) -> tuple:
    """A list of values, ``{linspace: [first, last, count]}``, or one value (a fixed setting of the study)."""
    if isinstance(v, list):
        if not v:
            raise SweepError(f"{where} = []: needs at least one value")
        return tuple(numbers_in(v))
    if isinstance(v, dict) and set(v) == {"linspace"}:
        return linspace(v["linspace"], f"{where}.linspace", density)
    if isinstance(v, dict):
        raise SweepError(f"{where} = {v!r}: must be a list of values or {{linspace: [first, last, count]}}")
    return (numbers_in(v),)


def linspace(ls: Any, where: str, density: int) -> tuple[float, ...]:
    """``[first, last, count]``; --density K makes (count - 1) K + 1 values with the same ends."""
    if not isinstance(ls, list) or len(ls) != 3:
        raise SweepError(f"{where} = {ls!r}: must be [first, last, count] with count an integer >= 1")
    s = build(Linspace, dict(zip(("first", "last", "count"), numbers_in(ls))), where, SweepError)
    n = (s.count - 1) * density + 1
    if n > MAX_POINTS:   # before the values are made: a count of 1e9 would fill the memory
        raise SweepError(f"{where} = {ls!r}: {n} values (count {s.count} x --density {density}); a sweep has at "
                         f"most {MAX_POINTS} points")
    return (s.first,) if n == 1 else tuple(s.first + (s.last - s.first) * i / (n - 1) for i in range(n))


def random_block(r: RandomBlock, density: int) -> RandomBlock:
    """A random block names at least one key, each with one valid distribution; samples times --density."""
    if not r.keys:
        raise SweepError("random.keys = {}: must map each key to {uniform: [lo, hi]} or {choice: [...]}")
    for k, d in r.keys.items():
        distribution(d, f"random.keys.{k}")
    return dataclasses.replace(r, samples=r.samples * density)


def distribution(d: Distribution, where: str) -> None:
    """Exactly one of uniform (lo <= hi) and choice (a non-empty list)."""
    if (d.uniform is None) == (d.choice is None):
        raise SweepError(f"{where}: must be {{uniform: [lo, hi]}} or {{choice: [v1, v2, ...]}}")
    if d.uniform is not None and d.uniform[0] > d.uniform[1]:
        lo, hi = d.uniform
        raise SweepError(f"{where}.uniform = [{lo:g}, {hi:g}]: must be [lo, hi], two numbers with lo <= hi")
    if d.choice is not None and (not isinstance(d.choice, list) or not d.choice):
        raise SweepError(f"{where}.choice = {d.choice!r}: must be a non-empty list of values")


def check_key(key: str) -> None:
    """A sweep key is a scenario field (``--set`` key), ``mismatch.*_pct`` or ``noise.*``."""
    if key.startswith("mismatch."):
        names = ["mismatch." + f.name for f in dataclasses.fields(Mismatch)]
        if key not in names:
            raise SweepError(f"{key}: unknown key{nearest(key, names)}")
        return
    if key.startswith("noise."):
        # the controller's noise settings: closed_loop imports MuJoCo, so only when a noise key is used
        from pamtwin.run.closed_loop import Noise
        names = ["noise." + f.name for f in dataclasses.fields(Noise)]
        if key not in names:
            raise SweepError(f"{key}: unknown key{nearest(key, names)}")
        return
    top = key.split(".")[0]
    allowed = {f.name for f in dataclasses.fields(Scenario)} - {"raw", "base_dir"}
    if top not in allowed:
        raise SweepError(f"{key}: unknown key '{top}'{nearest(top, sorted(allowed) + ['mismatch', 'noise'])}")
