"""Delta scenarios: a YAML file with ``robot: delta`` (or a bundled name such as ``delta-pick-place``).

A Delta scenario names the plate trajectory (the Adept cycle, a circle, or a
hold), the payload, the controller (the per-axis cascade or the PID
baseline; or open-loop valve signals) and overrides of ``models/delta/params/ideal.yaml``.
Edge units as in the 1-DOF scenarios: bar gauge, degrees; lengths in m.
"""
from __future__ import annotations

import copy
import dataclasses
import pathlib
from typing import Any, Sequence

from pamtwin.config import build, field, file_fields, to_plain
from pamtwin.errors import ScenarioError



@dataclasses.dataclass(frozen=True)
class Trajectory:
    type: str = field(choices=("adept", "circle", "hold"), doc="the plate's path")
    cycle_time_s: float = field("s", lo=0.1, hi=60, default=1.0, doc="adept: one cycle, there and back")
    cycles: int = field("-", lo=1, hi=100, default=1, doc="adept: how many")
    across_m: float = field("m", lo=0, lo_open=True, hi=1, default=0.305, doc="adept: 305 mm")
    up_m: float = field("m", lo=0, lo_open=True, hi=0.2, default=0.025, doc="adept: 25 mm")
    direction_deg: float = field("deg", lo=-360, hi=360, default=0.0, doc="adept: of the across move in the base plane")
    dwell_s: float = field("s", lo=0, hi=5, default=0.035, doc="adept: at each end")
    vertical_share: float = field("-", lo=0.05, hi=0.45, default=0.25, doc="adept: of a move's time, each vertical segment")
    centre_m: tuple[float, float, float] = field("m", default=(0.0, 0.0, -0.36), doc="base frame; adept: of the pick/place line at the low level")
    radius_m: float = field("m", lo=0, lo_open=True, hi=0.5, default=0.1, doc="circle")
    period_s: float = field("s", lo=0.05, hi=60, default=1.0, doc="circle: one turn at full speed")
    turns: int = field("-", lo=1, hi=100, default=2, doc="circle")
    settle_s: float = field("s", lo=0, hi=10, default=0.3, doc="rest after the last move")
    hold_s: float = field("s", lo=0, hi=60, default=1.0, doc="hold: duration")


@dataclasses.dataclass(frozen=True)
class DeltaController:
    type: str = field(choices=("cascade", "pid-cascade"), default="cascade",
                      doc="the per-axis cascade (GPC, computed torque of the Delta, allocation, H-infinity) or "
                          "independent joint PID cascades")
    pm_bar: float = field("bar", lo=0.1, hi=9, default=2.5, doc="average pressure, gauge (2.5: the valves saturate less than at 3-4 on the fast cycles)")
    gpc_horizon: int = field("-", lo=1, hi=2000, default=100)
    gpc_lambda: float = field("-", lo=0, lo_open=True, default=1e-6,
                              doc="in rad; the testbed's 0.09 tracks the Adept cycle 10x worse (docs/delta.md)")
    v_limit_rad_s2: float | None = field("rad/s^2", lo=0, lo_open=True, default=None)
    computed_torque: bool = field(default=True, doc="cascade: the coupled Delta model (false: I_b v + gravity only)")
    preview: bool = field(default=True, doc="cascade: the GPC sees the future references")
    disk_center: float = field("rad/s", hi=0, default=-100.0, doc="H-infinity pole disk: centre")
    disk_radius: float = field("rad/s", lo=0, lo_open=True, default=15.0, doc="H-infinity pole disk: radius")
    # the baseline's gains: the highest tried that chatter the valves with neither payload on the 0.8 s cycle
    # (600/6000/12 is better at 0.5 kg but saturates the valves 70 % of the time at 0 kg; docs/delta.md)
    kp: float = field("N m/rad", lo=0, default=400.0, doc="pid-cascade")
    ki: float = field("N m/(rad s)", lo=0, default=4000.0, doc="pid-cascade")
    kd: float = field("N m s/rad", lo=0, default=6.0, doc="pid-cascade")
    nominal_payload_kg: float | None = field("kg", lo=0, hi=50, default=None, doc="cascade: default the true payload")
    elbow_share: float | None = field("-", lo=0, hi=1, default=None, doc="cascade: r of the lumped model; default the Delta's parameter file's")


@dataclasses.dataclass(frozen=True)
class DeltaInitial:
    pressures_bar_gauge: tuple[float, ...] = field("bar", default=(), doc="one per muscle; default: pm_bar on all six")


@dataclasses.dataclass(frozen=True)
class DeltaScenario:
    name: str = field()
    robot: str = field(choices=("delta",), doc="marks a Delta scenario")
    kind: str = field(choices=("open-loop", "closed-loop"), default="closed-loop")
    duration_s: float | None = field("s", lo=0, lo_open=True, hi=36000, default=None,
                                     doc="default: the trajectory's length")
    description: str = field(default="")
    payload_kg: float = field("kg", lo=0, hi=20, default=0.0, doc="at the plate")
    carry: bool = field(default=False, doc="adept: the payload is the part, picked up at the end of each pick's "
                                           "dwell and let go at the end of each place's (else held throughout)")
    trajectory: Trajectory = field(default=Trajectory(type="adept"))
    controller: DeltaController = field(default=DeltaController())
    valves: tuple[Any, ...] = field(default=(), doc="open loop: one signal (V) per muscle")
    initial: DeltaInitial = field(default=DeltaInitial())
    params: dict[str, Any] = field(default={}, doc="dotted overrides of the Delta's parameter file (mechanics.* or the twin's keys)")
    params_file: str | None = field(default=None, doc="default: models/delta/params/ideal.yaml")
    raw: dict = dataclasses.field(default_factory=dict, compare=False, repr=False, metadata={"internal": True})
    base_dir: str = field(default=".", internal=True)

    def resolved(self) -> dict:
        """The scenario as logged: every field with its value."""
        return {name: to_plain(getattr(self, name)) for name in file_fields(DeltaScenario)}


def bundled() -> dict[str, pathlib.Path]:
    """The bundled Delta scenarios: name -> file (its robot folder's)."""
    from pamtwin.robot import load_robot
    return load_robot("delta").bundled()


def load_delta_scenario(name_or_path: str | pathlib.Path, sets: Sequence[str] = (),
                        duration_s: float | None = None) -> DeltaScenario:
    """A bundled name or a file, with ``--set key=value`` overrides (as :func:`pamtwin.run.scenario.load_scenario`)."""
    from pamtwin.robot.scenario import read_scenario_file
    raw, path = read_scenario_file(name_or_path, bundled(), DeltaScenario, sets, duration_s)
    return delta_scenario_from_dict(raw, path.resolve().parent)


def delta_scenario_from_dict(raw: dict, base_dir: str | pathlib.Path = ".") -> DeltaScenario:
    raw = copy.deepcopy(raw)
    sc = build(DeltaScenario, raw, "", ScenarioError)
    from pamtwin.run.scenario import check_name
    check_name(sc.name)          # the default log is NAME.mcap in the current folder, as for the arm
    if sc.kind == "open-loop" and len(sc.valves) != 6:
        raise ScenarioError(f"valves: an open-loop Delta scenario needs 6 valve signals, got {len(sc.valves)}")
    if sc.initial.pressures_bar_gauge and len(sc.initial.pressures_bar_gauge) != 6:
        raise ScenarioError(f"initial.pressures_bar_gauge = {list(sc.initial.pressures_bar_gauge)}: needs 6 values")
    return dataclasses.replace(sc, raw=raw, base_dir=str(base_dir))
