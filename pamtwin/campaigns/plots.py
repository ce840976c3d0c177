"""Summary PNGs of a sweep: each metric against each swept numeric key, coloured by controller type."""
from __future__ import annotations

import math
import pathlib
import re

from pamtwin.analysis.plots import pyplot
from pamtwin.campaigns.spec import SweepSpec
from pamtwin.outputs import save_figure

PLOT_METRICS = (("max_error_deg", "max |error| (deg)"), ("rms_error_deg", "RMS error (deg)"))


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def plot_name(key: str) -> str:
    """The file name of the figure of swept key ``key`` (in ``DIR/plots/``)."""
    return "max_error-vs-" + re.sub(r"[^A-Za-z0-9_.-]+", "_", key) + ".png"



def summary_plots(rows: list[dict], spec: SweepSpec, outdir: pathlib.Path) -> list[pathlib.Path]:
    """Write ``DIR/plots/max_error-vs-<key>.png`` for every swept key with numbers; returns the paths."""
    plt = pyplot("sweep", "sweep")
    out = []
    pdir = pathlib.Path(outdir) / "plots"
    for key in spec.swept_keys():
        sel = [r for r in rows if _num(r.get(key))]
        if len({r[key] for r in sel}) < 2:
            continue
        pdir.mkdir(parents=True, exist_ok=True)
        types = sorted({r.get("controller_type") or "?" for r in sel})
        fig, axes = plt.subplots(1, len(PLOT_METRICS), figsize=(11, 4), constrained_layout=True)
        for ax, (metric, label) in zip(axes, PLOT_METRICS):
            ok = [r for r in sel if r["status"] == "complete" and _num(r.get(metric))]
            vals = [r[metric] for r in ok]
            for i, ct in enumerate(types):
                pts = sorted((r[key], r[metric]) for r in ok if (r.get("controller_type") or "?") == ct)
                if pts:
                    xs, ys = zip(*pts)
                    one_each = len(set(xs)) == len(xs)
                    ax.plot(xs, ys, marker="o", ms=4, lw=1.2 if one_each else 0, color=f"C{i}", label=ct)
                bad = [r for r in sel if (r.get("controller_type") or "?") == ct and r["status"] != "complete"]
                for st, mk in (("diverged", "x"), ("failed", "+")):
                    xs = [r[key] for r in bad if r["status"] == st]
                    if xs:
                        ax.scatter(xs, [0.96] * len(xs), marker=mk, s=60, color=f"C{i}",
                                   transform=ax.get_xaxis_transform(), label=f"{ct} {st}", zorder=5)
            if vals and min(vals) > 0 and max(vals) / min(vals) > 50:
                ax.set_yscale("log")
            ax.set_xlabel(key)
            ax.set_ylabel(label)
            ax.grid(True, color="0.9")
            thr = spec.report.threshold_deg if spec.report else None
            if thr and metric == "max_error_deg":
                ax.axhline(thr, color="0.5", ls="--", lw=0.8, label=f"threshold {thr:g} deg")
            ax.legend(frameon=False, fontsize=8)
        fig.suptitle(f"{spec.name}: {spec.base if '/' not in spec.base else pathlib.Path(spec.base).name} "
                     f"against {key} (x: diverged, +: failed)", fontsize=10)
        path = pdir / plot_name(key)
        save_figure(fig, path, dpi=100)
        plt.close(fig)
        out.append(path)
    return out
