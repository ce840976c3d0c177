"""The computed torque's design payload, chosen by the position loop's margins over the paper's payload range.

The computed torque scales the GPC's acceleration command by the nominal
inertia, so a payload the design does not know changes the position loop's
gain by ``J_nominal / J_true``.  The paper's experiments run the arm with 0
to 5 kg (Fig. 10 and the load steps of Fig. 12).  For each candidate design
payload this measures, on the twin (``pamtwin margins``' machinery, the
bench profile, square-4bar's operating point), the position loop's gain and
phase margins at true payloads 0, 1, 2.5 and 5 kg, and prints a markdown
table and the candidate whose worst case over the range is best (the
smallest of the upper gain margin, the inverse lower gain margin and the
phase margin / 45 deg, each normalised to its target: 2, 2 and 45 deg)::

    python tools/design_payload.py [--design 0,0.5,1,1.5,2] [--true 0,1,2.5,5] [--set KEY=VALUE ...]
"""
from __future__ import annotations

import argparse
import math

from pamtwin.analysis.margins import measure_margins
from pamtwin.run.scenario import load_scenario


def score(m) -> float:
    """The loop's worst figure against its target (>= 1: every target met)."""
    lower = 1.0 / m.gain_margin_lower if m.gain_margin_lower > 0 else math.inf
    pm = m.phase_margin_deg / 45.0 if math.isfinite(m.phase_margin_deg) else 0.0
    return min(m.gain_margin / 2.0, lower / 2.0, pm)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default="0,0.5,1,1.5,2", help="candidate design payloads, kg")
    ap.add_argument("--true", default="0,1,2.5,5", help="true payloads, kg")
    ap.add_argument("--scenario", default="square-4bar")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args()
    designs = [float(x) for x in a.design.split(",")]
    trues = [float(x) for x in a.true.split(",")]
    print("| design payload (kg) | true payload (kg) | crossover (Hz) | gain margin | lower gain margin | "
          "phase margin (deg) |")
    print("| --- | --- | --- | --- | --- | --- |")
    worst = {}
    for d in designs:
        for t in trues:
            sc = load_scenario(a.scenario, [f"controller.nominal_payload_kg={d}", f"params.arm.payload_kg={t}", *a.set])
            m = measure_margins(sc, loops=("position",)).loops["position"]
            worst[d] = min(worst.get(d, math.inf), score(m))
            print(f"| {d:g} | {t:g} | {m.crossover_hz:.2f} | {m.gain_margin:.2f} | {m.gain_margin_lower:.3f} | "
                  f"{m.phase_margin_deg:.1f} |", flush=True)
    best = max(worst, key=worst.get)
    print("\nworst case over the true payloads (1 = every target met): "
          + ", ".join(f"{d:g} kg: {w:.2f}" for d, w in worst.items()))
    print(f"best design payload: {best:g} kg")


if __name__ == "__main__":
    main()
