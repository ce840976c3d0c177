"""Typed, immutable testbed parameters, loaded and validated from YAML.

The file ``models/testbed/params/bench.yaml`` (installed as ``pamtwin/models/testbed/params/bench.yaml``) holds every physical number with its unit
and source.  ``load_params`` reads it (or another file of the same shape),
applies dotted overrides (``{"arm.payload_kg": 2.0}``) and returns a
:class:`TestbedParams`.  All values are SI; pressures are absolute.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Any, Mapping

import numpy as np

from pamtwin.config import build, field, load_yaml, set_dotted, to_plain
from pamtwin.errors import ParameterError
from pamtwin.resources import data_path

MODELS_DIR = data_path("models")
#: The testbed's robot folder (``models/testbed/``, described by its ``robot.yaml``: :mod:`pamtwin.robot`).
TESTBED_DIR = MODELS_DIR / "testbed"
DEFAULT_PARAMS = TESTBED_DIR / "params" / "bench.yaml"
#: The parameter profiles: ``bench`` (the default) is the testbed with the non-idealities of a real
#: bench, each number sourced or bounded; ``ideal`` is the twin without them (exact valve, muscles
#: without friction, rigid attachments, MuJoCo's joint friction, ideal sensors).
PROFILES = {"bench": DEFAULT_PARAMS, "ideal": TESTBED_DIR / "params" / "ideal.yaml"}


def profile_path(name: str) -> pathlib.Path:
    """The parameter file of a named profile (``bench`` or ``ideal``)."""
    if name not in PROFILES:
        raise ParameterError(f"--profile {name!r}: must be one of {', '.join(PROFILES)}")
    return PROFILES[name]


@dataclasses.dataclass(frozen=True)
class Gas:
    """Air and ambient conditions."""
    atmospheric_pa: float = field("Pa", lo=1e4, hi=2e5)
    temperature_k: float = field("K", lo=200, hi=400)
    gas_constant_j_kg_k: float = field("J/(kg K)", lo=1, lo_open=True, hi=1e4)
    gamma: float = field("-", lo=1.0, hi=1.67, doc="polytropic exponent")


@dataclasses.dataclass(frozen=True)
class Muscle:
    """The PAM law: volume eq. (4) and force eq. (6)."""
    rest_length_m: float = field("m", lo=0, lo_open=True, hi=5)
    min_length_m: float = field("m", lo=0, lo_open=True, hi=5)
    volume_coeffs: tuple[float, float, float, float] = field("m^3, s in m")
    force_coeffs: tuple[float, float, float, float, float, float] = field("N/Pa, s in m")
    # braid friction and force hysteresis (pamtwin.physics.friction): 0 = none (the ideal muscle)
    friction_n: float = field("N", lo=0, hi=1e3, default=0.0, zero_is_off=True, doc="Dahl limit at atmospheric pressure, f_0")
    friction_n_per_pa: float = field("N/Pa", lo=0, hi=1e-2, default=0.0, zero_is_off=True, doc="Dahl limit's growth with gauge pressure, f_1")
    friction_stiffness_n_m: float = field("N/m", lo=0, lo_open=True, hi=1e8, default=2.0e5,
                                          doc="Dahl slope after a reversal, k_h")
    damping_n_s_m: float = field("N s/m", lo=0, hi=1e5, default=0.0, zero_is_off=True, doc="viscous braid damping c_v on the length rate")
    # the twin's own force law (the controller keeps eq. (6), force_coeffs): eq6, or the fit to a measured map
    force_law: str = field(choices=("eq6", "map"), default="eq6",
                           doc="the twin's muscle force: eq6 (force_coeffs) or map ((p - p0) G(s) + H(s))")
    map_pressure_coeffs: tuple[float, ...] = field("N/Pa, s in m", default=(), doc="G(s) of the map law, ascending")
    map_offset_coeffs: tuple[float, ...] = field("N, s in m", default=(), doc="H(s) of the map law, ascending")


@dataclasses.dataclass(frozen=True)
class Valve:
    """The proportional valve: ISO 6358 model and the paper's polynomial fit, eq. (5)."""
    model: str = field(choices=("iso6358", "polynomial"))
    supply_pa: float = field("Pa", lo=1.2e5, hi=1.2e6)
    sonic_conductance_m3_s_pa: float = field("m^3/(s Pa)", lo=0, lo_open=True, hi=1e-3)
    critical_pressure_ratio: float = field("-", lo=0.0, hi=0.99)
    closed_voltage_v: float = field("V", lo=0, hi=10)
    max_voltage_v: float = field("V", lo=0, lo_open=True, hi=24)
    phi_coeffs: tuple[float, float, float, float, float, float] = field("kg/s, p in Pa")
    psi_coeffs: tuple[float, float, float, float, float, float] = field("kg/(s V), p in Pa")
    # non-idealities of the real valve (iso6358 model): 0 = off (the ideal valve)
    spool_bandwidth_hz: float = field("Hz", lo=0, hi=1000, default=0.0, zero_is_off=True,
                                      doc="-3 dB corner of the spool's 2nd-order lag; 0 = the spool follows at once")
    spool_damping_ratio: float = field("-", lo=0.1, hi=2.0, default=0.7071, doc="of the spool's 2nd-order lag")
    leak_conductance_m3_s_pa: float = field("m^3/(s Pa)", lo=0, hi=1e-6, default=0.0, zero_is_off=True,
                                            doc="ISO 6358 C of each metering edge's leak (centre leakage)")
    hysteresis_v: float = field("V", lo=0, hi=1, default=0.0, zero_is_off=True, doc="width of the spool's play against its set-point")
    opening_curve_v: tuple[float, ...] = field("V", default=(), doc="set-points of the measured flow curve (empty: linear opening)")
    opening_curve: tuple[float, ...] = field("-", default=(), doc="signed flow fraction at each of opening_curve_v (-1 exhaust .. 1 supply)")


@dataclasses.dataclass(frozen=True)
class Line:
    """Tube between each valve and its muscle; length 0 = valve mounted on the muscle.

    ``model``: ``two-node`` (default) gives the tube's valve end its own
    pressure state (half the tube volume) connected to the muscle (the other
    half) by isothermal pipe flow, laminar or turbulent; ``lumped`` adds the
    whole tube volume to the muscle and delays the valve command by L/c.
    ``pressure_sensor``: where the controller's pressure sensors sit
    (``valve`` end or ``muscle``); only meaningful with ``two-node``.
    """
    model: str = field(choices=("two-node", "lumped"))
    pressure_sensor: str = field(choices=("muscle", "valve"))
    tube_length_m: float = field("m", lo=0, hi=100)
    tube_inner_diameter_m: float = field("m", lo=0, lo_open=True, hi=0.05)
    sound_speed_m_s: float = field("m/s", lo=1, lo_open=True, hi=2000)
    air_viscosity_pa_s: float = field("Pa s", lo=0, lo_open=True, hi=1e-3)


@dataclasses.dataclass(frozen=True)
class Tendon:
    """The muscle's attachment and cable in series with it (pamtwin.physics.tendon); stiffness 0 = rigid."""
    stiffness_n_m: float = field("N/m", lo=0, hi=1e9, default=0.0, zero_is_off=True, doc="0 = rigid (the ideal attachment)")
    damping_n_s_m: float = field("N s/m", lo=0, hi=1e5, default=0.0, zero_is_off=True)


@dataclasses.dataclass(frozen=True)
class Sensors:
    """The pressure sensors' dynamics (their offsets are per muscle, ``muscles.NAME.pressure_offset_pa``)."""
    pressure_time_constant_s: float = field("s", lo=0, hi=0.1, default=0.0, zero_is_off=True, doc="first-order lag; 0 = none")


@dataclasses.dataclass(frozen=True)
class Arm:
    """Mechanics: pulley, arm link, payload and joint friction."""
    pulley_radius_m: float = field("m", lo=0, lo_open=True, hi=0.5)
    length_at_zero_m: float = field("m", lo=0, lo_open=True, hi=5)
    pulley_mass_kg: float = field("kg", lo=0, lo_open=True, hi=100)
    arm_mass_kg: float = field("kg", lo=0, lo_open=True, hi=100)
    arm_length_m: float = field("m", lo=0, lo_open=True, hi=5)
    arm_com_m: float = field("m", lo=0, hi=5)
    arm_inertia_kg_m2: float = field("kg m^2", lo=0, lo_open=True, hi=1e9,
                                     doc="about the hinge (a huge value holds the joint still, as a test rig would)")
    payload_kg: float = field("kg", lo=0, hi=50)
    payload_distance_m: float = field("m", lo=0, lo_open=True, hi=5)
    viscous_friction_nm_s_rad: float = field("N m s/rad", lo=0, hi=1e9, doc="a huge value holds the joint still")
    coulomb_friction_nm: float = field("N m", lo=0, hi=100)
    angle_limit_rad: float = field("rad", lo=0, lo_open=True, hi=1.5)
    gravity_m_s2: float = field("m/s^2", lo=0, hi=30, doc="9.81 on Earth; up to 30 (Jupiter 24.8)")
    friction_model: str = field(choices=("engine", "lugre"), default="engine",
                                doc="engine: MuJoCo's joint damping and frictionloss; lugre: pamtwin.physics.friction")
    stiction_nm: float = field("N m", lo=0, hi=100, default=0.0, doc="lugre: breakaway torque (>= coulomb_friction_nm)")
    stribeck_velocity_rad_s: float = field("rad/s", lo=0, lo_open=True, hi=100, default=0.01, doc="lugre: v_s")
    bristle_stiffness_nm_rad: float = field("N m/rad", lo=0, lo_open=True, hi=1e6, default=100.0, doc="lugre: sigma0")
    bristle_damping_nm_s_rad: float = field("N m s/rad", lo=0, hi=1e3, default=0.0, doc="lugre: sigma1")


@dataclasses.dataclass(frozen=True)
class Sim:
    """Integration settings."""
    physics_dt_s: float = field("s", lo=1e-6, hi=1e-2)
    control_dt_s: float = field("s", lo=1e-5, hi=0.1)
    integrator: str = field(choices=("euler", "rk4", "implicitfast"))
    kernel: str = field(choices=("python", "native"), default="native",
                        doc="the PAM physics inside MuJoCo's callbacks: python (the reference) or native "
                            "(the same laws in C, built at first use; python where it cannot be built)")


@dataclasses.dataclass(frozen=True)
class MuscleEntry:
    """Per-actuator settings; every PAM actuator of the model needs one (may be empty)."""
    length_offset_m: float = field("m", lo=-1, hi=1, default=0.0, doc="muscle length = actuator length - offset")
    tube_length_m: float | None = field("m", lo=0, hi=100, default=None, doc="overrides line.tube_length_m")
    pressure_offset_pa: float = field("Pa", lo=-1e5, hi=1e5, default=0.0, doc="added to its pressure sensor's reading")
    force_gain: float = field("-", lo=0.5, hi=1.5, default=1.0, doc="this muscle's force against the law (map law only)")
    force_length_offset_m: float = field("m", lo=-0.01, hi=0.01, default=0.0,
                                         doc="this muscle's law sits this much longer (map law only)")


@dataclasses.dataclass(frozen=True)
class TestbedParams:
    """Every physical number of the testbed (SI, absolute pressures)."""
    __test__ = False
    gas: Gas
    muscle: Muscle
    valve: Valve
    line: Line
    arm: Arm
    sim: Sim
    muscles: dict[str, MuscleEntry]
    tendon: Tendon = Tendon()
    sensors: Sensors = Sensors()

    def to_dict(self) -> dict:
        return to_plain(self)


def _check_opening_curve(v: Valve) -> None:
    cv, co = v.opening_curve_v, v.opening_curve
    if len(cv) != len(co):
        raise ParameterError(f"valve.opening_curve: {len(co)} values for {len(cv)} set-points in valve.opening_curve_v")
    if not cv:
        return
    if v.model != "iso6358":
        raise ParameterError("valve.opening_curve: only for valve.model iso6358 (the polynomial valve has its own law)")
    if len(cv) < 3 or any(b <= a for a, b in zip(cv, cv[1:])):
        raise ParameterError(f"valve.opening_curve_v = {list(cv)}: must be at least 3 increasing set-points")
    if abs(cv[0]) > 1e-12 or abs(cv[-1] - v.max_voltage_v) > 1e-12:
        raise ParameterError(f"valve.opening_curve_v = {list(cv)}: must run from 0 to valve.max_voltage_v = {v.max_voltage_v:g} V")
    if any(b < a for a, b in zip(co, co[1:])) or co[0] != -1.0 or co[-1] != 1.0:
        raise ParameterError(f"valve.opening_curve = {list(co)}: must rise from -1 to 1 (never falling)")
    closed = float(np.interp(v.closed_voltage_v, cv, co))
    if closed != 0.0:
        raise ParameterError(f"valve.opening_curve: opens {closed:g} at valve.closed_voltage_v = {v.closed_voltage_v:g} V; "
                             "the valve is closed there (0)")


def _check_force_law(p: TestbedParams) -> None:
    m = p.muscle
    if m.force_law == "map":
        if not (1 <= len(m.map_pressure_coeffs) <= 6 and 1 <= len(m.map_offset_coeffs) <= 3):
            raise ParameterError(f"muscle.map_pressure_coeffs / map_offset_coeffs: {len(m.map_pressure_coeffs)} and "
                                 f"{len(m.map_offset_coeffs)} values; the map law needs 1 to 6 and 1 to 3")
    else:
        for name, e in p.muscles.items():
            if e.force_gain != 1.0 or e.force_length_offset_m != 0.0:
                raise ParameterError(f"muscles.{name}.force_gain / force_length_offset_m: only with "
                                     "muscle.force_law = map (eq. (6) is the controller's own law)")


def _check_consistency(p: TestbedParams) -> None:
    _check_opening_curve(p.valve)
    _check_force_law(p)
    m, a = p.muscle, p.arm
    if m.min_length_m >= m.rest_length_m:
        raise ParameterError(f"muscle.min_length_m = {m.min_length_m}: must be < muscle.rest_length_m = {m.rest_length_m}")
    lo = a.length_at_zero_m - a.pulley_radius_m * a.angle_limit_rad
    hi = a.length_at_zero_m + a.pulley_radius_m * a.angle_limit_rad
    if lo < m.min_length_m or hi > m.rest_length_m * 1.02:
        raise ParameterError(
            f"arm.angle_limit_rad = {a.angle_limit_rad}: muscle lengths {lo:.4f}-{hi:.4f} m leave the muscle's "
            f"range [{m.min_length_m}, {m.rest_length_m}] m; reduce the limit or the pulley radius")
    _check_muscle_laws(p, lo, hi)
    if p.valve.supply_pa <= p.gas.atmospheric_pa:
        raise ParameterError(f"valve.supply_pa = {p.valve.supply_pa}: must be > gas.atmospheric_pa")
    if p.sim.control_dt_s < p.sim.physics_dt_s:
        raise ParameterError(f"sim.control_dt_s = {p.sim.control_dt_s}: must be >= sim.physics_dt_s = {p.sim.physics_dt_s}")
    n = p.sim.control_dt_s / p.sim.physics_dt_s
    if abs(n - round(n)) > 1e-9 * n:
        raise ParameterError(f"sim.control_dt_s = {p.sim.control_dt_s}: must be a whole multiple of sim.physics_dt_s")
    if not p.muscles:
        raise ParameterError("muscles: must name at least one PAM actuator")
    if p.tendon.stiffness_n_m > 0 and m.damping_n_s_m <= 0:
        raise ParameterError(f"tendon.stiffness_n_m = {p.tendon.stiffness_n_m}: an elastic attachment needs "
                             "muscle.damping_n_s_m > 0 (it sets the massless muscle's length rate, also when the "
                             "cable is slack)")
    if a.friction_model == "lugre" and a.stiction_nm < a.coulomb_friction_nm:
        raise ParameterError(f"arm.stiction_nm = {a.stiction_nm}: must be >= arm.coulomb_friction_nm = "
                             f"{a.coulomb_friction_nm} (breakaway is at least the running friction)")
    if a.friction_model == "lugre" and a.coulomb_friction_nm <= 0:
        raise ParameterError(f"arm.coulomb_friction_nm = {a.coulomb_friction_nm}: must be > 0 with "
                             "arm.friction_model lugre")
    if m.friction_n_per_pa > 0 and m.friction_n <= 0:
        raise ParameterError(f"muscle.friction_n = {m.friction_n}: must be > 0 when muscle.friction_n_per_pa > 0 "
                             "(the Dahl limit at atmospheric pressure)")


#: Muscle lengths at which the laws are checked, evenly over the range the arm reaches.
LAW_CHECK_POINTS = 65


def _check_muscle_laws(p: TestbedParams, lo: float, hi: float) -> None:
    """Volume (eq. 4) and force gain (eq. 6) must be positive and finite wherever the arm takes the muscles.

    A volume of zero or less makes the gas law (eq. 3) divide by zero; a force
    gain of zero or less leaves the cascade's pressure allocation without a
    solution.  Both are polynomials of degree <= 5, so a fine grid over the
    reachable lengths (each muscle's ``length_offset_m`` applied) decides it.
    """
    from pamtwin.physics.muscle import force_gain_m2, volume_m3
    m = p.muscle
    for name, entry in p.muscles.items():
        for k in range(LAW_CHECK_POINTS):
            s = lo + (hi - lo) * k / (LAW_CHECK_POINTS - 1) - entry.length_offset_m
            for key, law, value in (("volume_coeffs", "the volume V(s), eq. (4)", volume_m3(s, m.volume_coeffs)),
                                    ("force_coeffs", "the force gain F/(p - p0), eq. (6)",
                                     force_gain_m2(s, m.force_coeffs))):
                if not (value > 0 and math.isfinite(value)):
                    raise ParameterError(
                        f"muscle.{key} = {list(getattr(m, key))}: {law} must be > 0 over the lengths the arm "
                        f"reaches ({lo - entry.length_offset_m:.4f}-{hi - entry.length_offset_m:.4f} m for {name}); "
                        f"it is {value:.4g} at s = {s:.4f} m")


def load_params(path: str | pathlib.Path | None = None, overrides: Mapping[str, Any] | None = None) -> TestbedParams:
    """Load and validate a parameter file, applying dotted ``overrides``.

    Parameters
    ----------
    path : str or Path, optional. YAML file; default ``models/testbed/params/bench.yaml``.
    overrides : mapping, optional. ``{"arm.payload_kg": 1.0, ...}``, applied before validation.

    Raises
    ------
    ParameterError
        One line naming the field, the value and what is allowed.
    """
    raw = load_yaml(path or DEFAULT_PARAMS, ParameterError)
    if is_robot_file(raw):
        raise ParameterError(f"{path}: a robot's parameter file ({', '.join(k for k in ROBOT_FILE_KEYS if k in raw)} "
                             f"names the testbed profile it builds on); this takes the testbed's "
                             f"(models/testbed/params/*.yaml)")
    return params_from_dict(raw, overrides)


#: the keys that mark a robot's parameter file (``models/<robot>/params/*.yaml``: :mod:`pamtwin.robot.setup`,
#: the Delta's), never the testbed's
ROBOT_FILE_KEYS = ("physics_file", "delta_file", "base_file")


def is_robot_file(raw: Any) -> bool:
    """Whether a parameter file's contents (as read from YAML) are a robot's layout, not the testbed's."""
    return isinstance(raw, dict) and any(k in raw for k in ROBOT_FILE_KEYS)


def params_from_dict(raw: Any, overrides: Mapping[str, Any] | None = None) -> TestbedParams:
    """Validate a plain mapping (as read from YAML) into :class:`TestbedParams`."""
    if not isinstance(raw, dict):
        raise ParameterError(f"parameter file: must be a mapping, got {type(raw).__name__}")
    raw = _deepcopy(raw)
    for k, v in (overrides or {}).items():
        set_dotted(raw, k, v, ParameterError, TestbedParams)
    p = build(TestbedParams, raw, "", ParameterError)
    _check_consistency(p)
    return p


def with_overrides(p: TestbedParams, overrides: Mapping[str, Any]) -> TestbedParams:
    """A copy of ``p`` with dotted overrides applied (validated again)."""
    return params_from_dict(p.to_dict(), overrides)


def _deepcopy(x):
    if isinstance(x, dict):
        return {k: _deepcopy(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_deepcopy(v) for v in x]
    return x
