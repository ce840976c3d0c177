"""Pure physics of the PAM testbed: one definition of each law, free of MuJoCo.

Every function here is plain Python/numpy, so that tests, tools, the
controllers' nominal plant and the twin's fast kernels
(:mod:`pamtwin.twin.kernels`, pinned to these laws by ``tests/test_kernels.py``)
evaluate the same equations.  Paper equation numbers refer to Chikh et al.,
ACC 2010 (``eq. (3)`` etc.).

Modules: :mod:`~pamtwin.physics.poly` (Horner's rule, ascending
coefficients), :mod:`~pamtwin.physics.muscle` (volume eq. (4), force eq. (6),
polytropic content, gas mass), :mod:`~pamtwin.physics.valve` (ISO 6358,
spool opening, eq. (5)), :mod:`~pamtwin.physics.gas` (eq. (3) and its forms),
:mod:`~pamtwin.physics.line` (tube volume, pipe flow, transport delay),
:mod:`~pamtwin.physics.mechanics` (lumped arm).

Symbols: ``s`` muscle length (m), ``p`` absolute pressure (Pa), ``u`` valve
voltage (V), ``q`` mass flow into the muscle (kg/s).
"""
from pamtwin.physics.gas import pressure_rate
from pamtwin.physics.poly import polyval_asc
from pamtwin.physics.valve import (LAMINAR_RATIO, RHO_ANR_KG_M3, T_ANR_K, iso6358_mass_flow, valve_flow_iso,
                                   valve_flow_poly)

__all__ = ["LAMINAR_RATIO", "RHO_ANR_KG_M3", "T_ANR_K", "iso6358_mass_flow", "polyval_asc", "pressure_rate",
           "valve_flow_iso", "valve_flow_poly"]
