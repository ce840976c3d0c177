"""Closed-loop scenarios: the cascade controller and its baselines acting on the twin.

The controller sees only what the hardware's would: the encoder angle and
the two pressure sensors (with optional noise and encoder quantization).
It holds its own *nominal* plant (:class:`controllers.NominalPlant`),
built from a parameter file and overrides of its own, so that robustness
studies can mismatch it against the twin's "true" parameters.

Scenario ``controller:`` keys (all optional): see :class:`ControllerSettings`.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import pathlib
import time
from typing import Any

import numpy as np

from pamtwin.config import build, field
from pamtwin.errors import ScenarioError
from pamtwin.params import TestbedParams, load_params, with_overrides
from pamtwin.run.signals import build_signal
from pamtwin.twin.core import tube_volume_m3
from pamtwin.units import bar_gauge_to_pa_abs, bar_to_pa, deg_to_rad, pa_abs_to_bar_gauge


@dataclasses.dataclass(frozen=True)
class Noise:
    angle_std_deg: float = field("deg", lo=0, default=0.0)
    pressure_std_bar: float = field("bar", lo=0, default=0.0)
    encoder_counts_per_rev: int = field("-", lo=0, default=0, doc="0 = no quantization")
    seed: int = field("-", lo=0, default=0)


@dataclasses.dataclass(frozen=True)
class ControllerSettings:
    """Scenario ``controller:`` section (edge units: bar gauge, degrees)."""
    type: str = field(choices=("cascade", "pid-cascade", "valve-pid"), default="cascade")
    pm_bar: float = field("bar", lo=0.1, hi=9, default=4.0, doc="average pressure, gauge")
    gpc_horizon: int = field("-", lo=1, hi=2000, default=300)
    gpc_lambda: float = field("-", lo=0, lo_open=True, default=0.09)
    gpc_error_units: str = field(choices=("deg", "rad"), default="rad")
    preview: bool = field(default=True, doc="GPC sees the future reference")
    pressure_feedforward: bool = field(default=True, doc="feed dp_ref/dt forward in the pressure loops")
    v_limit_rad_s2: float | None = field("rad/s^2", lo=0, lo_open=True, default=None)
    disk_center: float = field("rad/s", hi=0, default=-100.0)
    disk_radius: float = field("rad/s", lo=0, lo_open=True, default=15.0)
    kp: float | None = field(default=None, doc="PID gain (N m/rad, or V/rad for valve-pid)")
    ki: float | None = field(default=None)
    kd: float | None = field(default=None)
    nominal_params_file: str | None = field(default=None, doc="default: the twin's parameter file")
    nominal: dict[str, Any] = field(default={}, doc="dotted overrides of the nominal parameters")
    nominal_payload_kg: float = field("kg", lo=0, default=2.0, doc="design payload of the computed torque")
    nominal_tube: bool = field(default=False, doc="the nominal volume includes the tube")
    noise: Noise = field(default=Noise())


def nominal_plant(p: TestbedParams, payload_kg: float = 0.0, include_tube: bool = False):
    """The controller's nominal model from a parameter set (eq. (5) polynomial valve)."""
    from controllers import NominalPlant
    a = p.arm
    m_link = a.arm_mass_kg + a.pulley_mass_kg + payload_kg
    moment = a.arm_mass_kg * a.arm_com_m + payload_kg * a.payload_distance_m
    inertia = a.arm_inertia_kg_m2 + 0.5 * a.pulley_mass_kg * a.pulley_radius_m ** 2 + payload_kg * a.payload_distance_m ** 2
    tube = tube_volume_m3(p.line.tube_length_m, p.line.tube_inner_diameter_m) if include_tube else 0.0
    return NominalPlant(volume_coeffs=p.muscle.volume_coeffs, force_coeffs=p.muscle.force_coeffs,
                        valve_phi_coeffs=p.valve.phi_coeffs, valve_psi_coeffs=p.valve.psi_coeffs,
                        supply_pa=p.valve.supply_pa, pulley_radius_m=a.pulley_radius_m,
                        length_at_zero_m=a.length_at_zero_m, inertia_kg_m2=inertia, mass_kg=m_link,
                        com_distance_m=moment / m_link, atmospheric_pa=p.gas.atmospheric_pa,
                        gas_constant_j_kg_k=p.gas.gas_constant_j_kg_k, temperature_k=p.gas.temperature_k,
                        gamma=p.gas.gamma, gravity_m_s2=a.gravity_m_s2, extra_volume_m3=tube)


@functools.lru_cache(maxsize=16)
def _hinf(center: float, radius: float, dt: float):
    """The pressure-loop synthesis depends only on the region and the period: solve it once per process."""
    from controllers import LMIRegion, synthesize_hinf
    return synthesize_hinf(region=LMIRegion.disk(center, radius), sample_time_s=dt)


def make_controller(cs: ControllerSettings, nominal, dt: float, atmospheric_pa: float):
    """Build the controller named by ``cs.type`` on ``nominal``."""
    from controllers import CascadeConfig, CascadeController, PIDCascade, PIDCascadeConfig, ValvePID, ValvePIDLaw
    pm = bar_gauge_to_pa_abs(cs.pm_bar, atmospheric_pa)
    if cs.type == "valve-pid":
        gains = {k: v for k, v in (("kp_v_rad", cs.kp), ("ki_v_rad_s", cs.ki), ("kd_v_s_rad", cs.kd)) if v is not None}
        return ValvePID(nominal, ValvePIDLaw(sample_time_s=dt, **gains))
    hinf = _hinf(cs.disk_center, cs.disk_radius, dt)
    if cs.type == "pid-cascade":
        gains = {k: v for k, v in (("kp_nm_rad", cs.kp), ("ki_nm_rad_s", cs.ki), ("kd_nm_s_rad", cs.kd)) if v is not None}
        return PIDCascade(nominal, PIDCascadeConfig(sample_time_s=dt, pm_pa=pm, hinf_result=hinf,
                                                    pressure_feedforward=cs.pressure_feedforward, **gains))
    return CascadeController(nominal, CascadeConfig(
        sample_time_s=dt, pm_pa=pm, gpc_horizon=cs.gpc_horizon, gpc_lambda=cs.gpc_lambda,
        gpc_error_units=cs.gpc_error_units, gpc_preview=cs.preview, v_limit_rad_s2=cs.v_limit_rad_s2,
        hinf_result=hinf, pressure_feedforward=cs.pressure_feedforward))


class ClosedLoopDriver:
    """Runs a controller from the twin's sensors; returns commands for the runner."""

    def __init__(self, sc, twin, params: TestbedParams):
        if twin.n_muscles != 2:
            raise ScenarioError(f"controller: the cascade drives two antagonistic muscles; the model has {twin.n_muscles}")
        self.cs = build(ControllerSettings, sc.controller, "controller", ScenarioError)
        base = pathlib.Path(sc.base_dir)
        from pamtwin.run.scenario import _flatten
        overrides: dict[str, Any] = {}
        _flatten(self.cs.nominal, "", overrides)   # nested mappings from --set become dotted keys
        if self.cs.nominal_params_file:
            nom_p = load_params(base / self.cs.nominal_params_file, overrides)
        else:
            nom_p = with_overrides(params, overrides) if overrides else params
        self.nominal = nominal_plant(nom_p, self.cs.nominal_payload_kg, self.cs.nominal_tube)
        self.dt = params.sim.control_dt_s
        supply_bar = pa_abs_to_bar_gauge(params.valve.supply_pa, params.gas.atmospheric_pa)
        if not 0.2 <= self.cs.pm_bar <= supply_bar - 0.2:
            raise ScenarioError(f"controller.pm_bar = {self.cs.pm_bar}: must lie between 0.2 bar and the supply less "
                                f"0.2 bar ({supply_bar - 0.2:.2f} bar gauge), so both muscles can move around it")
        from controllers import ControllerConfigError, SynthesisInfeasible
        try:
            self.ctrl = make_controller(self.cs, self.nominal, self.dt, params.gas.atmospheric_pa)
        except (ControllerConfigError, SynthesisInfeasible) as exc:
            raise ScenarioError(f"controller: {exc}") from None
        ref = build_signal(sc.reference, "reference", base)
        if isinstance(ref, tuple):
            raise ScenarioError("reference.type = 'mirror': not allowed for a reference")
        self.horizon = self.cs.gpc_horizon if (self.cs.type == "cascade" and self.cs.preview) else 0
        n = int(math.floor(sc.duration_s / self.dt + 1e-9)) + self.horizon + 2
        # the whole reference, precomputed: preview is a slice, not N function calls per step
        self.ref_rad = np.array([deg_to_rad(ref(k * self.dt)) for k in range(n)])
        self.ref_list = self.ref_rad.tolist()   # floats for the per-step lookup, the array for preview slices
        nz = self.cs.noise
        self.rng = np.random.default_rng(nz.seed)
        self.angle_std = deg_to_rad(nz.angle_std_deg)
        self.p_std = bar_to_pa(nz.pressure_std_bar)
        self.quantum = 2 * math.pi / nz.encoder_counts_per_rev if nz.encoder_counts_per_rev else 0.0
        self.k = 0
        self.ctrl_time_s = 0.0   # wall time spent in the controller's step, for the run summary
        self.ctrl_steps = 0
        self.sensor_at_valve = params.line.pressure_sensor == "valve"

    def measure(self, twin) -> tuple[float, float, float]:
        angle = twin.angle_rad
        p1, p2 = twin.valve_end_pressures_pa() if self.sensor_at_valve else twin.pressures_pa()
        if self.angle_std:
            angle += self.angle_std * self.rng.standard_normal()
        if self.quantum:
            angle = self.quantum * math.floor(angle / self.quantum + 0.5)
        if self.p_std:
            p1 += self.p_std * self.rng.standard_normal()
            p2 += self.p_std * self.rng.standard_normal()
        return angle, p1, p2

    def reset(self, twin) -> None:
        angle, p1, p2 = self.measure(twin)
        self.ctrl.reset(angle, p1, p2)
        self.k = 0

    def __call__(self, t: float, twin) -> dict:
        k = int(round(t / self.dt))
        angle, p1, p2 = self.measure(twin)
        ref = self.ref_list[k]
        future = self.ref_rad[k + 1:k + 1 + self.horizon] if self.horizon else None
        t0 = time.perf_counter()
        out = self.ctrl.step(t, ref, angle, p1, p2, future)
        self.ctrl_time_s += time.perf_counter() - t0
        self.ctrl_steps += 1
        cmd = {"u_v": [out.u1_v, out.u2_v], "angle_ref_rad": ref}
        if math.isfinite(out.p1_ref_pa):
            cmd["p_ref_pa"] = [out.p1_ref_pa, out.p2_ref_pa]
        if math.isfinite(out.tau_ref_nm):
            cmd["tau_ref_nm"] = out.tau_ref_nm
        return cmd
