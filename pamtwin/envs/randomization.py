"""Domain randomization: the parameters of each episode, drawn from a sweep-style spec.

The spec is the ``keys`` mapping of a sweep file's ``random`` block
(``docs/campaigns.md``): each key a sweep key (a scenario field such as
``payload.mass_kg``, a parameter override ``params.arm.coulomb_friction_nm``,
a controller-model mismatch ``mismatch.valve_pct``, ``noise.*``), each
value ``{uniform: [lo, hi]}`` or ``{choice: [v1, v2, ...]}``.  The fixed
``sets`` are sweep keys too (a sweep file's ``sets``).  An episode's point
is resolved into its scenario and parameters exactly as a sweep point is
(:func:`pamtwin.campaigns.plan.resolve_point`), so an episode and a sweep
run of the same values are the same run.
"""
from __future__ import annotations

import pathlib
from typing import Any, Iterator, Mapping

import numpy as np

from pamtwin.campaigns.plan import resolve_point, set_text
from pamtwin.campaigns.spec import Distribution, SweepError, check_key, distribution, numbers_in
from pamtwin.config import build
from pamtwin.errors import ParameterError, ScenarioError
from pamtwin.params import TestbedParams
from pamtwin.run.scenario import Scenario, bundled


class Randomization:
    """The fixed ``sets`` and the random ``keys`` of an environment, validated (one-line ``ScenarioError``)."""

    def __init__(self, scenario: str | pathlib.Path, sets: Mapping[str, Any] | None = None,
                 keys: Mapping[str, Any] | None = None, duration_s: float | None = None):
        self.base = base_of(scenario)
        self.duration_s = duration_s
        self.sets = dict(numbers_in(dict(_mapping(sets, "sets"))))
        self.keys: dict[str, Distribution] = {}
        for k, d in _mapping(keys, "randomize").items():
            where = f"randomize.{k}"
            try:
                check_key(str(k))
                dist = build(Distribution, numbers_in(d), where, SweepError)
                distribution(dist, where)
            except SweepError as exc:
                text = str(exc)   # check_key names the key, build and distribution the whole path
                raise ScenarioError(text if text.startswith(where) else f"randomize.{text}") from None
            self.keys[str(k)] = dist
        for k in self.sets:
            try:
                check_key(k)
            except SweepError as exc:
                raise ScenarioError(f"sets.{exc}") from None

    @property
    def random(self) -> bool:
        return bool(self.keys)

    def sample(self, rng: np.random.Generator) -> dict[str, Any]:
        """One episode's random values, drawn from ``rng`` in the spec's key order."""
        out = {}
        for k, d in self.keys.items():
            if d.uniform is not None:
                lo, hi = d.uniform
                out[k] = lo + (hi - lo) * float(rng.random())
            else:
                out[k] = d.choice[int(rng.integers(len(d.choice)))]
        return out

    def extremes(self) -> Iterator[dict[str, Any]]:
        """Each key at each end of its range (each choice), the others unset: checked when the env is made."""
        for k, d in self.keys.items():
            for v in (d.uniform if d.uniform is not None else d.choice):
                yield {k: v}

    def resolve(self, point: Mapping[str, Any]) -> tuple[Scenario, TestbedParams]:
        """The scenario and the twin's parameters of ``point`` (random values) over the fixed sets."""
        try:
            return resolve_point(self.base, {**self.sets, **point}, self.duration_s)
        except (ScenarioError, ParameterError, SweepError) as exc:
            where = ", ".join(f"{k}={v!r}" for k, v in point.items())
            raise ScenarioError(f"randomize ({where}): {exc}" if point else str(exc)) from None


def base_of(scenario: str | pathlib.Path) -> str:
    """A bundled scenario name as it is, a scenario file as its absolute path."""
    text = str(scenario)
    if text in bundled():
        return text
    path = pathlib.Path(text)
    return str(path.resolve()) if path.is_file() else text   # not a file: load_scenario says so


def _mapping(v: Any, name: str) -> Mapping[str, Any]:
    if v is None:
        return {}
    if not isinstance(v, Mapping):
        raise ScenarioError(f"{name} = {v!r}: must be a mapping of sweep keys to "
                            + ("values" if name == "sets" else "{uniform: [lo, hi]} or {choice: [...]}"))
    return v


class RobotRandomization(Randomization):
    """A robot environment's fixed ``sets`` and random ``keys`` (any robot but the testbed): each key a
    ``--set`` key of its scenario (``params.*`` a parameter override of the robot's file), drawn as the
    testbed's are; an episode's point is its scenario loaded with those ``--set`` values
    (:func:`pamtwin.robot.run.load_robot_scenario`, as a robot sweep's point is).  Names and values are
    checked when the environment is made, at every key's extremes."""

    def __init__(self, scenario: str | pathlib.Path, sets: Mapping[str, Any] | None = None,
                 keys: Mapping[str, Any] | None = None, duration_s: float | None = None):
        self.base = str(pathlib.Path(scenario).resolve()) if pathlib.Path(str(scenario)).is_file() else str(scenario)
        self.duration_s = duration_s
        self.sets = dict(numbers_in(dict(_mapping(sets, "sets"))))
        self.keys = {}
        for k, d in _mapping(keys, "randomize").items():
            where = f"randomize.{k}"
            try:
                dist = build(Distribution, numbers_in(d), where, SweepError)
                distribution(dist, where)
            except SweepError as exc:
                raise ScenarioError(str(exc)) from None
            self.keys[str(k)] = dist

    def resolve(self, point: Mapping[str, Any]):
        """The robot scenario of ``point`` (random values) over the fixed sets; its parameters are checked."""
        from pamtwin.robot.driver import scenario_setup
        from pamtwin.robot.run import load_robot_scenario
        sets = [f"{k}={set_text(v)}" for k, v in {**self.sets, **point}.items()]
        try:
            sc = load_robot_scenario(self.base, sets, self.duration_s)
            scenario_setup(sc)
            return sc
        except (ScenarioError, ParameterError) as exc:
            where = ", ".join(f"{k}={v!r}" for k, v in point.items())
            raise ScenarioError(f"randomize ({where}): {exc}" if point else str(exc)) from None
