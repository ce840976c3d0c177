"""Parameter sweeps and Monte-Carlo campaigns of scenarios, run on Dask (``pamtwin sweep``).

A sweep file (YAML) names a base scenario, fixed overrides, and a ``grid``
(cartesian product per mapping; a list of mappings is a union of such
"studies") and/or a ``random`` block (seeded samples).  Every point is
resolved here into a validated scenario; its run id is a hash of that
resolved scenario and of the twin's resolved parameters, so a restart into
the same directory runs only the points whose id has no row yet.  Runs go to
``dask.distributed`` (a loopback-only local cluster of processes, one thread
each, or ``--scheduler ADDRESS``); each finished run is appended to
``DIR/results.csv`` at once.  See ``docs/campaigns.md``.
"""
from __future__ import annotations

import copy
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import logging
import math
import os
import pathlib
import random as _random
import re
import time
from typing import Any, Iterable, Sequence

from pamtwin.config import load_yaml, nearest, parse_scalar
from pamtwin.errors import PamtwinError, ParameterError, ScenarioError
from pamtwin.resources import data_path

CAMPAIGNS_DIR = data_path("campaigns")
STATUSES = ("complete", "diverged", "failed")
TABLE = "results.csv"

#: Friendly keys: ``mismatch.*_pct`` scale the controller's nominal parameter by (1 + x/100)
#: relative to the twin's; ``noise.*`` are ``controller.noise.*``.
MISMATCH = {
    "mismatch.valve_pct": "valve flow: nominal eq. (5) phi and psi coefficients (and sonic conductance)",
    "mismatch.force_pct": "muscle force: nominal eq. (6) force coefficients",
    "mismatch.volume_pct": "muscle volume: nominal eq. (4) volume coefficients",
    "mismatch.inertia_pct": "mechanics: nominal arm mass and inertia, pulley mass and design payload "
                            "(nominal inertia and gravity moment both scale)",
}
NOISE = ("angle_std_deg", "pressure_std_bar", "encoder_counts_per_rev", "seed")
_TOP = ("name", "description", "base", "duration_s", "sets", "grid", "random", "metrics", "report")


class SweepError(PamtwinError, ValueError):
    """A sweep file or option is invalid."""


# ----------------------------------------------------------------------------------------------- spec

@dataclasses.dataclass
class SweepSpec:
    name: str
    base: str
    path: pathlib.Path | None
    duration_s: float | None = None
    description: str = ""
    sets: dict = dataclasses.field(default_factory=dict)
    grid: list = dataclasses.field(default_factory=list)          # [(study, {key: [values]})]
    random: dict | None = None                                    # {seed, samples, keys: {key: (kind, arg)}}
    metrics: dict = dataclasses.field(default_factory=dict)
    report: dict = dataclasses.field(default_factory=dict)
    raw: dict = dataclasses.field(default_factory=dict)


def bundled_campaigns() -> dict[str, pathlib.Path]:
    """Bundled campaign names -> files (``pamtwin/campaigns/*.yaml``)."""
    return {p.stem: p for p in sorted(CAMPAIGNS_DIR.glob("*.yaml"))}


def _where(path) -> str:
    return f"{path}: " if path else ""


def load_sweep(name_or_path: str | pathlib.Path | dict, density: int = 1) -> SweepSpec:
    """Read and validate a sweep file (or bundled campaign name, or a mapping); errors are one line."""
    if not isinstance(density, int) or isinstance(density, bool) or density < 1:
        raise SweepError(f"--density = {density!r}: must be an integer >= 1")
    if isinstance(name_or_path, dict):
        raw, path = copy.deepcopy(name_or_path), None
    else:
        text = str(name_or_path)
        table = bundled_campaigns()
        path = pathlib.Path(text)
        if not path.exists() and text in table:
            path = table[text]
        elif not path.exists():
            raise SweepError(f"sweep {text!r}: not a file or a bundled campaign{nearest(text, table)}")
        raw = load_yaml(path, SweepError)
    w = _where(path)
    if not isinstance(raw, dict):
        raise SweepError(f"{w}must hold a mapping of sweep keys ({', '.join(_TOP)})")
    for k in raw:
        if k not in _TOP:
            raise SweepError(f"{w}{k}: unknown key{nearest(str(k), _TOP)}")
    if "base" not in raw:
        raise SweepError(f"{w}base: required key is missing (a bundled scenario name or a scenario file)")
    base = raw["base"]
    if not isinstance(base, str) or not base:
        raise SweepError(f"{w}base = {base!r}: must be a bundled scenario name or a scenario file")
    from pamtwin.run.scenario import bundled
    if base not in bundled():
        cand = (path.parent / base) if path else pathlib.Path(base)
        if not cand.exists():
            raise SweepError(f"{w}base = {base!r}: not a bundled scenario or a file{nearest(base, bundled())}")
        base = str(cand.resolve())
    dur = raw.get("duration_s")
    if dur is not None and (isinstance(dur, bool) or not isinstance(dur, (int, float)) or not 0 < dur <= 36000):
        raise SweepError(f"{w}duration_s = {dur!r}: must be a number of seconds in (0, 36000]")
    name = raw.get("name", path.stem if path else "sweep")
    if not isinstance(name, str):
        raise SweepError(f"{w}name = {name!r}: must be a string")
    spec = SweepSpec(name=name, base=base, path=path, duration_s=None if dur is None else float(dur),
                     description=str(raw.get("description", "")), raw=raw)
    spec.sets = _sets(raw.get("sets"), w)
    if raw.get("grid") is None and raw.get("random") is None:
        raise SweepError(f"{w}grid or random: a sweep needs a grid (lists of values per key) or a random block")
    if raw.get("grid") is not None:
        spec.grid = _grid(raw["grid"], w, density)
    if raw.get("random") is not None:
        spec.random = _random_block(raw["random"], w, density)
    spec.metrics = _metrics(raw.get("metrics"), w)
    rep = raw.get("report") or {}
    if not isinstance(rep, dict):
        raise SweepError(f"{w}report = {rep!r}: must be a mapping (type: robustness, threshold_deg: ...)")
    if rep:
        from pamtwin.campaigns.report import check_report_settings
        spec.report = check_report_settings(rep, f"{w}report")
    # every key must be a known one; values are checked when the points are resolved
    for key in itertools.chain(spec.sets, *(g for _, g in spec.grid), (spec.random or {}).get("keys", {})):
        _check_key(key, w)
    return spec


def _sets(v, w) -> dict:
    if v is None:
        return {}
    if isinstance(v, dict):
        return {str(k): _value(x) for k, x in v.items()}
    if isinstance(v, list):
        out = {}
        for item in v:
            if not isinstance(item, str) or "=" not in item:
                raise SweepError(f"{w}sets: {item!r}: must be 'key=value' (or give sets as a mapping)")
            k, x = item.split("=", 1)
            out[k.strip()] = parse_scalar(x)
        return out
    raise SweepError(f"{w}sets = {v!r}: must be a mapping of keys to values or a list of 'key=value'")


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def _value(v):
    """YAML 1.1 reads ``1e-4`` as a string: a number is meant."""
    if isinstance(v, str) and _NUMBER.match(v.strip()):
        return float(v)
    if isinstance(v, list):
        return [_value(x) for x in v]
    return v


def _values(key, v, where, density) -> list:
    if isinstance(v, list):
        if not v:
            raise SweepError(f"{where}.{key} = []: needs at least one value")
        return [_value(x) for x in v]
    if isinstance(v, dict) and set(v) == {"linspace"}:
        ls = v["linspace"]
        ok = (isinstance(ls, list) and len(ls) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in ls)
              and float(ls[2]).is_integer() and ls[2] >= 1)
        if not ok:
            raise SweepError(f"{where}.{key}.linspace = {ls!r}: must be [first, last, count] with count an integer >= 1")
        lo, hi, n = float(ls[0]), float(ls[1]), int(ls[2])
        n = (n - 1) * density + 1
        return [lo] if n == 1 else [lo + (hi - lo) * i / (n - 1) for i in range(n)]
    if isinstance(v, dict):
        raise SweepError(f"{where}.{key} = {v!r}: must be a list of values or {{linspace: [first, last, count]}}")
    return [_value(v)]   # a single value: a fixed set for this study


def _grid(g, w, density) -> list:
    blocks = g if isinstance(g, list) else [g]
    if isinstance(g, list) and not g:
        raise SweepError(f"{w}grid = []: needs at least one mapping of keys to lists of values")
    out = []
    for i, b in enumerate(blocks):
        where = f"{w}grid" + (f"[{i}]" if isinstance(g, list) else "")
        if not isinstance(b, dict) or not b:
            raise SweepError(f"{where} = {b!r}: must be a mapping of keys to lists of values")
        b = dict(b)
        study = b.pop("study", f"grid{i + 1}" if isinstance(g, list) else "grid")
        if not isinstance(study, str):
            raise SweepError(f"{where}.study = {study!r}: must be a string")
        if not b:
            raise SweepError(f"{where}: names no key to sweep")
        out.append((study, {str(k): _values(k, v, where, density) for k, v in b.items()}))
    names = [s for s, _ in out]
    dup = {s for s in names if names.count(s) > 1}
    if dup:
        raise SweepError(f"{w}grid: study name {sorted(dup)[0]!r} is used twice")
    return out


def _random_block(r, w, density) -> dict:
    where = f"{w}random"
    if not isinstance(r, dict):
        raise SweepError(f"{where} = {r!r}: must be a mapping with seed, samples and keys")
    for k in r:
        if k not in ("seed", "samples", "keys"):
            raise SweepError(f"{where}.{k}: unknown key{nearest(str(k), ['seed', 'samples', 'keys'])}")
    seed = r.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"{where}.seed = {seed!r}: must be an integer >= 0")
    n = r.get("samples")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SweepError(f"{where}.samples = {n!r}: must be an integer >= 1")
    keys = r.get("keys")
    if not isinstance(keys, dict) or not keys:
        raise SweepError(f"{where}.keys = {keys!r}: must map each key to {{uniform: [lo, hi]}} or {{choice: [...]}}")
    out = {}
    for k, d in keys.items():
        kw = f"{where}.keys.{k}"
        if not isinstance(d, dict) or len(d) != 1 or next(iter(d)) not in ("uniform", "choice"):
            raise SweepError(f"{kw} = {d!r}: must be {{uniform: [lo, hi]}} or {{choice: [v1, v2, ...]}}")
        kind, arg = next(iter(d.items()))
        arg = _value(arg)
        if kind == "uniform":
            if (not isinstance(arg, list) or len(arg) != 2
                    or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in arg)
                    or arg[0] > arg[1]):
                raise SweepError(f"{kw}.uniform = {arg!r}: must be [lo, hi], two numbers with lo <= hi")
            arg = [float(arg[0]), float(arg[1])]
        elif not isinstance(arg, list) or not arg:
            raise SweepError(f"{kw}.choice = {arg!r}: must be a non-empty list of values")
        else:
            arg = [_value(x) for x in arg]
        out[str(k)] = (kind, arg)
    return {"seed": seed, "samples": n * density, "keys": out}


def _metrics(m, w) -> dict:
    if m is None:
        return {}
    from pamtwin.analysis.metrics import MetricSettings
    names = [f.name for f in dataclasses.fields(MetricSettings)]
    if not isinstance(m, dict):
        raise SweepError(f"{w}metrics = {m!r}: must be a mapping ({', '.join(names)})")
    for k, v in m.items():
        if k not in names:
            raise SweepError(f"{w}metrics.{k}: unknown key{nearest(str(k), names)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise SweepError(f"{w}metrics.{k} = {v!r}: must be a number >= 0")
    if "settle_band" in m and not 0 < m["settle_band"] < 1:
        raise SweepError(f"{w}metrics.settle_band = {m['settle_band']!r}: must be a fraction in (0, 1)")
    return {k: float(v) for k, v in m.items()}


def _check_key(key: str, w: str) -> None:
    from pamtwin.run.scenario import Scenario
    if key in MISMATCH or key.startswith("noise."):
        if key.startswith("noise.") and key[len("noise."):] not in NOISE:
            raise SweepError(f"{w}{key}: unknown key{nearest(key, ['noise.' + n for n in NOISE])}")
        return
    if key.startswith("mismatch."):
        raise SweepError(f"{w}{key}: unknown key{nearest(key, MISMATCH)}")
    top = key.split(".")[0]
    allowed = {f.name for f in dataclasses.fields(Scenario)} - {"raw", "base_dir"}
    if top not in allowed:
        raise SweepError(f"{w}{key}: unknown key '{top}'{nearest(top, sorted(allowed) + ['mismatch', 'noise'])}")


# ----------------------------------------------------------------------------------------------- plan

@dataclasses.dataclass
class PlanEntry:
    index: int
    study: str
    point: dict                  # swept key -> value (this point's own values)
    run_id: str
    task: dict                   # what the worker gets


def points(spec: SweepSpec) -> list[tuple[str, dict]]:
    """Every (study, point) of the sweep, in a stable order: grid blocks in file order, random samples crossed."""
    grid_pts: list[tuple[str, dict]] = []
    for study, block in spec.grid:
        keys = list(block)
        for combo in itertools.product(*(block[k] for k in keys)):
            grid_pts.append((study, dict(zip(keys, combo))))
    if spec.random is None:
        return grid_pts
    rng = _random.Random(spec.random["seed"])
    samples = []
    for _ in range(spec.random["samples"]):
        pt = {}
        for k, (kind, arg) in spec.random["keys"].items():
            pt[k] = arg[0] + (arg[1] - arg[0]) * rng.random() if kind == "uniform" else arg[rng.randrange(len(arg))]
        samples.append(pt)
    if not grid_pts:
        return [("random", s) for s in samples]
    return [(study, {**g, **s}) for study, g in grid_pts for s in samples]


def _fmt(v: Any) -> str:
    return v if isinstance(v, str) else json.dumps(v)


def _norm(x):
    """Canonical form for hashing: ints as floats, so that 0 and 0.0 give one id."""
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, dict):
        return {str(k): _norm(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_norm(v) for v in x]
    return x


def run_id_of(resolved_scenario: dict, params_dict: dict) -> str:
    """Stable id of a run: sha256 of its resolved scenario and its twin's resolved parameters."""
    blob = json.dumps({"v": 1, "scenario": _norm(resolved_scenario), "params": _norm(params_dict)},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def resolve_point(base: str, point: dict, duration_s: float | None = None):
    """A validated scenario for ``point`` (sweep keys -> values) on ``base``; returns (Scenario, TestbedParams).

    Plain keys are applied as ``--set key=value``; ``noise.*`` as ``controller.noise.*``;
    ``controller.nominal.KEY`` and ``mismatch.*_pct`` become entries of the controller's dotted
    ``nominal`` overrides (a mismatch of x % is the twin's value times 1 + x/100; 0 % sets nothing).
    """
    from pamtwin.run.closed_loop import ControllerSettings
    from pamtwin.config import build
    from pamtwin.params import with_overrides
    from pamtwin.run.loop import scenario_params
    from pamtwin.run.scenario import load_scenario, scenario_from_dict
    sets, nominal, mismatch = [], {}, {}
    for k, v in point.items():
        if k in MISMATCH:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not -100 < v < 1e4:
                raise SweepError(f"{k} = {v!r}: must be a percentage > -100")
            mismatch[k] = float(v)
        elif k.startswith("noise."):
            sets.append(f"controller.{k}={_fmt(v)}")
        elif k.startswith("controller.nominal."):
            nominal[k[len("controller.nominal."):]] = v
        else:
            sets.append(f"{k}={_fmt(v)}")
    sc = load_scenario(base, sets, duration_s=duration_s)
    p = scenario_params(sc)
    needs_ctrl = nominal or any(v != 0 for v in mismatch.values())
    if (nominal or mismatch) and sc.kind != "closed-loop":
        key = next(iter(nominal or mismatch))
        raise SweepError(f"{key if key in mismatch else 'controller.nominal.' + key}: needs a closed-loop base "
                         f"scenario; {sc.name!r} is {sc.kind}")
    if needs_ctrl:
        raw = copy.deepcopy(sc.raw)
        ctrl = raw.get("controller") or {}
        raw["controller"] = ctrl
        nom = dict(ctrl.get("nominal") or {})
        nom.update(nominal)
        for k, x in mismatch.items():
            if x == 0:
                continue
            f = 1.0 + x / 100.0
            if k == "mismatch.valve_pct":
                nom["valve.phi_coeffs"] = [c * f for c in p.valve.phi_coeffs]
                nom["valve.psi_coeffs"] = [c * f for c in p.valve.psi_coeffs]
                nom["valve.sonic_conductance_m3_s_pa"] = p.valve.sonic_conductance_m3_s_pa * f
            elif k == "mismatch.force_pct":
                nom["muscle.force_coeffs"] = [c * f for c in p.muscle.force_coeffs]
            elif k == "mismatch.volume_pct":
                nom["muscle.volume_coeffs"] = [c * f for c in p.muscle.volume_coeffs]
            elif k == "mismatch.inertia_pct":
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


def controller_type(sc) -> str:
    if sc.kind != "closed-loop":
        return "open-loop"
    return str((sc.controller or {}).get("type", "cascade"))


def make_plan(spec: SweepSpec, outdir: pathlib.Path | None = None, keep_logs: bool = False) -> list[PlanEntry]:
    """Resolve every point; bad values raise one-line ``SweepError`` naming the point."""
    from pamtwin.run.scenario import resolved
    plan = []
    for i, (study, pt) in enumerate(points(spec)):
        full = {**spec.sets, **pt}
        try:
            sc, p = resolve_point(spec.base, full, spec.duration_s)
        except (ScenarioError, ParameterError, SweepError) as exc:
            shown = ", ".join(f"{k}={_fmt(v)}" for k, v in pt.items())
            raise SweepError(f"{_where(spec.path)}point {i} ({shown}): {exc}") from None
        rid = run_id_of(resolved(sc), p.to_dict())
        task = {"run_id": rid, "raw": sc.raw, "base_dir": sc.base_dir, "metrics": spec.metrics,
                "atmospheric_pa": p.gas.atmospheric_pa,
                "angle_limit_rad": p.arm.angle_limit_rad, "controller_type": controller_type(sc),
                "scenario": sc.name, "kind": sc.kind, "duration_s": sc.duration_s,
                "log": str((outdir / "logs" / f"{rid}.mcap").resolve()) if keep_logs and outdir else None}
        plan.append(PlanEntry(i, study, pt, rid, task))
    return plan


def swept_keys(spec: SweepSpec) -> list[str]:
    keys: list[str] = []
    for _, block in spec.grid:
        keys += [k for k in block if k not in keys]
    for k in (spec.random or {}).get("keys", {}):
        if k not in keys:
            keys.append(k)
    return keys


# ----------------------------------------------------------------------------------------------- table

from pamtwin.campaigns.worker import METRIC_KEYS, run_point, warm  # noqa: E402

HEAD_COLUMNS = ["run_id", "point", "study", "status", "error", "controller_type"]
TAIL_COLUMNS = [*METRIC_KEYS, "n_steps", "samples", "t_end_s", "duration_s", "final_angle_deg",
                "final_p1_bar_gauge", "final_p2_bar_gauge", "max_abs_angle_deg", "hit_stop", "wall_s", "sim_wall_s",
                "real_time_factor", "scenario", "worker_pid", "finished_utc", "log"]
NUMERIC = set(METRIC_KEYS) | {"n_steps", "samples", "t_end_s", "duration_s", "final_angle_deg", "final_p1_bar_gauge",
                              "final_p2_bar_gauge", "max_abs_angle_deg", "wall_s", "sim_wall_s", "real_time_factor",
                              "point", "worker_pid"}


def columns_for(spec: SweepSpec) -> list[str]:
    return HEAD_COLUMNS + swept_keys(spec) + TAIL_COLUMNS


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, int):
        return str(v)
    return json.dumps(v)


def parse_cell(col: str, s: str):
    """A table cell back as a value: numbers as float, empty as None, text as text."""
    if s == "" or s is None:
        return None
    if col in NUMERIC:
        try:
            return float(s)
        except ValueError:
            return s
    if col in ("run_id", "status", "error", "study", "controller_type", "scenario", "log", "finished_utc"):
        return s
    return parse_scalar(s)


class ResultsTable:
    """``DIR/results.csv``: one row per sweep point, appended (and flushed to disk) as each run finishes.

    A half-written last line (an interrupted write) is dropped on opening; a
    point written twice (``--retry-failed``) counts by its last row.
    """

    def __init__(self, path: pathlib.Path, columns: Sequence[str]):
        self.path = pathlib.Path(path)
        self.columns = list(columns)

    def read(self) -> list[dict]:
        """Rows as raw strings (complete lines only)."""
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            data = data[:data.rfind(b"\n") + 1]
        rows = []
        reader = csv.DictReader(io.StringIO(data.decode("utf-8", "replace"), newline=""))
        for r in reader:
            if None in r or any(v is None for v in r.values()) or r.get("status") not in STATUSES:
                continue   # malformed or partial
            rows.append(r)
        return rows

    def open(self) -> None:
        """Create the file with its header, or repair/extend an existing one to this sweep's columns."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not self.path.exists() or self.path.stat().st_size == 0:
            self._rewrite([])
            return
        data = self.path.read_bytes()
        header = next(csv.reader(io.StringIO(data.split(b"\n", 1)[0].decode("utf-8", "replace"))), [])
        if header != self.columns or not data.endswith(b"\n"):
            rows = self.read()
            extra = [c for c in header if c not in self.columns]
            self.columns += extra
            self._rewrite(rows)

    def _rewrite(self, rows: list[dict]) -> None:
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, self.columns, extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({c: r.get(c, "") for c in self.columns})
        os.replace(tmp, self.path)

    def append(self, rows: Iterable[dict]) -> None:
        with open(self.path, "a", newline="") as f:
            w = csv.DictWriter(f, self.columns, extrasaction="ignore")
            for r in rows:
                w.writerow({c: _cell(r.get(c)) for c in self.columns})
            f.flush()
            os.fsync(f.fileno())


def point_key(study: str, point: dict) -> str:
    return json.dumps([study, _norm(point)], sort_keys=True)


def load_results(path: str | pathlib.Path) -> list[dict]:
    """``results.csv`` as a list of dicts of typed values (numbers as float, empty as None)."""
    t = ResultsTable(pathlib.Path(path), [])
    return [{k: parse_cell(k, v) for k, v in r.items()} for r in t.read()]


# ----------------------------------------------------------------------------------------------- run

@dataclasses.dataclass
class SweepOutcome:
    outdir: pathlib.Path
    table: pathlib.Path
    planned: int                  # sweep points
    unique_runs: int              # distinct run ids
    skipped: int                  # run ids already in the table
    executed: int                 # runs done by this call
    counts: dict                  # status -> runs done by this call
    remaining: int                # run ids still missing (max_runs, interrupt)
    cluster_start_s: float = 0.0
    run_phase_s: float = 0.0
    total_s: float = 0.0
    workers: int = 0
    plots: list = dataclasses.field(default_factory=list)
    report: pathlib.Path | None = None
    rows: list = dataclasses.field(default_factory=list)


def _rows_for(entries: list[PlanEntry], res: dict, keys: list[str]) -> list[dict]:
    out = []
    for e in entries:
        row = dict(res)
        row.update({"point": e.index, "study": e.study, "controller_type": e.task["controller_type"],
                    "scenario": e.task["scenario"], "duration_s": e.task["duration_s"],
                    "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        for k in keys:
            row[k] = e.point.get(k)
        out.append(row)
    return out


def _local_cluster(n: int):
    from distributed import LocalCluster
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address=None, silence_logs=logging.ERROR, memory_limit=0)


def run_sweep(spec: SweepSpec | str | pathlib.Path, outdir: str | pathlib.Path, *, scheduler: str | None = None,
              workers: int | None = None, keep_logs: bool = False, progress: bool | None = None,
              max_runs: int | None = None, retry_failed: bool = False, density: int = 1,
              plots: bool = True, client=None) -> SweepOutcome:
    """Run the missing points of a sweep into ``outdir``; see the module doc.

    ``max_runs`` stops after that many new runs (the rest stays missing for a restart);
    ``client`` reuses a ``distributed.Client``.
    """
    t_all = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec, density=density)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise SweepError(f"--workers = {workers!r}: must be an integer >= 1")
    if max_runs is not None and max_runs < 0:
        raise SweepError(f"--max-runs = {max_runs!r}: must be >= 0")
    outdir = pathlib.Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise SweepError(f"-o {outdir}: exists and is not a directory")
    plan = make_plan(spec, outdir, keep_logs)
    keys = swept_keys(spec)
    outdir.mkdir(parents=True, exist_ok=True)
    (outdir / "sweep.json").write_text(json.dumps(
        {"name": spec.name, "base": spec.base, "source": str(spec.path) if spec.path else None, "spec": spec.raw,
         "points": [{"point": e.index, "study": e.study, "run_id": e.run_id, **{"values": e.point}} for e in plan]},
        indent=1, default=str))
    table = ResultsTable(outdir / TABLE, columns_for(spec))
    table.open()
    done_status: dict[str, str] = {}
    for r in table.read():
        done_status[r["run_id"]] = r["status"]
    by_id: dict[str, list[PlanEntry]] = {}
    for e in plan:
        by_id.setdefault(e.run_id, []).append(e)
    # a run id done for another point (same resolved inputs) still gets a row for this point
    have_points = {point_key(r["study"], {k: parse_cell(k, r.get(k, "")) for k in keys if r.get(k, "") != ""})
                   for r in table.read()}
    fill = []
    todo = []
    for rid, entries in by_id.items():
        st = done_status.get(rid)
        if st is None or (st == "failed" and retry_failed):
            todo.append(rid)
        else:
            missing = [e for e in entries if point_key(e.study, e.point) not in have_points]
            if missing:
                src = next(r for r in table.read() if r["run_id"] == rid)
                fill += _rows_for(missing, {k: parse_cell(k, v) for k, v in src.items()}, keys)
    if fill:
        table.append(fill)
    skipped = len(by_id) - len(todo)
    if max_runs is not None:
        todo = todo[:max_runs]
    counts = {s: 0 for s in STATUSES}
    out = SweepOutcome(outdir, table.path, len(plan), len(by_id), skipped, 0, counts, len(by_id) - skipped)
    cluster = own_client = None
    try:
        if todo:
            from distributed import Client, as_completed
            t0 = time.perf_counter()
            if client is None:
                if scheduler:
                    try:
                        own_client = Client(scheduler, timeout="20s")
                    except Exception as exc:  # noqa: BLE001
                        raise SweepError(f"--scheduler {scheduler}: cannot connect ({type(exc).__name__}: {exc})") from None
                else:
                    n = min(workers or os.cpu_count() or 1, len(todo))
                    cluster = _local_cluster(n)
                    own_client = Client(cluster)
                client = own_client
            if any(by_id[r][0].task["kind"] == "closed-loop" for r in todo):
                client.run(warm)
            out.workers = len(client.scheduler_info(n_workers=-1)["workers"]) if _has_n_workers(client) else \
                len(client.scheduler_info()["workers"])
            out.cluster_start_s = time.perf_counter() - t0
            t1 = time.perf_counter()
            futs = {}
            for rid in todo:
                f = client.submit(run_point, by_id[rid][0].task, key=f"pamtwin-sweep-{rid}", pure=False)
                futs[f] = rid
            from pamtwin.progress import Progress
            failed = 0
            with Progress(len(todo), f"sweep {spec.name}", enabled=progress) as bar:
                bar.update(0, f"done 0 failed 0 remaining {len(todo)}")
                for fut in as_completed(list(futs)):
                    rid = futs[fut]
                    try:
                        res = fut.result()
                    except Exception as exc:  # noqa: BLE001 - a lost worker, a task killed: recorded
                        res = {"run_id": rid, "status": "failed",
                               "error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
                    fut.release()
                    table.append(_rows_for(by_id[rid], res, keys))
                    counts[res["status"]] += 1
                    failed += res["status"] != "complete"
                    out.executed += 1
                    out.remaining -= 1
                    bar.update(out.executed, f"done {out.executed} failed {failed} remaining {len(todo) - out.executed}")
            out.run_phase_s = time.perf_counter() - t1
    finally:
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()
    rows = [r for r in load_results(table.path) if r.get("run_id") in by_id]
    out.rows = rows
    if plots and rows:
        from pamtwin.campaigns.plots import summary_plots
        out.plots = summary_plots(rows, spec, plan, outdir)
    if spec.report and rows:
        from pamtwin.campaigns.report import write_report
        out.report = write_report(spec, plan, rows, outdir)
    out.total_s = time.perf_counter() - t_all
    return out


def _has_n_workers(client) -> bool:
    import inspect
    try:
        return "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):
        return False


