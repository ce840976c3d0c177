"""Scenarios of the joint-space robots (``robot: <name>``, a robot folder other than the testbed's and the Delta's).

A scenario gives each joint its reference (a signal of :mod:`pamtwin.run.signals`, in degrees), the payload,
the controller (the testbed's cascade on each joint with the robot's computed torque) and the start.  Edge
units as in the testbed's scenarios: degrees, bar gauge.
"""
from __future__ import annotations

import copy
import dataclasses
import pathlib
from typing import Any, Sequence

from pamtwin.config import build, field, load_yaml, nearest, parse_key_value, parse_scalar, set_dotted, to_plain
from pamtwin.errors import ScenarioError
from pamtwin.robot import load_robot, robots

__all__ = ["JointScenario", "load_joint_scenario", "read_scenario_file", "joint_robots", "is_joint_scenario", "bundled", "scenario_robot"]

#: robots with a stack of their own (not this generic one)
OWN_STACK = ("testbed", "delta")


@dataclasses.dataclass(frozen=True)
class JointController:
    type: str = field(choices=("cascade",), default="cascade",
                      doc="the testbed's cascade on each joint (GPC, the robot's computed torque, allocation, "
                          "H-infinity pressure loops)")
    pm_bar: float = field("bar", lo=0.1, hi=9, default=3.0, doc="average pressure, gauge")
    gpc_horizon: int = field("-", lo=1, hi=2000, default=300, doc="the paper's N = 300 (radian design)")
    gpc_lambda: float = field("-", lo=0, lo_open=True, default=0.09, doc="the paper's lambda (radian design)")
    preview: bool = field(default=False, doc="the GPC sees the future references (the paper's does not)")
    computed_torque: bool = field(default=True, doc="the coupled model (false: diagonal inertia and gravity only)")
    nominal_payload_kg: float | None = field("kg", lo=0, hi=50, default=None, doc="default: the scenario's payload")


@dataclasses.dataclass(frozen=True)
class JointInitial:
    angles_deg: dict[str, float] = field("deg", default={}, doc="per joint; default: each joint's reference at 0")
    pressures_bar_gauge: tuple[float, ...] = field("bar", default=(),
                                                   doc="one per muscle; default: the controller's holding pressures")


@dataclasses.dataclass(frozen=True)
class JointScenario:
    name: str = field()
    robot: str = field(doc="the robot folder's name")
    duration_s: float = field("s", lo=0, lo_open=True, hi=36000)
    references: dict[str, Any] = field(doc="joint -> signal (deg)")
    kind: str = field(choices=("closed-loop",), default="closed-loop")
    description: str = field(default="")
    payload_kg: float = field("kg", lo=0, hi=20, default=0.0, doc="at the robot's payload body")
    controller: JointController = field(default=JointController())
    initial: JointInitial = field(default=JointInitial())
    params: dict[str, Any] = field(default={}, doc="dotted overrides of the robot's parameter file")
    params_file: str | None = field(default=None, doc="default: the robot's default profile")
    base_dir: str = field(default=".", internal=True)

    def resolved(self) -> dict:
        """The scenario as logged: every field with its value."""
        return {k: v for k, v in to_plain(dataclasses.asdict(self)).items() if k != "base_dir"}


def joint_robots() -> dict:
    return {n: s for n, s in robots().items() if n not in OWN_STACK}


def bundled() -> dict[str, pathlib.Path]:
    """Every joint-space robot's bundled scenarios: name -> file."""
    out = {}
    for spec in joint_robots().values():
        out.update(spec.bundled())
    return out


def scenario_robot(name_or_path):
    """The description of the robot a scenario is for: the robot whose folder bundles it, or the one its file
    names (``robot:``); None where it names none (a testbed scenario) or is not a scenario file."""
    text = str(name_or_path)
    for spec in robots().values():
        if text in spec.bundled():
            return spec
    p = pathlib.Path(text)
    if p.suffix.lower() in (".yaml", ".yml") and p.is_file():
        try:
            raw = load_yaml(p, ScenarioError)
        except ScenarioError:
            return None
        name = raw.get("robot") if isinstance(raw, dict) else None
        return robots().get(name) if isinstance(name, str) else None
    return None


def is_joint_scenario(name_or_path) -> bool:
    """A scenario of a joint-space robot (one without a stack of its own: not the testbed's or the Delta's)."""
    spec = scenario_robot(name_or_path)
    return spec is not None and spec.name in joint_robots()


def read_scenario_file(name_or_path, table: dict, cls, sets: Sequence[str] = (),
                       duration_s: float | None = None) -> tuple[dict, pathlib.Path]:
    """A robot scenario's mapping, from a bundled name of ``table`` or a file, with ``--set key=value``
    overrides (``params.KEY`` a parameter override; any other key a field of ``cls``, checked by name) and
    ``duration_s``; and its file."""
    text = str(name_or_path)
    path = table.get(text) or pathlib.Path(text)
    if not path.is_file():
        raise ScenarioError(f"scenario {text!r}: not a bundled scenario or a file{nearest(text, table)}")
    raw = load_yaml(path, ScenarioError)
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: must be a mapping of scenario keys")
    raw = copy.deepcopy(raw)
    for item in sets:
        key, value = parse_key_value(item, "--set", ScenarioError, "key=value")
        if key.startswith("params."):
            raw.setdefault("params", {})[key[len("params."):]] = parse_scalar(value)
        else:
            set_dotted(raw, key, parse_scalar(value), ScenarioError, cls)
    if duration_s is not None:
        raw["duration_s"] = duration_s
    return raw, path


def load_joint_scenario(name_or_path, sets: Sequence[str] = (), duration_s: float | None = None) -> JointScenario:
    raw, path = read_scenario_file(name_or_path, bundled(), JointScenario, sets, duration_s)
    sc = build(JointScenario, raw, "", ScenarioError)
    spec = load_robot(sc.robot)
    for j in sc.references:
        if j not in spec.joints:
            raise ScenarioError(f"references.{j}: not a joint of {spec.name} ({', '.join(spec.joints)})")
    for j in spec.joints:
        if j not in sc.references:
            raise ScenarioError(f"references.{j}: required (one signal per joint of {spec.name})")
    for j in sc.initial.angles_deg:
        if j not in spec.joints:
            raise ScenarioError(f"initial.angles_deg.{j}: not a joint of {spec.name} ({', '.join(spec.joints)})")
    if sc.initial.pressures_bar_gauge and len(sc.initial.pressures_bar_gauge) != len(spec.muscles):
        raise ScenarioError(f"initial.pressures_bar_gauge = {list(sc.initial.pressures_bar_gauge)}: needs "
                            f"{len(spec.muscles)} values, one per muscle")
    return dataclasses.replace(sc, base_dir=str(path.parent))
