"""Scenarios: what a run does, as a validated YAML file or a bundled name.

A scenario names its kind, duration, initial state, payload schedule, the
valve programs (open loop) or the reference and controller (closed loop),
and dotted parameter overrides.  Edge units (degrees, bar gauge) appear
only here and are converted once when the run is set up.
"""
from __future__ import annotations

import copy
import dataclasses
import pathlib
import unicodedata
from typing import Any, Mapping, Sequence

from pamtwin.config import (build, field, file_fields, load_yaml, nearest, parse_key_value, parse_scalar, set_dotted,
                            to_plain)
from pamtwin.errors import ParameterError, ScenarioError
from pamtwin.params import TestbedParams
from pamtwin.resources import data_path
from pamtwin.run.plugins import entry_name
from pamtwin.run.signals import build_signal

BUNDLED_DIR = data_path("models", "testbed", "scenarios")


@dataclasses.dataclass(frozen=True)
class Initial:
    angle_deg: float = field("deg", lo=-90, hi=90, default=0.0, doc="positive lifts the tip")
    velocity_deg_s: float = field("deg/s", lo=-1e4, hi=1e4, default=0.0)
    pressures_bar_gauge: tuple[float, ...] = field("bar", default=(0.0, 0.0), doc="one per muscle, gauge")


@dataclasses.dataclass(frozen=True)
class PayloadChange:
    t_s: float = field("s", lo=0, doc="when the mass changes")
    mass_kg: float = field("kg", lo=0, hi=50, doc="the new payload mass")


@dataclasses.dataclass(frozen=True)
class Payload:
    mass_kg: float | None = field("kg", lo=0, hi=50, default=None, doc="default: the parameter file's")
    changes: tuple[PayloadChange, ...] = field(default=(), doc="mass changes during the run")


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A validated scenario; ``raw`` keeps the resolved mapping for the log."""
    name: str = field(doc="names the run and its default log file")
    kind: str = field(choices=("open-loop", "closed-loop"), doc="valve programs, or a controller tracking a reference")
    duration_s: float = field("s", lo=0, lo_open=True, hi=36000, doc="simulated time (--duration overrides)")
    description: str = field(default="", doc="one line, shown by pamtwin scenarios")
    initial: Initial = field(default=Initial())
    payload: Payload = field(default=Payload())
    valves: tuple[Any, ...] = field(default=(), doc="open loop: one signal (V) per muscle")
    reference: Any = field(default=None, doc="closed loop: angle reference signal, deg")
    controller: dict[str, Any] = field(default={}, doc="closed loop: controller settings")
    params: dict[str, Any] = field(default={}, doc="dotted parameter overrides")
    params_file: str | None = field(default=None, doc="parameter file, relative to the scenario; default: models/testbed/params/bench.yaml")
    raw: dict = dataclasses.field(default_factory=dict, compare=False, repr=False, metadata={"internal": True})
    base_dir: str = field(default=".", internal=True)


def bundled() -> dict[str, pathlib.Path]:
    """Bundled scenario names -> files."""
    return {p.stem: p for p in sorted(BUNDLED_DIR.glob("*.yaml"))}


#: The longest scenario name: ``NAME.mcap`` stays within a file name's 255 bytes.
MAX_NAME_LENGTH = 200


def check_name(name: str, error: type[Exception] = ScenarioError, where: str = "name") -> str:
    """A scenario's ``name`` is a name, never a path: the default log is ``NAME.mcap`` in the current folder.

    Not empty, no path separator (``/``, ``\\``), no control character, not starting with ``.`` (a hidden
    file, ``..``), at most :data:`MAX_NAME_LENGTH` characters.  Raises ``error`` with one line.
    """
    allowed = "letters, digits, spaces and punctuation other than / and \\, not starting with '.'"
    if not name.strip():
        raise error(f"{where} = {name!r}: must not be empty (it names the run and its default log NAME.mcap)")
    if len(name) > MAX_NAME_LENGTH:
        raise error(f"{where} = {name[:20]!r}...: {len(name)} characters; at most {MAX_NAME_LENGTH}")
    bad = next((c for c in name if c in "/\\" or ord(c) < 32 or 127 <= ord(c) < 160
                or unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp")), None)
    if bad is not None:
        what = "a path separator" if bad in "/\\" else f"the control character U+{ord(bad):04X}"
        raise error(f"{where} = {name!r}: holds {what}; a scenario name is a file name, not a path ({allowed})")
    if name.startswith("."):
        raise error(f"{where} = {name!r}: must not start with '.' (the default log would be hidden, or outside "
                    f"the current folder); {allowed}")
    return name


def _validate(raw: Any, base_dir: pathlib.Path) -> Scenario:
    """``build`` checks every field; then the rules that tie fields together and the signals."""
    if not isinstance(raw, dict):
        raise ScenarioError(f"scenario: must be a mapping, got {type(raw).__name__}")
    raw = copy.deepcopy(raw)
    sc = build(Scenario, raw, "", ScenarioError)
    check_name(sc.name)
    for i, v in enumerate(sc.valves):
        build_signal(v, f"valves[{i}]", base_dir)
    if sc.kind == "open-loop" and not sc.valves:
        raise ScenarioError("valves: an open-loop scenario needs one valve signal per muscle")
    if sc.kind == "closed-loop":
        if sc.reference is None:
            raise ScenarioError("reference: a closed-loop scenario needs an angle reference signal (deg)")
        build_signal(sc.reference, "reference", base_dir)
    flat: dict[str, Any] = {}
    flatten_overrides(sc.params, "", flat)
    return dataclasses.replace(sc, params=flat, raw=raw, base_dir=str(base_dir))


def flatten_overrides(d: Mapping, prefix: str, out: dict) -> None:
    """Nested override mappings into ``out`` as dotted keys (``{"arm": {"payload_kg": 1}}`` -> ``arm.payload_kg``)."""
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and "value" not in v:
            flatten_overrides(v, key + ".", out)
        else:
            out[key] = v


def load_scenario(name_or_path: str | pathlib.Path, sets: Sequence[str] = (),
                  duration_s: float | None = None) -> Scenario:
    """Load a bundled scenario by name, or a YAML file, applying ``--set key=value`` strings.

    ``--set`` values are parsed as YAML scalars (never evaluated).  Keys are
    scenario fields (``initial.angle_deg=5``) or, under ``params.``,
    parameter overrides (``params.arm.payload_kg=1``).
    """
    text = str(name_or_path)
    table = bundled()
    if text in table:
        path = table[text]
    else:
        path = pathlib.Path(text)
        if not path.suffix and not path.exists():
            from pamtwin.robot import robots      # the names a user may have meant: every robot's
            names = [n for spec in robots().values() for n in spec.bundled()]
            raise ScenarioError(f"scenario {text!r}: not a bundled name or a file{nearest(text, names)}")
    raw = load_yaml(path, ScenarioError)
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: must hold a mapping of scenario keys")
    for item in sets:
        key, value = parse_key_value(item, "--set", ScenarioError, "key=value")
        val = parse_scalar(value)
        if key.startswith("params."):
            sub = {}
            set_dotted(sub, key[len("params."):], val, ParameterError, TestbedParams)
            raw.setdefault("params", {})
            if not isinstance(raw["params"], dict):
                raw["params"] = {}
            raw["params"][key[len("params."):]] = val
        else:
            # the top key here; deeper ones are checked by build, with the messages a file gets
            top = key.split(".")[0]
            allowed = file_fields(Scenario)
            if top not in allowed:
                raise ScenarioError(f"--set {key}: unknown key '{top}'{nearest(top, allowed)}")
            set_dotted(raw, key, val, ScenarioError)
    if duration_s is not None:
        raw["duration_s"] = duration_s
    return _validate(raw, path.resolve().parent)


def scenario_from_dict(raw: Mapping[str, Any], base_dir: str | pathlib.Path = ".") -> Scenario:
    """Validate a scenario given as a mapping (Python API)."""
    return _validate(dict(raw), pathlib.Path(base_dir))


def resolved(sc: Scenario) -> dict:
    """The scenario as logged: every field with its value after overrides."""
    d = {name: to_plain(getattr(sc, name)) for name in file_fields(Scenario)}
    if callable(d["controller"].get("entry")):   # a plug-in factory given from Python: logged by its name
        d["controller"] = dict(d["controller"], entry=entry_name(d["controller"]["entry"]))
    return d
