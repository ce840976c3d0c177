"""The GPC's unit question, measured: the paper's B = 5e-7 (1 + z^-1) read in radians or in degrees.

B = Ts^2/2 with Ts = 1 ms is a unit double integrator in the GPC's own
units.  If the angle error is fed to the GPC in radians, its output is the
acceleration in rad/s^2 that the computed torque expects; if in degrees
(the unit of every figure of the paper) while the computed torque still reads
the output as rad/s^2, the loop gain is 57.3 times the designed one.  This
runs the claims' scenarios with both readings, on the ideal twin with the
light (aluminium) pulley and on the bench profile, and prints the
scoreboards side by side (markdown).

    python tools/gpc_units.py [--horizons 95,300] [--workers 2]
"""
from __future__ import annotations

import argparse
import math
import pathlib
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from pamtwin.analysis import claims  # noqa: E402
from pamtwin.config import load_yaml  # noqa: E402
from pamtwin.errors import ParameterError  # noqa: E402
from pamtwin.params import PROFILES  # noqa: E402


def light_ideal(tmp: pathlib.Path) -> pathlib.Path:
    """The ideal profile with the bench's aluminium pulley and link (the stated geometry)."""
    raw = load_yaml(PROFILES["ideal"], ParameterError)
    bench = load_yaml(PROFILES["bench"], ParameterError)
    vals = {f"arm.{k}": bench["arm"][k]["value"] for k in ("pulley_mass_kg", "arm_mass_kg", "arm_inertia_kg_m2")}
    path = tmp / "ideal-light.yaml"
    claims.write_params(claims.with_values(raw, vals), path, "")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizons", default="95,300", help="GPC horizons N to try, comma-separated")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    horizons = [int(x) for x in args.horizons.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        cases = {"ideal, light pulley": light_ideal(pathlib.Path(tmp)), "bench": PROFILES["bench"]}
        cols, boards = [], []
        for label, path in cases.items():
            for units in ("rad", "deg", "deg-as-rad"):
                for n in horizons:
                    sets = [f"controller.gpc_error_units={units}", f"controller.gpc_horizon={n}"]
                    boards.append(claims.score(claims.measure(path, sets, workers=args.workers)))
                    cols.append(f"{label}, {units}, N={n}")
                    print(f"done: {cols[-1]}", file=sys.stderr, flush=True)
    print("| # | claim | paper | " + " | ".join(cols) + " |")
    print("| --- | --- | --- | " + " | ".join("---" for _ in cols) + " |")
    for i, c in enumerate(claims.CLAIMS):
        cells = []
        for b in boards:
            s = b[i]
            v = "n/a" if not math.isfinite(s.twin) else f"{s.twin:.3g}"
            cells.append(f"{v}{' ✓' if s.holds else ''}")
        print(f"| {c.number} | {c.text} | {c.paper:g} | " + " | ".join(cells) + " |")
    print("| | claims held | | " + " | ".join(str(sum(s.holds for s in b)) for b in boards) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
