"""Summary PNGs of a sweep: each metric against each swept numeric key, coloured by controller type.

A testbed sweep plots the max and RMS error; a robot's sweep (the Delta, a joint-space robot) each joint's
max and RMS error (a line per joint) and each of its task metrics that is a number (the Delta's path,
placement and settling, ...), one panel each.
"""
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



def robot_panels(rows: list[dict], columns: list[str]) -> list[tuple[str, list[tuple[str, str]]]]:
    """A robot sweep's panels: (y label, [(column, series label), ...]): the joints' max errors, their RMS
    errors, then one per other metric column whose numbers differ among the rows (a constant says nothing)."""
    out = []
    for suffix, label in ((".max_abs_error_deg", "max |joint error| (deg)"), (".rms_error_deg", "RMS joint error (deg)")):
        series = [(c, c[:-len(suffix)]) for c in columns if c.endswith(suffix)]
        if series:
            out.append((label, series))
    for c in columns:
        if not c.endswith((".max_abs_error_deg", ".rms_error_deg")) and len({r[c] for r in rows if _num(r.get(c))}) > 1:
            out.append((c, [(c, "")]))
    return out


def _series(ax, pts, colour: str, label: str) -> None:
    """One series of points (x, y), joined where each x has one point."""
    if pts:
        xs, ys = zip(*sorted(pts))
        ax.plot(xs, ys, marker="o", ms=4, lw=1.2 if len(set(xs)) == len(xs) else 0, color=colour, label=label)


def _mark_bad(ax, rows: list[dict], key: str, ct: str, colour: str) -> None:
    """The diverged (x) and failed (+) runs of ``rows`` at the panel's top, at their ``key``."""
    for st, mk in (("diverged", "x"), ("failed", "+")):
        xs = [r[key] for r in rows if r["status"] == st]
        if xs:
            ax.scatter(xs, [0.96] * len(xs), marker=mk, s=60, color=colour,
                       transform=ax.get_xaxis_transform(), label=f"{ct} {st}", zorder=5)


def _save(plt, fig, title: str, path: pathlib.Path, out: list) -> None:
    fig.suptitle(f"{title} (x: diverged, +: failed)", fontsize=10)
    save_figure(fig, path, dpi=100)
    plt.close(fig)
    out.append(path)


def summary_plots(rows: list[dict], spec: SweepSpec, outdir: pathlib.Path,
                  columns: list[str] | None = None) -> list[pathlib.Path]:
    """Write ``DIR/plots/max_error-vs-<key>.png`` for every swept key with numbers; returns the paths.

    ``columns`` are a robot sweep's metric columns (``pamtwin.campaigns.table.robot_metric_columns``)."""
    if spec.robot is not None:
        return _robot_plots(rows, spec, outdir, columns or [])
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
                _series(ax, [(r[key], r[metric]) for r in ok if (r.get("controller_type") or "?") == ct], f"C{i}", ct)
                _mark_bad(ax, [r for r in sel if (r.get("controller_type") or "?") == ct], key, ct, f"C{i}")
            if vals and min(vals) > 0 and max(vals) / min(vals) > 50:
                ax.set_yscale("log")
            ax.set_xlabel(key)
            ax.set_ylabel(label)
            ax.grid(True, color="0.9")
            thr = spec.report.threshold_deg if spec.report else None
            if thr and metric == "max_error_deg":
                ax.axhline(thr, color="0.5", ls="--", lw=0.8, label=f"threshold {thr:g} deg")
            ax.legend(frameon=False, fontsize=8)
        _save(plt, fig, f"{spec.name}: {spec.base if '/' not in spec.base else pathlib.Path(spec.base).name} "
                        f"against {key}", pdir / plot_name(key), out)
    return out


def _robot_plots(rows: list[dict], spec: SweepSpec, outdir: pathlib.Path, columns: list[str]) -> list[pathlib.Path]:
    """A robot sweep's figures: its metric panels against each swept numeric key, a colour per controller type
    and joint, diverged and failed runs marked at the top."""
    plt = pyplot("sweep", "sweep")
    out = []
    pdir = pathlib.Path(outdir) / "plots"
    panels = robot_panels(rows, columns)
    for key in spec.swept_keys():
        sel = [r for r in rows if _num(r.get(key))]
        if len({r[key] for r in sel}) < 2 or not panels:
            continue
        pdir.mkdir(parents=True, exist_ok=True)
        types = sorted({r.get("controller_type") or "?" for r in sel})
        ncol = min(4, len(panels))
        nrow = math.ceil(len(panels) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), constrained_layout=True,
                                 squeeze=False)
        for ax in axes.flat[len(panels):]:
            ax.set_visible(False)
        for ax, (label, series) in zip(axes.flat, panels):
            colour = 0
            for ct in types:
                mine = [r for r in sel if (r.get("controller_type") or "?") == ct]
                for col, name in series:
                    _series(ax, [(r[key], r[col]) for r in mine if r["status"] == "complete" and _num(r.get(col))],
                            f"C{colour % 10}", " ".join(x for x in (ct if len(types) > 1 else "", name) if x) or ct)
                    colour += 1
                _mark_bad(ax, mine, key, ct, "0.3")
            ax.set_xlabel(key)
            ax.set_ylabel(label)
            ax.grid(True, color="0.9")
            ax.legend(frameon=False, fontsize=7)
        _save(plt, fig, f"{spec.name} ({spec.robot}): {pathlib.Path(spec.base).name} against {key}",
              pdir / plot_name(key), out)
    return out
