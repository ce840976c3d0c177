"""The twin's integration error against an RK4 0.1 ms reference, and what each integrator costs.

For each scenario (default: ``open-loop-steps``, ``square-no-load``,
``square-4bar``) and each candidate integrator x physics step
(``euler``, ``implicitfast``, ``rk4`` x 0.5, 0.25 and 1 ms; a step that does
not divide the scenario's control period is skipped), the scenario runs
through the one scenario runner, :func:`pamtwin.run.loop.run_scenario`, with
the parameter overrides ``sim.integrator`` and ``sim.physics_dt_s`` given
the way ``pamtwin run --set params.KEY=VALUE`` gives them.  Each run is
compared, sample by sample (the control-rate log, so every run has the same
time grid), with the reference run (``rk4`` at 0.1 ms) of the same
scenario:

- max and RMS of the angle error, deg;
- max of the pressure error over both muscles, kPa;
- cost: wall seconds per simulated second of the run loop (what
  ``run_scenario`` measures around it, the controller included for the
  closed-loop scenarios), the least of ``--repeat`` runs, measured in this
  invocation for every row alike.

Closed-loop errors include the controller's reaction to the integration
error: what a user sees in a log.  Usage::

    python tools/integrator_table.py                  # markdown tables
    python tools/integrator_table.py --json
    python tools/integrator_table.py --scenarios open-loop-steps --duration 2 --repeat 1
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import sys
from typing import Sequence

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pamtwin.errors import SimulationDiverged  # noqa: E402
from pamtwin.outputs import jsonable  # noqa: E402
from pamtwin.run.loop import run_scenario, scenario_params  # noqa: E402
from pamtwin.run.scenario import load_scenario  # noqa: E402

SCENARIOS = ("open-loop-steps", "square-no-load", "square-4bar")
INTEGRATORS = ("euler", "implicitfast", "rk4")
PHYSICS_DTS_S = (0.5e-3, 0.25e-3, 1e-3)
REFERENCE = ("rk4", 0.1e-3)
DEFAULT = ("euler", 0.5e-3)      # the shipped sim.integrator and sim.physics_dt_s, the cost unit


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """What one run logged at the control rate, and what it cost."""
    t_s: np.ndarray
    angle_rad: np.ndarray
    pressures_pa: np.ndarray       # (samples, 2)
    wall_s: float
    simulated_s: float

    @property
    def cost(self) -> float:
        """Wall seconds per simulated second."""
        return self.wall_s / self.simulated_s


def divides(physics_dt_s: float, control_dt_s: float) -> bool:
    """Whether the physics step divides the control period (the rule ``sim`` parameters are held to)."""
    n = control_dt_s / physics_dt_s
    return n >= 1.0 - 1e-9 and abs(n - round(n)) < 1e-9


def run(name: str, integrator: str, physics_dt_s: float, duration_s: float | None = None) -> Trajectory:
    """Run bundled scenario ``name`` with the integrator and physics step given, without a log."""
    sc = load_scenario(name, sets=[f"params.sim.integrator={integrator}", f"params.sim.physics_dt_s={physics_dt_s!r}"],
                       duration_s=duration_s)
    rows: list[tuple[float, float, float, float]] = []
    res = run_scenario(sc, None, progress=False,
                       on_sample=lambda s: rows.append((s["t_s"], s["angle_rad"], s["p1_pa"], s["p2_pa"])))
    a = np.array(rows)
    return Trajectory(a[:, 0], a[:, 1], a[:, 2:4], res.wall_s, res.t_end_s)


def trajectory_error(reference: Trajectory, other: Trajectory) -> dict[str, float]:
    """Errors of ``other`` against ``reference``, sample by sample on their common time grid:
    ``max_angle_deg``, ``rms_angle_deg``, ``max_pressure_kpa``."""
    if reference.t_s.shape != other.t_s.shape or not np.array_equal(reference.t_s, other.t_s):
        raise ValueError("the two runs were not logged on the same time grid")
    da = np.degrees(other.angle_rad - reference.angle_rad)
    dp = other.pressures_pa - reference.pressures_pa
    return {"max_angle_deg": float(np.max(np.abs(da))), "rms_angle_deg": float(math.sqrt(np.mean(da * da))),
            "max_pressure_kpa": float(np.max(np.abs(dp))) / 1e3}


def measure(scenarios: Sequence[str] = SCENARIOS, integrators: Sequence[str] = INTEGRATORS,
            physics_dts_s: Sequence[float] = PHYSICS_DTS_S, duration_s: float | None = None,
            repeat: int = 3) -> list[dict]:
    """One row per scenario and candidate (the reference first, with the cost of its one run): errors and cost.

    The candidates of a scenario run in turn, ``repeat`` rounds of all of them, so that a change of the
    machine's load affects every candidate alike; a candidate's cost is its least, its errors are those of
    its first run (the runs are deterministic).
    """
    rows = []
    for name in scenarios:
        control_dt = scenario_params(load_scenario(name)).sim.control_dt_s
        ref = run(name, *REFERENCE, duration_s)
        rows.append({"scenario": name, "integrator": REFERENCE[0], "physics_dt_ms": REFERENCE[1] * 1e3,
                     "reference": True, "status": "complete", "cost_s_per_s": ref.cost,
                     **trajectory_error(ref, ref)})
        todo: dict[tuple[str, float], dict] = {}
        for integrator in integrators:
            for dt in physics_dts_s:
                row = {"scenario": name, "integrator": integrator, "physics_dt_ms": dt * 1e3, "reference": False}
                rows.append(row)
                if divides(dt, control_dt):
                    todo[(integrator, dt)] = row
                else:
                    row["status"] = f"skipped: does not divide sim.control_dt_s = {control_dt:g} s"
        for _ in range(max(1, repeat)):
            for (integrator, dt), row in todo.items():
                if row.get("status", "complete") != "complete":
                    continue
                try:
                    tr = run(name, integrator, dt, duration_s)
                except SimulationDiverged as exc:
                    row["status"] = f"diverged: {exc}"
                    continue
                if "status" not in row:
                    row.update(status="complete", **trajectory_error(ref, tr))
                row["cost_s_per_s"] = min(row.get("cost_s_per_s", math.inf), tr.cost)
    unit = {r["scenario"]: r["cost_s_per_s"] for r in rows
            if (r["integrator"], r["physics_dt_ms"]) == (DEFAULT[0], DEFAULT[1] * 1e3) and "cost_s_per_s" in r}
    for r in rows:
        if "cost_s_per_s" in r and r["scenario"] in unit:
            r["cost_vs_default"] = r["cost_s_per_s"] / unit[r["scenario"]]
    return rows


def summary(rows: list[dict]) -> list[dict]:
    """Per candidate over all scenarios: the worst errors and the cost of all the runs together."""
    out: dict[tuple, dict] = {}
    for r in rows:
        if r["reference"] or r["status"] != "complete":
            continue
        key = (r["integrator"], r["physics_dt_ms"])
        s = out.setdefault(key, {"integrator": key[0], "physics_dt_ms": key[1], "max_angle_deg": 0.0,
                                 "rms_angle_deg": 0.0, "max_pressure_kpa": 0.0, "scenarios": 0})
        for k in ("max_angle_deg", "rms_angle_deg", "max_pressure_kpa"):
            s[k] = max(s[k], r[k])
        s["scenarios"] += 1
        if "cost_vs_default" in r:
            s.setdefault("_costs", []).append(r["cost_vs_default"])
    for s in out.values():
        costs = s.pop("_costs", [])
        s["cost_vs_default"] = float(np.mean(costs)) if costs else math.nan
    return list(out.values())


def markdown(rows: list[dict]) -> str:
    head = ("| scenario | integrator | physics dt (ms) | max angle error (deg) | RMS angle error (deg) "
            "| max pressure error (kPa) | wall s per simulated s | cost vs euler 0.5 ms |")
    lines = [head, "|" + "---|" * 8]
    for r in rows:
        name = f"{r['integrator']}{' (reference)' if r['reference'] else ''}"
        if r["status"] != "complete":
            lines.append(f"| {r['scenario']} | {name} | {r['physics_dt_ms']:g} | {r['status']} | | | | |")
            continue
        lines.append(f"| {r['scenario']} | {name} | {r['physics_dt_ms']:g} | {r['max_angle_deg']:.3g} "
                     f"| {r['rms_angle_deg']:.3g} | {r['max_pressure_kpa']:.3g} | {r['cost_s_per_s']:.3g} "
                     f"| {r.get('cost_vs_default', math.nan):.2f} |")
    lines += ["", "Worst over the scenarios (cost: mean of the per-scenario ratios):", "",
              "| integrator | physics dt (ms) | max angle error (deg) | RMS angle error (deg) "
              "| max pressure error (kPa) | cost vs euler 0.5 ms |", "|" + "---|" * 6]
    for s in summary(rows):
        lines.append(f"| {s['integrator']} | {s['physics_dt_ms']:g} | {s['max_angle_deg']:.3g} "
                     f"| {s['rms_angle_deg']:.3g} | {s['max_pressure_kpa']:.3g} | {s['cost_vs_default']:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), help="bundled scenario names")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default: each scenario's)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per candidate; the cost is the least (default 3)")
    ap.add_argument("--json", action="store_true", help="print the rows and the summary as JSON")
    args = ap.parse_args(argv)
    rows = measure(args.scenarios, duration_s=args.duration, repeat=args.repeat)
    if args.json:
        print(json.dumps(jsonable({"reference": {"integrator": REFERENCE[0], "physics_dt_ms": REFERENCE[1] * 1e3},
                                   "rows": rows, "summary": summary(rows)}), indent=2))
    else:
        print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
