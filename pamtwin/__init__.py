"""pamtwin: a MuJoCo digital twin of a pneumatic-artificial-muscle testbed.

The top-level names are exported lazily (PEP 562): ``import pamtwin.physics``
or ``import pamtwin.params`` does not import MuJoCo; ``pamtwin.Twin`` does,
on first use.
"""
from __future__ import annotations

from pamtwin.lazy import lazy_exports

__version__ = "0.1.0"

#: exported name -> module that defines it
_EXPORTS = {
    "Twin": "pamtwin.twin",
    "TestbedParams": "pamtwin.params",
    "load_params": "pamtwin.params",
    "ParameterError": "pamtwin.errors",
    "ScenarioError": "pamtwin.errors",
    "LogError": "pamtwin.errors",
    "SimulationDiverged": "pamtwin.errors",
    "PamtwinError": "pamtwin.errors",
}
__all__ = [*_EXPORTS, "__version__"]


__getattr__, __dir__ = lazy_exports('pamtwin', globals(), _EXPORTS)
