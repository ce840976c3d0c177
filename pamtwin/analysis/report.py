"""`pamtwin report`: the paper's Section IV experiments on the twin, against the paper's numbers.

Runs every bundled experiment scenario, computes its metrics from the
samples (the same code as `pamtwin metrics`), draws the figures and writes
``DIR/report.md``.  It also runs two trade-off studies: rise against
settling time over the GPC horizon, and tracking against tube length.
"""
from __future__ import annotations

import json
import math
import pathlib
import time

import numpy as np

from pamtwin.errors import ScenarioError, SimulationDiverged
from pamtwin.analysis.metrics import MetricSettings, signal_metrics
from pamtwin.analysis.plots import run_figure, xy_figure
from pamtwin.outputs import check_output, jsonable, write_text
from pamtwin.progress import Progress
from pamtwin.run.loop import run_scenario
from pamtwin.run.scenario import load_scenario
from pamtwin.units import rad_to_deg

#: (scenario, metric key, paper value, kind, note). kind: "rel25" = within 25 % of the paper,
#: "max" = at most the paper's bound, "info" = shown, no target.
PAPER = [
    ("square-4bar", "rise_time_s", 0.112, "rel25", "Table I, pm = 4 bar"),
    ("square-4bar", "settling_time_s", 0.119, "rel25", "Table I"),
    ("square-4bar", "steady_state_error_deg", 0.021, "max05", "Table I (target: < 0.05 deg)"),
    ("square-4bar", "positive_overshoot_pct", 1.9, "rel25", "Table I"),
    ("square-4bar", "negative_overshoot_pct", 21.45, "info", "Table I"),
    ("square-2bar", "rise_time_s", 0.075, "rel25", "Table I, pm = 2 bar"),
    ("square-2bar", "settling_time_s", 0.418, "rel25", "Table I"),
    ("square-2bar", "steady_state_error_deg", 0.04, "max05", "Table I (target: < 0.05 deg)"),
    ("square-2bar", "positive_overshoot_pct", 10.65, "rel25", "Table I"),
    ("square-2bar", "negative_overshoot_pct", 23.8, "info", "Table I"),
    ("square-no-load", "rise_time_s", 0.113, "rel25", "Fig. 7"),
    ("square-no-load", "settling_time_s", 0.148, "rel25", "Fig. 7"),
    ("sine-2s", "max_error_switching_deg", 2.24, "info", "Fig. 9, at the switching instants"),
    ("sine-2s", "max_error_tracking_deg", 1.0, "max", "Fig. 9, 'less than 1 deg' in tracking"),
    ("wide-25deg-arm", "max_error_deg", 3.25, "info", "Fig. 10"),
    ("tube-10m", "max_error_deg", 1.0, "max", "Fig. 11, 'always less than 1 deg'"),
    ("mass-1kg", "max_error_deg", math.nan, "info", "Fig. 12: load rejected (no number given)"),
    ("mass-5kg", "max_error_deg", math.nan, "info", "Fig. 12: load rejected (no number given)"),
]
#: Start of the tracking window of sine scenarios (after the start-up from rest), s.
TRACKING_START_S = 1.0
SCENARIOS = ["square-4bar", "square-2bar", "square-no-load", "sine-2s", "wide-25deg-arm", "tube-10m",
             "mass-1kg", "mass-5kg"]


def _arrays(rows):
    keys = rows[0].keys()
    return {k: np.array([r[k] for r in rows]) for k in keys if isinstance(rows[0][k], float)}


def run_one(name: str, sets=(), duration_s: float | None = None) -> tuple[dict, dict, str]:
    """Run a scenario without a log file; returns (metrics, signal arrays, status)."""
    sc = load_scenario(name, sets, duration_s=duration_s)
    rows: list[dict] = []
    status = "complete"
    try:
        run_scenario(sc, None, progress=False, on_sample=rows.append)
    except SimulationDiverged as exc:
        status = f"diverged ({exc})"
    m, sig = scenario_metrics(name, sc, rows)
    return m, sig, status


def scenario_metrics(name: str, sc, rows: list[dict]) -> tuple[dict, dict]:
    """The metrics of a run of ``sc`` (the scenario ``name``) from its samples; returns (metrics, signal arrays).

    :func:`run_one`'s, for samples gathered elsewhere (a member of a batch of twins).
    """
    sig = _arrays(rows)
    # sine references start with the arm at rest while the reference already moves:
    # the paper's errors are those of tracking, so the first second is left out
    settings = MetricSettings(t_start_s=TRACKING_START_S) if sc.reference and sc.reference.get("type") == "sine" \
        else MetricSettings()
    m = signal_metrics(sig, settings)
    if name.startswith("mass-") and len(sig["t_s"]):
        t = sig["t_s"]
        e = np.abs(rad_to_deg(sig["angle_ref_rad"] - sig["angle_rad"]))
        m["max_error_before_load_deg"] = float(e[(t >= 2) & (t < 10)].max())
        m["max_error_after_load_deg"] = float(e[t >= 10].max())
        m["max_error_last_4s_deg"] = float(e[t >= t[-1] - 4].max())
    return m, sig


def _verdict(value, paper, kind):
    if not math.isfinite(value):
        return "n/a"
    if kind == "rel25":
        return "yes" if abs(value - paper) <= 0.25 * abs(paper) else "no"
    if kind == "max":
        return "yes" if value <= paper else "no"
    if kind == "max05":
        return "yes" if value < 0.05 else "no"
    return "-"


def _fmt(x, nd=3):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def horizon_tradeoff(horizons=(150, 200, 300, 500, 800)) -> list[dict]:
    out = []
    for n in horizons:
        # the run stops 1 s before the second step, beyond the reach of the longest preview
        m, _, st = run_one("square-4bar", [f"controller.gpc_horizon={n}"], duration_s=3.5)
        out.append({"N": n, "rise_time_s": m.get("rise_time_s", math.nan),
                    "settling_time_s": m.get("settling_time_s", math.nan),
                    "overshoot_pct": m.get("positive_overshoot_pct", math.nan), "status": st})
    return out


def tube_tradeoff(lengths=(0.0, 5.0, 10.0, 15.0, 20.0)) -> list[dict]:
    out = []
    for L in lengths:
        m, _, st = run_one("tube-10m", [f"params.line.tube_length_m={L}"], duration_s=6.0)
        out.append({"L": L, "max_error_deg": m["max_error_deg"], "rms_error_deg": m["rms_error_deg"], "status": st})
    return out


def check_only(only) -> None:
    """``--only`` names experiments of the report (one line naming the unknown one and the allowed)."""
    for name in only or ():
        if name not in SCENARIOS:
            raise ScenarioError(f"--only {name}: not an experiment of the report; allowed: {', '.join(SCENARIOS)}")


def write_report(outdir: str | pathlib.Path, only=None, progress: bool | None = None) -> pathlib.Path:
    check_only(only)
    outdir = check_output(outdir, flag="-o", folder=True)
    outdir.mkdir(parents=True, exist_ok=True)
    names = [n for n in SCENARIOS if not only or n in only]
    results = {}
    t0 = time.perf_counter()
    total = len(names) + (0 if only else 2)
    with Progress(total, "report", enabled=progress) as bar:
        for i, name in enumerate(names):
            bar.update(i, name)
            m, sig, st = run_one(name)
            results[name] = (m, st)
            sc = load_scenario(name)
            run_figure(sig, outdir / f"{name}.png", f"{name}: {sc.description}")
        hz = tubes = None
        if not only:
            bar.update(len(names), "horizon trade-off")
            hz = horizon_tradeoff()
            xy_figure(outdir / "tradeoff-horizon.png", "square-4bar: rise vs settling over the GPC horizon",
                      "GPC horizon N (samples of 1 ms)",
                      {"rise time (s)": ([r["N"] for r in hz], [r["rise_time_s"] for r in hz]),
                       "settling time (s)": ([r["N"] for r in hz], [r["settling_time_s"] for r in hz])}, "time (s)",
                      {"overshoot (%)": ([r["N"] for r in hz], [r["overshoot_pct"] for r in hz])}, "overshoot (%)")
            bar.update(len(names) + 1, "tube trade-off")
            tubes = tube_tradeoff()
            xy_figure(outdir / "tradeoff-tube.png", "tracking error against tube length (sine +/-10 deg, 4 s)",
                      "tube length (m)", {"max error (deg)": ([r["L"] for r in tubes], [r["max_error_deg"] for r in tubes]),
                                          "RMS error (deg)": ([r["L"] for r in tubes], [r["rms_error_deg"] for r in tubes])},
                      "error (deg)")
        bar.update(total)
    wall = time.perf_counter() - t0
    path = write_text(outdir / "report.md", _markdown(results, hz, tubes, wall))
    write_text(outdir / "report.json", json.dumps(jsonable({
        "report": str(path), "wall_s": wall,
        "scenarios": {n: {"metrics": m, "status": st} for n, (m, st) in results.items()},
        "horizon_tradeoff": hz, "tube_tradeoff": tubes,
        "figures": sorted(str(f) for f in outdir.glob("*.png"))}), indent=2))
    return path


def _markdown(results, hz, tubes, wall) -> str:
    from pamtwin.run.closed_loop import ControllerSettings
    cs = ControllerSettings()
    L = ["# pamtwin: the paper's experiments on the twin", "",
         "Chikh et al., ACC 2010, Section IV, reproduced on the twin with one parameter file "
         "(`models/testbed/params/bench.yaml`) and one controller setting for every scenario: GPC horizon "
         f"N = {cs.gpc_horizon}, lambda = {cs.gpc_lambda}, GPC error in {cs.gpc_error_units}, preview "
         f"{'on' if cs.preview else 'off'}, H-infinity disk centre {cs.disk_center:g}, radius {cs.disk_radius:g}, "
         f"pressure-reference feedforward {'on' if cs.pressure_feedforward else 'off'}.",
         f"Metrics are computed from the samples by `pamtwin.analysis.metrics` (settling band 5 % of the step; for sine "
         f"references from t = {TRACKING_START_S:g} s on, after the start-up from rest: `pamtwin metrics LOG --start "
         f"{TRACKING_START_S:g}`). "
         f"Generated in {wall:.1f} s.", "",
         "## Twin against paper", "",
         "| scenario | metric | twin | paper | target met | source |", "|---|---|---|---|---|---|"]
    for name, key, paper, kind, note in PAPER:
        if name not in results:
            continue
        m, st = results[name]
        v = m.get(key, math.nan)
        v = math.nan if v is None else v
        met = _verdict(v, paper, kind) if st == "complete" else "diverged"
        L.append(f"| {name} | {key} | {_fmt(v)} | {_fmt(paper) if math.isfinite(paper) else '-'} | {met} | {note} |")
    L += ["", "## Every scenario", "", "| scenario | status | max err (deg) | RMS err (deg) | rise (s) | settle (s) | "
          "ss err (deg) | +OS (%) | -OS (%) |", "|---|---|---|---|---|---|---|---|---|"]
    for name, (m, st) in results.items():
        L.append(f"| {name} | {st.split(' (')[0]} | {_fmt(m['max_error_deg'])} | {_fmt(m['rms_error_deg'])} | "
                 f"{_fmt(m.get('rise_time_s'))} | {_fmt(m.get('settling_time_s'))} | {_fmt(m.get('steady_state_error_deg'))} | "
                 f"{_fmt(m.get('positive_overshoot_pct'), 2)} | {_fmt(m.get('negative_overshoot_pct'), 2)} |")
    for name in ("mass-1kg", "mass-5kg"):
        if name in results:
            m, _ = results[name]
            L.append("")
            L.append(f"{name}: max error before the load {_fmt(m.get('max_error_before_load_deg'))} deg, after it "
                     f"{_fmt(m.get('max_error_after_load_deg'))} deg, over the last 4 s {_fmt(m.get('max_error_last_4s_deg'))} deg.")
    if hz:
        L += ["", "## Trade-off: GPC horizon", "", "![](tradeoff-horizon.png)", "",
              "| N | rise (s) | settle (s) | overshoot (%) |", "|---|---|---|---|"]
        L += [f"| {r['N']} | {_fmt(r['rise_time_s'])} | {_fmt(r['settling_time_s'])} | {_fmt(r['overshoot_pct'], 2)} |" for r in hz]
    if tubes:
        L += ["", "## Trade-off: tube length", "", "![](tradeoff-tube.png)", "",
              "| tube (m) | max err (deg) | RMS err (deg) | status |", "|---|---|---|---|"]
        L += [f"| {r['L']:g} | {_fmt(r['max_error_deg'])} | {_fmt(r['rms_error_deg'])} | {r['status'].split(' (')[0]} |" for r in tubes]
    L += ["", "## Figures", ""] + [f"### {n}\n\n![]({n}.png)\n" for n in results]
    L += ["", "## Reading", "", NOTES]
    return "\n".join(L) + "\n"


NOTES = """\
See `docs/experiments.md` for the calibration choices, what the twin does
and does not reproduce, and where the paper's own numbers disagree."""


def main(args) -> int:
    path = write_report(args.output, only=args.only, progress=False if args.no_progress else None)
    if getattr(args, "json", False):
        print((path.parent / "report.json").read_text())
    else:
        print(f"report: {path}")
    return 0
