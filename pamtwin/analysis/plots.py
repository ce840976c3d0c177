"""PNG figures of runs (matplotlib, Agg backend).  Degrees and bar only here, at the edge."""
from __future__ import annotations

import pathlib

import numpy as np

from pamtwin.outputs import save_figure
from pamtwin.units import pa_abs_to_bar_gauge, rad_to_deg


def pyplot(what: str = "drawing a figure", extra: str = "plots"):
    """``matplotlib.pyplot`` on the Agg backend (imported here, on first use: light imports stay free of it).

    matplotlib is an extra (``plots``, also in ``sweep``); without it this raises
    :class:`~pamtwin.extras.MissingExtra`: "``what`` needs the ``extra`` extra".
    """
    from pamtwin.extras import require
    matplotlib = require("matplotlib", extra, what)
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def run_figure(signals: dict, path: str | pathlib.Path, title: str, atmospheric_pa: float = 101325.0) -> None:
    """Angle and reference, error, pressures and valve voltages, as the paper plots them."""
    plt = pyplot()
    t = signals["t_s"]
    a, r = rad_to_deg(signals["angle_rad"]), rad_to_deg(signals["angle_ref_rad"])
    fig, ax = plt.subplots(4, 1, figsize=(9, 9), sharex=True, constrained_layout=True)
    ax[0].plot(t, r, color="0.4", lw=1.2, ls="--", label="reference")
    ax[0].plot(t, a, color="C0", lw=1.4, label="angle")
    ax[0].set_ylabel("angle (deg)")
    ax[0].legend(loc="upper right", frameon=False)
    import textwrap
    ax[0].set_title("\n".join(textwrap.wrap(title, 95)), fontsize=10, loc="left")
    ax[1].plot(t, r - a, color="C3", lw=1.0)
    ax[1].axhline(0, color="0.6", lw=0.6)
    ax[1].set_ylabel("error (deg)")
    to_bar = lambda p: pa_abs_to_bar_gauge(p, atmospheric_pa)  # noqa: E731
    ax[2].plot(t, to_bar(signals["p1_pa"]), color="C0", lw=1.2, label="p1")
    ax[2].plot(t, to_bar(signals["p2_pa"]), color="C1", lw=1.2, label="p2")
    if "p1_ref_pa" in signals and not np.allclose(signals["p1_ref_pa"], signals["p1_pa"]):
        ax[2].plot(t, to_bar(signals["p1_ref_pa"]), color="C0", lw=0.8, ls=":", label="p1 ref")
        ax[2].plot(t, to_bar(signals["p2_ref_pa"]), color="C1", lw=0.8, ls=":", label="p2 ref")
    ax[2].set_ylabel("pressure (bar gauge)")
    ax[2].legend(loc="upper right", frameon=False, ncol=4)
    ax[3].plot(t, signals["u1_v"], color="C0", lw=0.9, label="u1")
    ax[3].plot(t, signals["u2_v"], color="C1", lw=0.9, label="u2")
    ax[3].set_ylabel("valve (V)")
    ax[3].set_ylim(-0.3, 10.3)
    ax[3].set_xlabel("time (s)")
    ax[3].legend(loc="upper right", frameon=False)
    for x in ax:
        x.grid(True, color="0.9")
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def xy_figure(path, title: str, xlabel: str, series: dict[str, tuple], ylabel: str, right: dict | None = None,
              ylabel_right: str = "") -> None:
    """A small line plot: ``series`` maps label -> (x, y); ``right`` on a second axis."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for i, (lab, (x, y)) in enumerate(series.items()):
        ax.plot(x, y, marker="o", color=f"C{i}", label=lab)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, color="0.9")
    handles, labels = ax.get_legend_handles_labels()
    if right:
        ax2 = ax.twinx()
        for j, (lab, (x, y)) in enumerate(right.items()):
            ax2.plot(x, y, marker="s", ls="--", color=f"C{len(series) + j}", label=lab)
        ax2.set_ylabel(ylabel_right)
        h2, l2 = ax2.get_legend_handles_labels()
        handles, labels = handles + h2, labels + l2
    ax.legend(handles, labels, frameon=False, loc="best")
    ax.set_title(title)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
