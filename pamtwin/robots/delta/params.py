"""The Delta's parameter file ``models/delta/params/ideal.yaml``: geometry, masses, axes, and the PAM physics.

It is a robot's parameter file (:mod:`pamtwin.robot.setup`): it names the
parameter file whose pneumatic sections (gas, muscle, valve, line, sim) it
shares (``physics_file``: the testbed's), so the muscles and valves are the
very same physics as the 1-DOF testbed; it adds ``arm`` values for one axis's
pulley (the checks of :func:`pamtwin.params.params_from_dict` use them), one
entry per muscle under ``muscles`` and the ``mechanics`` section read into
:class:`DeltaParams`.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Any, Mapping

from pamtwin.config import build, field
from pamtwin.errors import ParameterError
from pamtwin.params import MODELS_DIR, TestbedParams
from pamtwin.robots.delta.kinematics import DeltaGeometry

DELTA_DIR = MODELS_DIR / "delta"     # the Delta's robot folder (its robot.yaml: pamtwin.robot)
DELTA_PARAMS = DELTA_DIR / "params" / "ideal.yaml"
DELTA_MODEL = DELTA_DIR / "scene.xml"
DELTA_ROBOT = DELTA_DIR / "delta.xml"
AXES = ("axis_1", "axis_2", "axis_3")
#: the two muscles of an axis: ``a`` shortens as the joint angle grows (the testbed's muscle 1), ``b`` lengthens
SIDES = ("a", "b")


def muscle_names() -> tuple[str, ...]:
    """The six PAM actuators in model order: ``axis_1_a, axis_1_b, axis_2_a, ...``."""
    return tuple(f"{ax}_{s}" for ax in AXES for s in SIDES)


@dataclasses.dataclass(frozen=True)
class Geometry:
    base_radius_m: float = field("m", lo=0, lo_open=True, hi=2, doc="base centre to a motor axis, R")
    plate_radius_m: float = field("m", lo=0, hi=1, doc="plate centre to a forearm's lower bar, r")
    upper_arm_m: float = field("m", lo=0, lo_open=True, hi=2, doc="motor axis to elbow, L_A")
    forearm_m: float = field("m", lo=0, lo_open=True, hi=3, doc="elbow to plate, L_B")
    rod_spacing_m: float = field("m", lo=0, lo_open=True, hi=0.5, doc="distance of a parallelogram's two rods")
    base_height_m: float = field("m", lo=0, lo_open=True, hi=5, doc="the base above the floor")


@dataclasses.dataclass(frozen=True)
class Masses:
    upper_arm_kg: float = field("kg", lo=0, lo_open=True, hi=100, doc="uniform rod, motor axis to elbow")
    elbow_kg: float = field("kg", lo=0, hi=100, doc="upper bar of the parallelogram, a point at the elbow")
    forearm_rod_kg: float = field("kg", lo=0, lo_open=True, hi=100, doc="each of the six rods, uniform")
    plate_kg: float = field("kg", lo=0, lo_open=True, hi=100, doc="travelling plate")
    pulley_kg: float = field("kg", lo=0, lo_open=True, hi=100, doc="each axis's pulley, solid disc")


@dataclasses.dataclass(frozen=True)
class Axis:
    azimuth_deg: float = field("deg", lo=-360, hi=360, doc="of the motor axis about the base centre")
    pulley_radius_m: float = field("m", lo=0, lo_open=True, hi=0.5)
    mid_angle_rad: float = field("rad", lo=-1.5, hi=1.5, doc="joint angle at which both muscles have length_at_zero_m")
    angle_limit_rad: float = field("rad", lo=0, lo_open=True, hi=1.5, doc="stops at mid_angle +/- this")
    viscous_friction_nm_s_rad: float = field("N m s/rad", lo=0, hi=100, default=0.0)
    coulomb_friction_nm: float = field("N m", lo=0, hi=100, default=0.0)


@dataclasses.dataclass(frozen=True)
class Lumped:
    elbow_share: float = field("-", lo=0, hi=1, doc="r: the share of a forearm pair's mass lumped at the elbow")


@dataclasses.dataclass(frozen=True)
class Constraint:
    timeconst_s: float = field("s", lo=0, lo_open=True, hi=1, doc="solref of the forearms' connect equalities")
    dampratio: float = field("-", lo=0, lo_open=True, hi=10)
    impedance: float = field("-", lo=0, lo_open=True, hi=0.9999, doc="solimp d0 = dwidth")


@dataclasses.dataclass(frozen=True)
class DeltaParams:
    geometry: Geometry
    masses: Masses
    axes: dict[str, Axis]
    lumped: Lumped
    constraint: Constraint

    def kinematics(self) -> DeltaGeometry:
        g = self.geometry
        return DeltaGeometry(g.base_radius_m, g.plate_radius_m, g.upper_arm_m, g.forearm_m,
                             tuple(math.radians(self.axes[a].azimuth_deg) for a in AXES))

    def axis(self, k: int) -> Axis:
        return self.axes[AXES[k]]


@dataclasses.dataclass(frozen=True)
class DeltaSetup:
    """What a Delta twin is built from: the twin's parameters (PAM physics) and the Delta's."""
    params: TestbedParams
    delta: DeltaParams
    path: pathlib.Path

    @property
    def mechanics(self) -> DeltaParams:
        """The robot's own section, as a robot's setup names it."""
        return self.delta

    @property
    def spec(self):
        """The Delta's description (``models/delta/robot.yaml``), as a robot's setup names it."""
        from pamtwin.robot import load_robot
        return load_robot("delta")


def load_delta(path: str | pathlib.Path | None = None, overrides: Mapping[str, Any] | None = None) -> DeltaSetup:
    """Read the Delta's parameter file (default the shipped one) with dotted ``overrides``
    (``mechanics.masses.plate_kg`` for the Delta, any other key for the twin's parameters): a robot's
    parameter file (:func:`pamtwin.robot.setup.load_setup`) whose ``mechanics`` are :class:`DeltaParams`."""
    from pamtwin.robot import load_robot
    from pamtwin.robot.setup import load_setup
    setup = load_setup(load_robot("delta"), path or DELTA_PARAMS, overrides)
    delta = build(DeltaParams, dict(setup.mechanics), "mechanics", ParameterError)
    if set(delta.axes) != set(AXES):
        raise ParameterError(f"mechanics.axes: must name {', '.join(AXES)}; got {', '.join(delta.axes) or 'none'}")
    _check_axes(setup.params, delta)
    return DeltaSetup(setup.params, delta, setup.path)


def _check_axes(p: TestbedParams, d: DeltaParams) -> None:
    """Each axis keeps its muscles inside their range over its stops, as the testbed's check does for one."""
    m = p.muscle
    for name in AXES:
        ax = d.axes[name]
        lo = p.arm.length_at_zero_m - ax.pulley_radius_m * ax.angle_limit_rad
        hi = p.arm.length_at_zero_m + ax.pulley_radius_m * ax.angle_limit_rad
        if lo < m.min_length_m or hi > m.rest_length_m * 1.02:
            raise ParameterError(
                f"mechanics.axes.{name}.angle_limit_rad = {ax.angle_limit_rad}: muscle lengths {lo:.4f}-{hi:.4f} m leave "
                f"the muscle's range [{m.min_length_m}, {m.rest_length_m}] m")
