"""Controller plug-ins: your own position loop on the twin, from a scenario or from Python.

A plug-in is any object with the two methods of the built-in controllers
(:class:`controllers.CascadeController`, :class:`controllers.PIDCascade`,
:class:`controllers.ValvePID` implement the same protocol)::

    reset(angle_rad, p1_pa, p2_pa)                 # once, on the first measurement
    step(t_s, angle_ref_rad, angle_rad, p1_pa, p2_pa, future_ref_rad) -> action

called once per control period with the *measured* angle (rad) and the two
measured absolute pressures (Pa) -- the twin's sensors, with the scenario's
``controller.noise`` applied, exactly what the cascade sees -- the angle
reference (rad) and its preview ``future_ref_rad`` (the next
``controller.gpc_horizon`` references, or ``None`` when
``controller.preview`` is false).  The action is one of

- :class:`ValveCommand` ``(u1_v, u2_v)``: valve voltages, V, applied as they are;
- :class:`PressureCommand` ``(p1_ref_pa, p2_ref_pa)``: absolute pressure
  references, Pa, tracked by the built-in H-infinity pressure loops and
  feedback linearization (eqs. 7-9, 37);
- :class:`TorqueCommand` ``(tau_nm,)``: a joint torque, N m, through the
  built-in allocation (eqs. 41-43) and pressure loops;
- a :class:`controllers.CascadeOutput` (what the built-ins return).

A scenario selects one with::

    controller:
      type: python
      entry: "package.module:Factory"   # or "file_next_to_the_scenario:Factory"
      settings: {gain: 2.0}             # keyword arguments of the factory

``Factory(context, **settings)`` is called once per run with a
:class:`PluginContext` (control period, nominal plant, average pressure,
atmosphere, supply).  From Python, ``entry`` may be the factory itself.

The boundary: whatever a plug-in raises (or a ``sys.exit`` in it) comes out
as one line naming ``controller.entry``, the method (``__init__`` -- the
factory --, ``reset``, ``step``) and the exception.  Before the run (its
module, its factory) that is a :class:`~pamtwin.errors.ScenarioError`
(exit status 2, no log); once the run is under way it is
:class:`PluginFailed`, and so is a command whose numbers are not finite
numbers (``ValveCommand(nan, 5)``, ``TorqueCommand(inf)``, a string): the
run stops, its log is finalized with status ``failed``, exit status 1.

A plug-in is code: a scenario that names one runs it with the user's rights
(trusted input only, like any Python module one imports).
"""
from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import inspect
import math
import numbers
import pathlib
import sys
from typing import Any, Callable, NamedTuple, Protocol, Sequence

from pamtwin.errors import RunFailed, ScenarioError


class PluginFailed(RunFailed, ScenarioError):
    """A plug-in failed during the run (raised, called ``sys.exit``, or gave a command it must not):
    the run stops, its log finalized with status ``failed`` (exit status 1)."""


def _said(exc: BaseException) -> str:
    """An exception as a short line: its type and its message (whitespace folded, at most 300 characters)."""
    if isinstance(exc, SystemExit):
        return f"called sys.exit({exc.code!r}) (a plug-in must not end the process)"
    text = " ".join(str(exc).split())
    if len(text) > 300:
        text = text[:297] + "..."
    return f"raised {type(exc).__name__}" + (f": {text}" if text else "")


class ValveCommand(NamedTuple):
    """Valve voltages, V (0..10, 5 = closed)."""
    u1_v: float
    u2_v: float


class PressureCommand(NamedTuple):
    """Absolute pressure references, Pa, for the built-in pressure loops."""
    p1_ref_pa: float
    p2_ref_pa: float


class TorqueCommand(NamedTuple):
    """Joint torque reference, N m (positive lifts the arm), for the built-in allocation and pressure loops."""
    tau_nm: float


class Controller(Protocol):
    """The plug-in protocol (the built-in controllers implement it too)."""

    def reset(self, angle_rad: float, p1_pa: float, p2_pa: float) -> None:
        """Start from the first measurement (rad, Pa absolute)."""

    def step(self, t_s: float, angle_ref_rad: float, angle_rad: float, p1_pa: float, p2_pa: float,
             future_ref_rad: Sequence[float] | None = None) -> Any:
        """One control period: a :class:`ValveCommand`, :class:`PressureCommand`, :class:`TorqueCommand` or ``CascadeOutput``."""


@dataclasses.dataclass(frozen=True)
class PluginContext:
    """What a plug-in factory is given (SI, absolute pressures)."""
    dt_s: float                  #: control period, s
    nominal: Any                 #: :class:`controllers.NominalPlant` of the scenario's ``controller.nominal*`` keys
    pm_pa: float                 #: average pressure ``controller.pm_bar``, absolute Pa
    atmospheric_pa: float        #: Pa
    supply_pa: float             #: valve supply, absolute Pa


def resolve_entry(entry: Any, base_dir: str | pathlib.Path = ".") -> Callable:
    """The factory named by ``entry``: a callable, or ``"module:attr"``.

    ``module`` is first looked for as ``module.py`` next to the scenario
    file (``base_dir``), then imported as an installed module.
    """
    if callable(entry):
        return entry
    if not isinstance(entry, str) or entry.count(":") != 1 or not all(entry.split(":")):
        raise ScenarioError(f"controller.entry = {entry!r}: must be 'package.module:Factory'")
    mod_name, attr = entry.split(":")
    local = pathlib.Path(base_dir) / (mod_name.replace(".", "/") + ".py")
    try:
        if local.is_file():
            key = f"pamtwin_plugin_{abs(hash(str(local.resolve())))}"
            module = sys.modules.get(key)
            if module is None:
                spec = importlib.util.spec_from_file_location(key, local)
                module = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(module)
                sys.modules[key] = module
        else:
            module = importlib.import_module(mod_name)
    except ImportError as exc:
        raise ScenarioError(f"controller.entry = {entry!r}: cannot import {mod_name!r} ({exc}); "
                            f"put {mod_name}.py next to the scenario or install it") from None
    except (Exception, SystemExit) as exc:     # the module's own code: a SyntaxError, an error at import
        raise ScenarioError(f"controller.entry = {entry!r}: importing {mod_name!r} {_said(exc)}") from None
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ScenarioError(f"controller.entry = {entry!r}: {mod_name!r} has no {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ScenarioError(f"controller.entry = {entry!r}: {attr!r} is not callable")
    return obj


def entry_name(entry: Any) -> Any:
    """``entry`` as logged: a factory given from Python becomes ``"module:qualname"``."""
    if callable(entry):
        return f"{getattr(entry, '__module__', '?')}:{getattr(entry, '__qualname__', repr(entry))}"
    return entry


class PluginController:
    """Wraps a plug-in so the closed-loop driver runs it like a built-in controller (returns ``CascadeOutput``).

    Pressure and torque commands go through the built-in torque loop
    (allocation, two H-infinity pressure loops, feedback linearization),
    built on first use: a valve-only plug-in never pays for the synthesis.
    """

    def __init__(self, inner: Any, nominal: Any, dt_s: float, pm_pa: float, make_torque_loop: Callable[[], Any],
                 entry: Any = "?"):
        for name in ("reset", "step"):
            if not callable(getattr(inner, name, None)):
                raise ScenarioError(f"controller.entry: the factory's object ({type(inner).__name__}) "
                                    f"has no {name}() method")
        self.entry = entry_name(entry)
        self.inner = inner
        self.nominal = nominal
        self.pm_pa = pm_pa
        self.make_torque_loop = make_torque_loop
        self.torque_loop = None
        from controllers.cascade import AngleRateFilter, CascadeOutput
        self.out_type = CascadeOutput
        self.rate_filter = AngleRateFilter(dt_s, 50.0)

    def reset(self, angle_rad: float, p1_pa: float, p2_pa: float) -> None:
        self.rate_filter.reset(angle_rad)
        if self.torque_loop is not None:
            self.torque_loop.reset()
        try:
            self.inner.reset(angle_rad, p1_pa, p2_pa)
        except (Exception, SystemExit) as exc:
            raise PluginFailed(f"controller.entry = {self.entry!r}: reset() {_said(exc)}") from exc

    def _number(self, value: Any, field: str, unit: str, command: str, t_s: float) -> float:
        """A command's number as a float; a string, a complex, None, NaN or an infinity stops the run."""
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            x = float(value)
            if math.isfinite(x):
                return x
            what = "a finite number"
        else:
            what = "a number"
        shown = repr(value) if len(repr(value)) <= 40 else repr(value)[:37] + "..."
        raise PluginFailed(f"controller.entry = {self.entry!r}: step() at t = {t_s:.4f} s returned {command} with "
                           f"{field} = {shown}: must be {what} ({unit})")

    def loop(self):
        if self.torque_loop is None:
            self.torque_loop = self.make_torque_loop()
        return self.torque_loop

    def step(self, t_s: float, angle_ref_rad: float, angle_rad: float, p1_pa: float, p2_pa: float,
             future_ref_rad=None):
        omega = self.rate_filter.step(angle_rad)
        try:
            act = self.inner.step(t_s, angle_ref_rad, angle_rad, p1_pa, p2_pa, future_ref_rad)
        except (Exception, SystemExit) as exc:
            raise PluginFailed(f"controller.entry = {self.entry!r}: step() at t = {t_s:.4f} s {_said(exc)}") from exc
        nan = math.nan
        num = self._number
        if isinstance(act, self.out_type):
            num(act.u1_v, "u1_v", "V", "CascadeOutput", t_s)
            num(act.u2_v, "u2_v", "V", "CascadeOutput", t_s)
            return act
        if isinstance(act, ValveCommand):
            return self.out_type(num(act.u1_v, "u1_v", "V", "ValveCommand", t_s),
                                 num(act.u2_v, "u2_v", "V", "ValveCommand", t_s), nan, nan, nan, nan)
        if isinstance(act, TorqueCommand):
            tau = num(act.tau_nm, "tau_nm", "N m", "TorqueCommand", t_s)
            alloc, v1, v2, u1, u2 = self.loop().step(tau, angle_rad, omega, p1_pa, p2_pa)
            return self.out_type(u1, u2, alloc.p1_ref_pa, alloc.p2_ref_pa, tau, nan, v1, v2, omega,
                                 alloc.mode)
        if isinstance(act, PressureCommand):
            r1 = num(act.p1_ref_pa, "p1_ref_pa", "Pa, absolute", "PressureCommand", t_s)
            r2 = num(act.p2_ref_pa, "p2_ref_pa", "Pa, absolute", "PressureCommand", t_s)
            tl = self.loop()
            s1, s2 = self.nominal.muscle_lengths_m(angle_rad)
            s1dot, s2dot = self.nominal.muscle_rates_m_s(omega)
            v1 = tl.loop1.step(r1, p1_pa)
            v2 = tl.loop2.step(r2, p2_pa)
            return self.out_type(tl.fl.step(v1, p1_pa, s1, s1dot), tl.fl.step(v2, p2_pa, s2, s2dot), r1, r2, nan,
                                 nan, v1, v2, omega)
        raise PluginFailed(f"controller.entry = {self.entry!r}: step() at t = {t_s:.4f} s returned "
                           f"{type(act).__name__}; must return a ValveCommand, PressureCommand, TorqueCommand "
                           "(pamtwin.run.plugins) or a CascadeOutput")


def make_plugin(entry: Any, settings: dict, base_dir: str | pathlib.Path, context: PluginContext,
                make_torque_loop: Callable[[], Any]) -> PluginController:
    """Call the factory of ``entry`` with ``context`` and ``settings``; wrap what it returns."""
    factory = resolve_entry(entry, base_dir)
    try:
        inspect.signature(factory).bind(context, **settings)
    except TypeError as exc:
        raise ScenarioError(f"controller.settings = {settings!r}: {exc} "
                            f"(the keyword arguments of {entry_name(entry)})") from None
    except ValueError:   # no signature to inspect (a builtin): let the call say
        pass
    try:
        inner = factory(context, **settings)
    except (Exception, SystemExit) as exc:
        raise ScenarioError(f"controller.entry = {entry_name(entry)!r}: __init__ (the factory, called with the "
                            f"PluginContext and controller.settings) {_said(exc)}") from None
    return PluginController(inner, context.nominal, context.dt_s, context.pm_pa, make_torque_loop, entry)
