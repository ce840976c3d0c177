"""Campaigns: sweep files, their plan, the results table, the Dask runner, the report.

One module per job, imported one way (no circle):
``spec`` (the sweep file) <- ``plan`` (points, run ids) <- ``table`` (``results.csv``)
and ``worker`` (one run) <- ``runner`` (Dask) <- ``plots``, ``report``.

The names below are exported lazily (PEP 562): ``from pamtwin.campaigns import
load_results`` imports neither Dask, MuJoCo nor matplotlib.
"""
from __future__ import annotations

from pamtwin.lazy import lazy_exports

#: exported name -> module that defines it
_EXPORTS = {
    "SweepError": "pamtwin.campaigns.spec",
    "SweepSpec": "pamtwin.campaigns.spec",
    "load_sweep": "pamtwin.campaigns.spec",
    "bundled_campaigns": "pamtwin.campaigns.spec",
    "PlanEntry": "pamtwin.campaigns.plan",
    "points": "pamtwin.campaigns.plan",
    "make_plan": "pamtwin.campaigns.plan",
    "resolve_point": "pamtwin.campaigns.plan",
    "run_id_of": "pamtwin.campaigns.plan",
    "ResultsTable": "pamtwin.campaigns.table",
    "load_results": "pamtwin.campaigns.table",
    "SweepOutcome": "pamtwin.campaigns.runner",
    "run_sweep": "pamtwin.campaigns.runner",
}
__all__ = list(_EXPORTS)


__getattr__, __dir__ = lazy_exports('pamtwin.campaigns', globals(), _EXPORTS)
