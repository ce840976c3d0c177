"""The held-out fits of docs/hardware-data.md's pneusim table: fit on the first 10 s, replay all 28 s.

    python tools/pneusim_fit.py pn.mcap --out DIR [--only NAME ...] [--max-nfev N] [--plot PNG]

``pn.mcap`` is the pneusim-antagonistic-pam recording imported as the
document's import block does.  Each configuration (``CONFIGS``: the groups,
the base file and its overrides) is fitted with ``fit_log(..., duration_s=10,
holdout=True)`` in pressure mode; its result goes to ``DIR/NAME.json`` (the
fit's JSON: in-sample and held-out scores, values with their standard
uncertainties, wall time), so the configurations can be run one at a time.
Without ``--only`` every configuration not yet in DIR is run.  At the end the
table of all results in DIR is printed as Markdown, and ``--plot`` draws the
held-out replay of the configuration with the best held-out angle fit.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from pamtwin.analysis.fit import fit_log, stated_ranges  # noqa: E402
from pamtwin.log import read_log  # noqa: E402
from pamtwin.outputs import jsonable  # noqa: E402
from pamtwin.params import load_params  # noqa: E402

PNEUSIM_PARAMS = ROOT / "docs" / "pneusim-params.yaml"
FIT_SECONDS = 10.0

#: name -> (groups, base file (None: models/testbed/params/bench.yaml), overrides of the base).  One muscle's length
#: offset, not the ``offset`` group: in a trial fit the two offsets were 0.9999 correlated with each
#: other on this recording, whose pressures hardly vary.
CONFIGS: dict[str, tuple[str, pathlib.Path | None, dict]] = {
    "baseline": ("force,friction", None, {"arm.gravity_m_s2": 0.0}),
    "offset-engine": ("force,muscles.muscle_2.length_offset_m,friction", PNEUSIM_PARAMS,
                      {"arm.friction_model": "engine"}),
    "offset": ("force,muscles.muscle_2.length_offset_m,friction", PNEUSIM_PARAMS, {}),
    "hysteresis": ("force,muscles.muscle_2.length_offset_m,friction,hysteresis", PNEUSIM_PARAMS, {}),
    "joint": ("force,muscles.muscle_2.length_offset_m,joint", PNEUSIM_PARAMS, {}),
    "all": ("force,muscles.muscle_2.length_offset_m,joint,hysteresis,damping", PNEUSIM_PARAMS, {}),
}


def run(name: str, log, out_dir: pathlib.Path, max_nfev: int) -> dict:
    groups, base_file, sets = CONFIGS[name]
    base = load_params(base_file, sets)
    res = fit_log(log, groups, base, mode="pressure", max_nfev=max_nfev, start_s=0.0, duration_s=FIT_SECONDS,
                  ranges=stated_ranges(base_file), holdout=True)
    out = {"name": name, "groups": groups, "base": base_file.name if base_file else "testbed.yaml",
           "overrides": sets, "max_nfev": max_nfev, **res.to_json()}
    (out_dir / f"{name}.json").write_text(json.dumps(jsonable(out), indent=1))
    np.save(out_dir / f"{name}_replay_angle.npy", res.holdout["replay"]["angle_rad"])
    return out


def table(results: list[dict]) -> str:
    rows = ["| groups (base) | in sample 0-10 s | held out 10-28 s | replays | wall | fitted values (1 sigma) |",
            "| --- | --- | --- | --- | --- | --- |"]
    for r in results:
        h = r["holdout"]
        vals = []
        for p in r["parameters"]:
            short = p["name"].split(".")[1]
            if isinstance(p["value"], list):
                vals.append(f"{short} x {p['scale']:.4f} ± {p['scale_std']:.2g}")
            else:
                vals.append(f"{short} {p['value']:.4g} ± {p['std']:.2g}" + (" (bound)" if p.get("at_bound") else ""))
        sets = ", ".join(f"{k.split('.')[-1]} {v}" for k, v in r["overrides"].items())
        rows.append(f"| `{r['groups']}` ({r['base']}{', ' + sets if sets else ''}) | {h['in_sample']['angle']['fit_pct']:.1f} % | "
                    f"{h['held_out']['angle']['fit_pct']:.1f} % | {r['nfev']} | {r['wall_s']:.0f} s | "
                    + "; ".join(vals) + " |")
    return "\n".join(rows)


def plot(best: dict, log, out_dir: pathlib.Path, png: pathlib.Path, baseline: dict | None) -> None:
    from pamtwin.analysis.plots import pyplot
    from pamtwin.outputs import save_figure
    plt = pyplot()
    s = log.signals
    t = s["t_s"] - s["t_s"][0]
    fig, ax = plt.subplots(figsize=(8, 3.6), constrained_layout=True)
    ax.plot(t, np.degrees(s["angle_rad"]), "k-", lw=1.2, label="recording")
    if baseline is not None:
        b = np.load(out_dir / f"{baseline['name']}_replay_angle.npy")
        ax.plot(t, np.degrees(b), ":", color="C1", lw=1.0,
                label=f"{baseline['groups']}: held out {baseline['holdout']['held_out']['angle']['fit_pct']:.1f} %")
    a = np.load(out_dir / f"{best['name']}_replay_angle.npy")
    ax.plot(t, np.degrees(a), "-", color="C0", lw=1.0,
            label=f"{best['groups']}: held out {best['holdout']['held_out']['angle']['fit_pct']:.1f} %")
    ax.axvspan(0, FIT_SECONDS, color="0.9", zorder=0)
    ax.text(0.3, ax.get_ylim()[1] * 0.92, "fitted", fontsize=8)
    ax.text(FIT_SECONDS + 0.3, ax.get_ylim()[1] * 0.92, "held out", fontsize=8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("joint angle (deg)")
    ax.legend(fontsize=7, frameon=False, loc="lower left")
    save_figure(fig, png, dpi=80)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", help="the imported pneusim recording (MCAP)")
    ap.add_argument("--out", required=True, help="folder for the results (NAME.json)")
    ap.add_argument("--only", action="append", choices=list(CONFIGS), help="run this configuration (repeat)")
    ap.add_argument("--max-nfev", type=int, default=15, help="most residual evaluations per fit (default 15)")
    ap.add_argument("--plot", help="PNG of the best held-out replay")
    a = ap.parse_args(argv)
    out_dir = pathlib.Path(a.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    log = read_log(a.log)
    todo = a.only or [n for n in CONFIGS if not (out_dir / f"{n}.json").exists()]
    for name in todo:
        r = run(name, log, out_dir, a.max_nfev)
        print(f"{name}: held out {r['holdout']['held_out']['angle']['fit_pct']:.2f} %", file=sys.stderr)
    results = [json.loads((out_dir / f"{n}.json").read_text()) for n in CONFIGS if (out_dir / f"{n}.json").exists()]
    print(table(results))
    if a.plot and results:
        best = max(results, key=lambda r: r["holdout"]["held_out"]["angle"]["fit_pct"])
        plot(best, log, out_dir, pathlib.Path(a.plot), next((r for r in results if r["name"] == "baseline"), None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
