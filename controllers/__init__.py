"""Controllers of the PAM testbed twin (Chikh et al., ACC 2010, Section III).

Plain numpy/scipy/cvxpy; no dependency on the MuJoCo twin.  ``import
controllers`` imports no cvxpy: the synthesis (:mod:`controllers.hinf`) is
imported on the first use of its names (``synthesize_hinf``,
``unconstrained_hinf_gamma``).

Modules
-------
nominal          NominalPlant (eqs. 3-6, geometry)
linearization    feedback linearization + inverse valve (eqs. 7-9, 5)
hinf             LMI pole-placement H-infinity synthesis (eqs. 10-24, 37)
pressure_loop    PressureLoop, the design's data and the shipped default design
allocation       torque -> pressure references (eqs. 41-43, corrected)
computed_torque  eq. (39)
gpc              GPC (eqs. 25-36); gpc_stability: horizon stability map
pid              discrete PID baselines
cascade          CascadeController, PIDCascade, ValvePID (Fig. 6)
"""

from .allocation import Allocation, TorqueAllocator, allocate_pressures
from .cascade import (
    CascadeConfig,
    CascadeController,
    CascadeOutput,
    PIDCascade,
    PIDCascadeConfig,
    ValvePID,
)
from .computed_torque import ComputedTorque, computed_torque_nm
from .errors import ControllerConfigError, SynthesisInfeasible
from .gpc import GPC, design_gpc, diophantine
from .gpc_stability import first_stable_horizon, gpc_stability_map
from .linearization import FeedbackLinearization, inverse_valve_v, mass_flow_for_rate_kg_s
from .nominal import NominalPlant
from .pid import PID, ValvePIDLaw
from .pressure_loop import HinfPlant, HinfResult, LMIRegion, PressureLoop, design_pressure_loop

#: names of the synthesis module, imported on first use (it imports cvxpy when a synthesis starts)
_LAZY = {"synthesize_hinf": "controllers.hinf", "unconstrained_hinf_gamma": "controllers.hinf"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))

__all__ = [
    "Allocation", "TorqueAllocator", "allocate_pressures",
    "CascadeConfig", "CascadeController", "CascadeOutput", "PIDCascade", "PIDCascadeConfig", "ValvePID",
    "ComputedTorque", "computed_torque_nm",
    "ControllerConfigError", "SynthesisInfeasible",
    "GPC", "design_gpc", "diophantine", "first_stable_horizon", "gpc_stability_map",
    "HinfPlant", "HinfResult", "LMIRegion", "PressureLoop", "design_pressure_loop", "synthesize_hinf",
    "unconstrained_hinf_gamma",
    "FeedbackLinearization", "inverse_valve_v", "mass_flow_for_rate_kg_s",
    "NominalPlant", "PID", "ValvePIDLaw",
]
