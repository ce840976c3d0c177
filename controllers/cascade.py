"""Cascade position/torque controllers of the two-muscle arm (1 kHz).

Notes
-----
:class:`CascadeController` is the strategy of Chikh et al. (2010), Fig. 6:

1. GPC position loop (eqs. 25-36) on the double integrator -> ``v`` (rad/s^2);
2. computed torque (eq. 39) ``tau = I v + M g d cos(alpha)``;
3. torque-to-pressure allocation (eqs. 41-43, corrected; see
   :mod:`controllers.allocation`) at the average pressure ``pm``;
4. two discrete H-infinity pressure loops (eqs. 10-24, 37) -> desired
   pressure rates ``v1, v2`` (Pa/s);
5. feedback linearization (eq. 8) and inverse valve (eq. 5) -> ``u1, u2``
   (V, saturated to 0..10 V).

Muscle lengths come from the measured angle through the nominal geometry
``s1 = L0 - R alpha``, ``s2 = L0 + R alpha``; their rates from the angle
rate ``omega``, estimated by a backward difference passed through a
first-order low-pass (cut-off ``rate_filter_hz``, exact discretisation
``omega_k = omega_{k-1} + a (dalpha_k / Ts - omega_{k-1})``,
``a = 1 - exp(-2 pi fc Ts)``).  The estimate is only used in the ``sdot``
compensation term of eq. (8).

:class:`PIDCascade` replaces the GPC + computed torque by a PID position
loop that outputs a torque (optionally plus the gravity torque) and keeps
the allocation and pressure loops.  :class:`ValvePID` is a plain PID driving
the valves differentially.

Valve saturation: with a small valve (e.g. :meth:`NominalPlant.example`,
1e-3 kg/s at 10 V) a 10 deg step saturates the valves for ~0.35 s; the GPC,
which has an integrator on ``v`` and does not know about the saturation,
then overshoots (~7 deg on the pure-Python nominal plant of the tests).
``CascadeConfig.v_limit_rad_s2`` (e.g. 100 rad/s^2) clips ``v`` inside the
GPC so that its increment history stays consistent; it cuts that overshoot
below 1 deg.  The default is ``None`` (the paper's unconstrained GPC).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple


from .allocation import TorqueAllocator
from .computed_torque import computed_torque_nm
from .errors import config_error
from .gpc import GPC
from .linearization import FeedbackLinearization
from .nominal import NominalPlant
from .pid import PID, ValvePIDLaw
from .pressure_loop import HinfResult, LMIRegion, PressureLoop
from .pressure_loop import design_pressure_loop as synthesize_hinf  # the shipped design, else a synthesis

__all__ = [
    "LoopBreak",
    "CascadeConfig",
    "CascadeOutput",
    "AngleRateFilter",
    "TorqueLoop",
    "CascadeController",
    "PIDCascadeConfig",
    "PIDCascade",
    "ValvePID",
]

_ATM = 101325.0


class CascadeOutput(NamedTuple):
    """Outputs of one controller sample (an immutable named tuple: cheap at 1 kHz).

    Attributes
    ----------
    u1_v, u2_v : float
        Valve voltages, V.
    p1_ref_pa, p2_ref_pa : float
        Absolute pressure references, Pa (NaN for :class:`ValvePID`).
    tau_ref_nm : float
        Torque reference, N m (NaN for :class:`ValvePID`).
    v : float
        Outer-loop acceleration command, rad/s^2 (NaN where not defined).
    v1_pa_s, v2_pa_s : float
        Desired pressure rates from the pressure loops, Pa/s.
    angle_rate_rad_s : float
        Filtered angle-rate estimate, rad/s.
    allocation_mode : str
        Saturation mode of the allocator.
    """

    u1_v: float
    u2_v: float
    p1_ref_pa: float
    p2_ref_pa: float
    tau_ref_nm: float
    v: float
    v1_pa_s: float = math.nan
    v2_pa_s: float = math.nan
    angle_rate_rad_s: float = math.nan
    allocation_mode: str = ""

    def as_dict(self) -> dict:
        """Return the fields as a plain dict."""
        return dict(self._asdict())


class LoopBreak:
    """An excitation added where a loop of the cascade is broken, and both sides recorded.

    The loop-analysis tool (:mod:`pamtwin.analysis.margins`) measures a loop
    by the classic break: the controller's output ``c`` at the break point is
    replaced by ``u = c + d(k)`` and both are recorded; the loop's frequency
    response is then ``L = -C / U``.  Points:

    ``position``
        the GPC's acceleration command ``v`` (rad/s^2), before the computed torque;
    ``torque``
        the torque reference ``tau`` (N m), before the allocation;
    ``pressure_1``, ``pressure_2``
        a pressure loop's desired pressure rate ``v_i`` (Pa/s), before the
        feedback linearization.

    Parameters
    ----------
    point : str
        One of :attr:`POINTS`.
    excitation : sequence of float
        ``d(k)`` per control period from the first call on (0 after its end).
    """

    POINTS = ("position", "torque", "pressure_1", "pressure_2")

    def __init__(self, point: str, excitation) -> None:
        if point not in self.POINTS:
            raise config_error("point", point, "one of " + ", ".join(self.POINTS))
        self.point = point
        self.excitation = [float(x) for x in excitation]
        self.controller_out: list[float] = []
        self.applied: list[float] = []

    def apply(self, c: float) -> float:
        """Return ``c + d(k)`` for the next ``k`` and record both."""
        k = len(self.applied)
        u = c + (self.excitation[k] if k < len(self.excitation) else 0.0)
        self.controller_out.append(c)
        self.applied.append(u)
        return u


class AngleRateFilter:
    """Filtered backward difference of the angle (rad/s).

    Parameters
    ----------
    sample_time_s : float
        Period, s.
    cutoff_hz : float
        First-order low-pass cut-off, Hz.
    """

    def __init__(self, sample_time_s: float, cutoff_hz: float) -> None:
        if not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
            raise config_error("rate_filter_hz", cutoff_hz, "a finite number > 0")
        self.sample_time_s = sample_time_s
        self.a = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * sample_time_s)
        self.reset(0.0)

    def reset(self, angle_rad: float, rate_rad_s: float = 0.0) -> None:
        """Restart at ``angle_rad`` with rate ``rate_rad_s``."""
        self._prev = float(angle_rad)
        self.rate = float(rate_rad_s)

    def step(self, angle_rad: float) -> float:
        """Update with a new angle sample; return the rate estimate, rad/s."""
        raw = (angle_rad - self._prev) / self.sample_time_s
        self._prev = float(angle_rad)
        self.rate += self.a * (raw - self.rate)
        return self.rate


@dataclass(frozen=True)
class TorqueLoopSettings:
    """Settings shared by the controllers that drive the torque loop (see :class:`CascadeConfig`)."""

    sample_time_s: float = 1e-3
    pm_pa: float = _ATM + 4.0e5
    region: LMIRegion | None = None
    hinf_result: HinfResult | None = field(default=None, repr=False)
    pressure_feedforward: bool = True
    valve_centre_compensation: bool = False
    rate_filter_hz: float = 50.0
    p_min_pa: float | None = None
    p_max_pa: float | None = None
    u_min_v: float = 0.0
    u_max_v: float = 10.0


@dataclass(frozen=True)
class CascadeConfig(TorqueLoopSettings):
    """Configuration of :class:`CascadeController`.

    Parameters
    ----------
    sample_time_s : float
        Control period, s (1 ms).
    pm_pa : float
        Absolute average pressure, Pa (4 bar gauge + atmosphere).
    gpc_horizon : int
        GPC horizon ``N = N2 = Nu`` (100 here; in 'rad' stable for N >= 121,
        in 'deg' for N >= 31, see :mod:`controllers.gpc_stability`).  These
        are the library object's defaults, kept for its tests and users; the
        twin's closed loop (``pamtwin.run.closed_loop.ControllerSettings``)
        runs the paper's design read consistently: 'rad', N = 300, no
        pressure feedforward.
    gpc_lambda : float
        GPC control weighting (0.09).
    gpc_error_units : {'deg', 'rad', 'deg-as-rad'}
        GPC internal units (docs/experiments.md: 'rad' is the paper's design
        read consistently, the twin's default).
    gpc_preview : bool
        Use the future reference when provided.
    v_limit_rad_s2 : float or None
        Optional clip of the GPC output, rad/s^2.
    region : LMIRegion or None
        H-infinity pole region (None: the paper's disk, centre -100, radius 15).
    hinf_result : HinfResult or None
        Pre-computed synthesis (skips the LMI solve).
    pressure_feedforward : bool
        Add ``dp_ref/dt`` (backward difference) in the pressure loops (a
        departure from the paper, off in the twin's closed loop).
    valve_centre_compensation : bool
        Invert the nominal valve's datasheet opening curve after eq. (5)
        (:mod:`controllers.linearization`; a departure from the paper).
    rate_filter_hz : float
        Cut-off of the angle-rate filter, Hz.
    p_min_pa, p_max_pa : float or None
        Allocation limits (default ``p0 + 0.1 bar`` .. ``supply - 0.1 bar``).
    u_min_v, u_max_v : float
        Valve voltage limits.
    """

    gpc_horizon: int = 100
    gpc_lambda: float = 0.09
    gpc_error_units: str = "deg"
    gpc_preview: bool = True
    v_limit_rad_s2: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sample_time_s) and self.sample_time_s > 0):
            raise config_error("sample_time_s", self.sample_time_s, "a finite number > 0")
        if self.gpc_error_units not in ("deg", "rad", "deg-as-rad"):
            raise config_error("gpc_error_units", self.gpc_error_units, "'deg', 'rad' or 'deg-as-rad'")


class TorqueLoop:
    """Allocation + two H-infinity pressure loops + feedback linearization.

    Parameters
    ----------
    nominal : NominalPlant
        Nominal model.
    hinf : HinfResult
        Pressure-loop controller (same for both muscles).
    pm_pa : float
        Absolute average pressure, Pa.
    sample_time_s : float
        Period, s (must match ``hinf.sample_time_s``).
    pressure_feedforward : bool
        Reference-derivative feedforward in the pressure loops.
    valve_centre_compensation : bool
        Invert the nominal valve's opening curve (:class:`FeedbackLinearization`).
    p_min_pa, p_max_pa : float or None
        Allocation limits, Pa.
    u_min_v, u_max_v : float
        Valve limits, V.
    """

    def __init__(self, nominal: NominalPlant, hinf: HinfResult, pm_pa: float, sample_time_s: float,
                 pressure_feedforward: bool = True, p_min_pa=None, p_max_pa=None,
                 u_min_v: float = 0.0, u_max_v: float = 10.0, valve_centre_compensation: bool = False) -> None:
        if abs(hinf.sample_time_s - sample_time_s) > 1e-12:
            raise config_error("hinf_result.sample_time_s", hinf.sample_time_s,
                               f"equal to sample_time_s={sample_time_s}")
        self.nominal = nominal
        self.allocator = TorqueAllocator(nominal, pm_pa, p_min_pa, p_max_pa)
        self.loop1 = PressureLoop(hinf, feedforward=pressure_feedforward)
        self.loop2 = PressureLoop(hinf, feedforward=pressure_feedforward)
        self.fl = FeedbackLinearization(nominal, u_min_v, u_max_v, centre_compensation=valve_centre_compensation)
        self.loop_break: LoopBreak | None = None   # set by the loop-analysis tool only

    def reset(self) -> None:
        """Reset both pressure loops."""
        self.loop1.reset()
        self.loop2.reset()

    def step(self, tau_nm: float, angle_rad: float, angle_rate_rad_s: float, p1_pa: float, p2_pa: float):
        """Return ``(allocation, v1, v2, u1, u2)`` for torque ``tau_nm`` (N m)."""
        s1, s2 = self.nominal.muscle_lengths_m(angle_rad)
        alloc = self.allocator.step(tau_nm, s1, s2)
        return (alloc, *self.pressure_step(alloc.p1_ref_pa, alloc.p2_ref_pa, angle_rate_rad_s, p1_pa, p2_pa, s1, s2))

    def pressure_step(self, p1_ref_pa: float, p2_ref_pa: float, angle_rate_rad_s: float, p1_pa: float, p2_pa: float,
                      s1_m: float, s2_m: float):
        """The pressure loops and the feedback linearization alone, on the pressure references given (Pa),
        at the nominal muscle lengths ``s1_m``, ``s2_m``: ``(v1, v2, u1, u2)``."""
        s1, s2 = s1_m, s2_m
        s1dot, s2dot = self.nominal.muscle_rates_m_s(angle_rate_rad_s)
        v1 = self.loop1.step(p1_ref_pa, p1_pa)
        v2 = self.loop2.step(p2_ref_pa, p2_pa)
        lb = self.loop_break
        if lb is not None:
            if lb.point == "pressure_1":
                v1 = lb.apply(v1)
            elif lb.point == "pressure_2":
                v2 = lb.apply(v2)
        u1 = self.fl.step(v1, p1_pa, s1, s1dot)
        u2 = self.fl.step(v2, p2_pa, s2, s2dot)
        return v1, v2, u1, u2


def _hinf_for(cfg_region, cfg_result, sample_time_s) -> HinfResult:
    if cfg_result is not None:
        return cfg_result
    return synthesize_hinf(region=cfg_region, sample_time_s=sample_time_s)


class CascadeController:
    """GPC -> computed torque -> allocation -> H-inf pressure loops -> valves.

    Parameters
    ----------
    nominal : NominalPlant
        Nominal model used by every block.
    config : CascadeConfig, optional
        Settings (defaults: paper values, GPC in degrees with N = 100).

    Notes
    -----
    Fig. 6 and Section III of Chikh et al. (2010); see the module docstring.
    """

    def __init__(self, nominal: NominalPlant, config: CascadeConfig | None = None) -> None:
        self.nominal = nominal
        self.config = CascadeConfig() if config is None else config
        c = self.config
        self.hinf = _hinf_for(c.region, c.hinf_result, c.sample_time_s)
        self.gpc = GPC(horizon=c.gpc_horizon, lam=c.gpc_lambda, error_units=c.gpc_error_units,
                       preview=c.gpc_preview, v_limit_rad_s2=c.v_limit_rad_s2)
        self.torque_loop = TorqueLoop(nominal, self.hinf, c.pm_pa, c.sample_time_s, c.pressure_feedforward,
                                      c.p_min_pa, c.p_max_pa, c.u_min_v, c.u_max_v, c.valve_centre_compensation)
        self.rate_filter = AngleRateFilter(c.sample_time_s, c.rate_filter_hz)
        self.reset(0.0, c.pm_pa, c.pm_pa)

    def reset(self, angle_rad: float, p1_pa: float, p2_pa: float) -> None:
        """Restart at rest at ``angle_rad`` with measured pressures ``p1_pa``, ``p2_pa`` (Pa)."""
        self.gpc.reset(angle_rad, 0.0)
        self.torque_loop.reset()
        self.rate_filter.reset(angle_rad)

    def step(self, t_s: float, angle_ref_rad: float, angle_rad: float, p1_pa: float, p2_pa: float,
             future_ref_rad=None) -> CascadeOutput:
        """One 1 kHz sample.

        Parameters
        ----------
        t_s : float
            Current time, s (informational).
        angle_ref_rad : float
            Current reference angle, rad.
        angle_rad : float
            Measured angle, rad.
        p1_pa, p2_pa : float
            Measured absolute pressures, Pa.
        future_ref_rad : array_like or None
            Future references ``w(t+1), ...`` in rad (GPC preview).

        Returns
        -------
        CascadeOutput
        """
        omega = self.rate_filter.step(angle_rad)
        v = self.gpc.step(angle_ref_rad, angle_rad, future_ref_rad)
        lb = self.torque_loop.loop_break
        if lb is not None and lb.point == "position":
            v = lb.apply(v)
        tau = computed_torque_nm(self.nominal, v, angle_rad)
        if lb is not None and lb.point == "torque":
            tau = lb.apply(tau)
        alloc, v1, v2, u1, u2 = self.torque_loop.step(tau, angle_rad, omega, p1_pa, p2_pa)
        return CascadeOutput(u1, u2, alloc.p1_ref_pa, alloc.p2_ref_pa, tau, v, v1, v2, omega, alloc.mode)


@dataclass(frozen=True)
class PIDCascadeConfig(TorqueLoopSettings):
    """Configuration of :class:`PIDCascade` (PID position loop -> torque).

    Parameters
    ----------
    kp_nm_rad, ki_nm_rad_s, kd_nm_s_rad : float
        PID gains, N m/rad, N m/(rad s), N m s/rad.
    derivative_filter_s : float
        Derivative filter time constant, s.
    tau_limit_nm : float
        Symmetric torque saturation (anti-windup), N m.
    gravity_compensation : bool
        Add ``M g d cos(alpha)`` to the PID torque.
    Other fields
        As in :class:`CascadeConfig`.
    """

    kp_nm_rad: float = 60.0
    ki_nm_rad_s: float = 120.0
    kd_nm_s_rad: float = 3.0
    derivative_filter_s: float = 0.005
    tau_limit_nm: float = 40.0
    gravity_compensation: bool = True


class PIDCascade:
    """PID position loop producing a torque, on the cascade's torque loop.

    Parameters
    ----------
    nominal : NominalPlant
        Nominal model.
    config : PIDCascadeConfig, optional
        Settings.
    """

    def __init__(self, nominal: NominalPlant, config: PIDCascadeConfig | None = None) -> None:
        self.nominal = nominal
        self.config = PIDCascadeConfig() if config is None else config
        c = self.config
        if not (c.tau_limit_nm > 0):
            raise config_error("tau_limit_nm", c.tau_limit_nm, "a number > 0")
        self.hinf = _hinf_for(c.region, c.hinf_result, c.sample_time_s)
        self.pid = PID(c.kp_nm_rad, c.ki_nm_rad_s, c.kd_nm_s_rad, c.sample_time_s, c.derivative_filter_s,
                       -c.tau_limit_nm, c.tau_limit_nm)
        self.torque_loop = TorqueLoop(nominal, self.hinf, c.pm_pa, c.sample_time_s, c.pressure_feedforward,
                                      c.p_min_pa, c.p_max_pa, c.u_min_v, c.u_max_v, c.valve_centre_compensation)
        self.rate_filter = AngleRateFilter(c.sample_time_s, c.rate_filter_hz)
        self.reset(0.0, c.pm_pa, c.pm_pa)

    def reset(self, angle_rad: float, p1_pa: float, p2_pa: float) -> None:
        """Restart at rest at ``angle_rad`` (pressures in Pa are informational)."""
        self.pid.reset()
        self.torque_loop.reset()
        self.rate_filter.reset(angle_rad)

    def step(self, t_s: float, angle_ref_rad: float, angle_rad: float, p1_pa: float, p2_pa: float,
             future_ref_rad=None) -> CascadeOutput:
        """One sample; same signature as :meth:`CascadeController.step` (preview ignored)."""
        omega = self.rate_filter.step(angle_rad)
        tau = self.pid.step(angle_ref_rad, angle_rad)
        if self.config.gravity_compensation:
            tau += computed_torque_nm(self.nominal, 0.0, angle_rad)
        alloc, v1, v2, u1, u2 = self.torque_loop.step(tau, angle_rad, omega, p1_pa, p2_pa)
        return CascadeOutput(u1, u2, alloc.p1_ref_pa, alloc.p2_ref_pa, tau, math.nan, v1, v2, omega, alloc.mode)


class ValvePID:
    """Plain PID on the angle driving the valves differentially.

    Parameters
    ----------
    nominal : NominalPlant or None
        Unused (kept for a uniform constructor).
    law : ValvePIDLaw, optional
        Gains and limits (``u1 = 5 + c``, ``u2 = 5 - c``).
    """

    def __init__(self, nominal: NominalPlant | None = None, law: ValvePIDLaw | None = None) -> None:
        self.nominal = nominal
        self.law = ValvePIDLaw() if law is None else law

    def reset(self, angle_rad: float = 0.0, p1_pa: float = math.nan, p2_pa: float = math.nan) -> None:
        """Reset the PID."""
        self.law.reset()

    def step(self, t_s: float, angle_ref_rad: float, angle_rad: float, p1_pa: float = math.nan,
             p2_pa: float = math.nan, future_ref_rad=None) -> CascadeOutput:
        """One sample; pressures and preview are ignored."""
        u1, u2 = self.law.step(angle_ref_rad, angle_rad)
        return CascadeOutput(u1, u2, math.nan, math.nan, math.nan, math.nan)
