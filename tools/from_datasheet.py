"""From a muscle's and a valve's catalogue numbers to a parameter file: ``pamtwin params from-datasheet``.

Usage::

    python tools/from_datasheet.py DATASHEET.yaml -o my-params.yaml [--params BASE.yaml]

is the same as ``pamtwin params from-datasheet DATASHEET.yaml -o my-params.yaml [--params BASE.yaml]``,
which an installed package has too; the logic (each step, the datasheet's keys) is in
:mod:`pamtwin.datasheet`, whose names this module re-exports for the scripts that import it.
"""
from __future__ import annotations

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pamtwin.datasheet import (BAR, L_S_BAR, Datasheet, DatasheetError, conductance_from_nominal_flow,  # noqa: E402,F401
                               constrained_force_fit, entry, force_from_curves, force_points, from_datasheet,
                               load_datasheet, nominal_flow_l_min, valve_polynomials, volume_from_points)


def main(argv=None) -> int:
    from pamtwin.cli import main as cli_main
    return cli_main(["params", "from-datasheet", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
