"""A robot's parameter file (``models/<robot>/params/<profile>.yaml``) read into a :class:`RobotSetup`.

The layout (the Delta's too): ``physics_file`` (the muscles, valves, gas,
line and sensors: a testbed profile, relative to this file), ``arm`` (keys
of that file's ``arm`` section this robot sets: its pulleys' radius, the
muscle length at zero, the joints' range), ``muscles`` (one entry per PAM
actuator), and the robot's own section (``mechanics``), handed to its code.
``base_file`` takes another such file's sections, this file's on top (a
profile that changes only the physics).
"""
from __future__ import annotations

import copy
import dataclasses
import pathlib
from typing import Any, Mapping

from pamtwin.config import load_yaml, set_dotted
from pamtwin.errors import ParameterError
from pamtwin.params import TestbedParams, params_from_dict

__all__ = ["RobotSetup", "load_setup"]

_KEYS = ("base_file", "physics_file", "arm", "muscles", "mechanics")


@dataclasses.dataclass(frozen=True)
class RobotSetup:
    spec: Any                      # the RobotSpec
    params: TestbedParams          # the twin's physics
    mechanics: Mapping[str, Any]   # the robot's own section, for its code
    path: pathlib.Path


def _read(path: pathlib.Path) -> dict:
    raw = load_yaml(path, ParameterError)
    if not isinstance(raw, dict):
        raise ParameterError(f"{path}: must be a mapping of {', '.join(_KEYS)}")
    for k in raw:
        if k not in _KEYS:
            raise ParameterError(f"{path.name}: {k}: unknown key; allowed: {', '.join(_KEYS)}")
    return raw


def load_setup(spec, path: str | pathlib.Path | None = None,
               overrides: Mapping[str, Any] | None = None) -> RobotSetup:
    """The robot's parameters from ``path`` (default its default profile), with dotted ``overrides``
    (``mechanics.*`` for the robot's section, any other key for the twin's)."""
    path = pathlib.Path(path) if path is not None else spec.profile_path()
    raw = _read(path)
    if "base_file" in raw:
        base = _read(path.parent / str(raw["base_file"]))
        if "base_file" in base:
            raise ParameterError(f"base_file = {raw['base_file']!r}: must be a file without a base_file of its own")
        raw = {**base, **{k: v for k, v in raw.items() if k != "base_file"}}
    if "physics_file" not in raw:
        raise ParameterError(f"{path.name}: physics_file: required key is missing")
    mech = copy.deepcopy(raw.get("mechanics") or {})
    t_over = {}
    for k, v in (overrides or {}).items():
        if k.startswith("mechanics."):
            name = k[len("mechanics."):]
            if name.split(".")[0] not in mech:
                raise ParameterError(f"{k}: unknown key; mechanics has {', '.join(mech) or 'none'}")
            set_dotted(mech, name, v, ParameterError)     # deeper names: the robot's code checks them
        else:
            t_over[k] = v
    physics = load_yaml(path.parent / str(raw["physics_file"]), ParameterError)
    if not isinstance(physics, dict):
        raise ParameterError(f"physics_file = {raw['physics_file']!r}: not a parameter file")
    base = dict(physics, arm=dict(physics.get("arm", {}), **(raw.get("arm") or {})), muscles=raw.get("muscles"))
    params = params_from_dict(base, t_over)
    if set(params.muscles) != set(spec.muscles):
        raise ParameterError(f"{path}: muscles = {', '.join(params.muscles)}: must name robot {spec.name}'s muscles "
                             f"{', '.join(spec.muscles)} (a parameter file of another robot?)")
    return RobotSetup(spec, params, mech, path)
