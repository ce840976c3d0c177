"""Closed-loop scenarios: the cascade controller and its baselines acting on the twin.

The controller sees only what the hardware's would: the encoder angle and
the two pressure sensors (with optional noise and encoder quantization).
It holds its own *nominal* plant (:class:`controllers.NominalPlant`),
built from a parameter file and overrides of its own, so that robustness
studies can mismatch it against the twin's "true" parameters.

Scenario ``controller:`` keys (all optional): see :class:`ControllerSettings`.
The driver that runs the controller on the twin is
:class:`pamtwin.run.drivers.ClosedLoopDriver`.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any

from pamtwin.config import field
from pamtwin.errors import ScenarioError
from pamtwin.params import TestbedParams
from pamtwin.physics import mechanics
from pamtwin.physics.line import tube_volume_m3
from pamtwin.units import bar_gauge_to_pa_abs


@dataclasses.dataclass(frozen=True)
class Noise:
    angle_std_deg: float = field("deg", lo=0, default=0.0, doc="white noise on the measured angle")
    pressure_std_bar: float = field("bar", lo=0, default=0.0, doc="white noise on each measured pressure")
    encoder_counts_per_rev: int = field("-", lo=0, default=0, doc="0 = no quantization")
    seed: int = field("-", lo=0, default=0, doc="of the noise generator")


@dataclasses.dataclass(frozen=True)
class ControllerSettings:
    """Scenario ``controller:`` section (edge units: bar gauge, degrees)."""
    type: str = field(choices=("cascade", "pid-cascade", "valve-pid", "python"), default="cascade",
                      doc="python: a plug-in named by entry (pamtwin.run.plugins)")
    runtime: str = field(choices=("python", "native"), default="native",
                         doc="cascade: its step in C (the exported C, built at first use; pamtwin.run.native_cascade) "
                             "or in Python; by default native where it builds and gives the Python cascade's bits, "
                             "else python; other controller types run in Python")
    pm_bar: float = field("bar", lo=0.1, hi=9, default=4.0, doc="average pressure, gauge")
    gpc_horizon: int = field("-", lo=1, hi=2000, default=300, doc="also the preview length given to a python plug-in")
    gpc_lambda: float = field("-", lo=0, lo_open=True, default=0.09, doc="GPC control weighting")
    gpc_error_units: str = field(choices=("deg", "rad", "deg-as-rad"), default="rad",
                                 doc="units of the GPC's internal error (rad: the paper's design read consistently, "
                                     "B = Ts^2/2 (1 + z^-1) on the double integrator in rad; deg and deg-as-rad are "
                                     "departures, docs/experiments.md)")
    preview: bool = field(default=True, doc="GPC (or a python plug-in) sees the future reference")
    pressure_feedforward: bool = field(default=False, doc="feed dp_ref/dt forward in the pressure loops (a departure "
                                                            "from the paper, off by default)")
    valve_centre_compensation: bool = field(default=True, doc="invert the valve's datasheet opening curve after "
                                            "eq. (5) (a departure from the paper: the soft centre divides the "
                                            "pressure loops' gain at rest by up to 20; docs/experiments.md)")
    v_limit_rad_s2: float | None = field("rad/s^2", lo=0, lo_open=True, default=None, doc="clip of the GPC's acceleration")
    disk_center: float = field("rad/s", hi=0, default=-100.0, doc="H-infinity pole disk: centre")
    disk_radius: float = field("rad/s", lo=0, lo_open=True, default=15.0, doc="H-infinity pole disk: radius")
    kp: float | None = field(default=None, doc="PID gain (N m/rad, or V/rad for valve-pid)")
    ki: float | None = field(default=None, doc="PID gain (N m/(rad s), or V/(rad s)); default: the controller's")
    kd: float | None = field(default=None, doc="PID gain (N m s/rad, or V s/rad); default: the controller's")
    nominal_params_file: str | None = field(default=None, doc="default: the twin's parameter file")
    nominal: dict[str, Any] = field(default={}, doc="dotted overrides of the nominal parameters")
    nominal_payload_kg: float = field("kg", lo=0, default=1.5, doc="design payload of the computed torque")
    nominal_tube: bool = field(default=False, doc="the nominal volume includes the tube")
    noise: Noise = field(default=Noise(), doc="what the controller's sensors add")
    entry: Any = field(default=None, doc="python: 'package.module:Factory' (or module.py next to the scenario)")
    settings: dict[str, Any] = field(default={}, doc="python: keyword arguments of the factory")


def nominal_plant(p: TestbedParams, payload_kg: float = 0.0, include_tube: bool = False):
    """The controller's nominal model from a parameter set (eq. (5) polynomial valve)."""
    from controllers import NominalPlant
    a = p.arm
    lump = mechanics.lumped_arm(a.arm_mass_kg, a.arm_com_m, a.arm_inertia_kg_m2, a.pulley_mass_kg, a.pulley_radius_m,
                                payload_kg, a.payload_distance_m)
    tube = tube_volume_m3(p.line.tube_length_m, p.line.tube_inner_diameter_m) if include_tube else 0.0
    return NominalPlant(volume_coeffs=p.muscle.volume_coeffs, force_coeffs=p.muscle.force_coeffs,
                        valve_phi_coeffs=p.valve.phi_coeffs, valve_psi_coeffs=p.valve.psi_coeffs,
                        supply_pa=p.valve.supply_pa, pulley_radius_m=a.pulley_radius_m,
                        length_at_zero_m=a.length_at_zero_m, inertia_kg_m2=lump.hinge_inertia_kg_m2,
                        mass_kg=lump.mass_kg, com_distance_m=lump.com_distance_m, atmospheric_pa=p.gas.atmospheric_pa,
                        gas_constant_j_kg_k=p.gas.gas_constant_j_kg_k, temperature_k=p.gas.temperature_k,
                        gamma=p.gas.gamma, gravity_m_s2=a.gravity_m_s2, extra_volume_m3=tube,
                        # the datasheet's opening curve belongs to the ISO 6358 valve (the polynomial valve is eq. (5))
                        valve_curve_v=p.valve.opening_curve_v if p.valve.model == "iso6358" else (),
                        valve_curve_opening=p.valve.opening_curve if p.valve.model == "iso6358" else ())


@functools.lru_cache(maxsize=16)
def pressure_loop_synthesis(center: float, radius: float, dt: float):
    """The pressure loop's design, which depends only on the region and the period: one per process.

    The paper's disk (centre -100, radius 15 rad/s) at 1 ms ships with the package
    (:func:`controllers.pressure_loop.design_pressure_loop`), so a run with it imports no
    cvxpy; any other disk or period is synthesized here, once.
    """
    from controllers.pressure_loop import LMIRegion, design_pressure_loop
    return design_pressure_loop(region=LMIRegion.disk(center, radius), sample_time_s=dt)


def make_controller(cs: ControllerSettings, nominal, dt: float, atmospheric_pa: float, base_dir: str = "."):
    """Build the controller named by ``cs.type`` on ``nominal`` (a plug-in's module is looked for in ``base_dir``)."""
    from controllers import CascadeConfig, CascadeController, PIDCascade, PIDCascadeConfig, ValvePID, ValvePIDLaw
    pm = bar_gauge_to_pa_abs(cs.pm_bar, atmospheric_pa)
    if cs.type == "python":
        return python_controller(cs, nominal, dt, atmospheric_pa, base_dir)
    if cs.entry is not None or cs.settings:
        raise ScenarioError(f"controller.{'entry' if cs.entry is not None else 'settings'}: "
                            f"only for type 'python' (type is {cs.type!r})")
    if cs.type == "valve-pid":
        gains = {k: v for k, v in (("kp_v_rad", cs.kp), ("ki_v_rad_s", cs.ki), ("kd_v_s_rad", cs.kd)) if v is not None}
        return ValvePID(nominal, ValvePIDLaw(sample_time_s=dt, **gains))
    hinf = pressure_loop_synthesis(cs.disk_center, cs.disk_radius, dt)
    if cs.type == "pid-cascade":
        gains = {k: v for k, v in (("kp_nm_rad", cs.kp), ("ki_nm_rad_s", cs.ki), ("kd_nm_s_rad", cs.kd)) if v is not None}
        return PIDCascade(nominal, PIDCascadeConfig(sample_time_s=dt, pm_pa=pm, hinf_result=hinf,
                                                    pressure_feedforward=cs.pressure_feedforward,
                                                    valve_centre_compensation=cs.valve_centre_compensation, **gains))
    return CascadeController(nominal, CascadeConfig(
        sample_time_s=dt, pm_pa=pm, gpc_horizon=cs.gpc_horizon, gpc_lambda=cs.gpc_lambda,
        gpc_error_units=cs.gpc_error_units, gpc_preview=cs.preview, v_limit_rad_s2=cs.v_limit_rad_s2,
        hinf_result=hinf, pressure_feedforward=cs.pressure_feedforward,
        valve_centre_compensation=cs.valve_centre_compensation))


def python_controller(cs: ControllerSettings, nominal, dt: float, atmospheric_pa: float, base_dir: str = "."):
    """The plug-in named by ``cs.entry``, wrapped to run like a built-in controller."""
    from pamtwin.run.plugins import PluginContext, make_plugin
    if cs.entry is None:
        raise ScenarioError("controller.entry: required for type 'python' ('package.module:Factory')")
    pm = bar_gauge_to_pa_abs(cs.pm_bar, atmospheric_pa)

    def torque_loop():
        from controllers.cascade import TorqueLoop
        return TorqueLoop(nominal, pressure_loop_synthesis(cs.disk_center, cs.disk_radius, dt), pm, dt,
                          cs.pressure_feedforward, valve_centre_compensation=cs.valve_centre_compensation)
    ctx = PluginContext(dt_s=dt, nominal=nominal, pm_pa=pm, atmospheric_pa=atmospheric_pa, supply_pa=nominal.supply_pa)
    return make_plugin(cs.entry, cs.settings, base_dir, ctx, torque_loop)
