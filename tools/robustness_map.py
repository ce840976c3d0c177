"""The robustness map of a `pamtwin sweep robustness-map` folder as one PNG and a markdown summary.

One panel per tube length and payload; in each, the sine's frequency against
its amplitude, coloured by the max tracking error as a percentage of the
amplitude (after the first second).  A run that diverged, failed or hit the
joint's stop is marked unstable (a cross)::

    pamtwin sweep robustness-map -o DIR
    python tools/robustness_map.py DIR [-o docs/figures/robustness-map.png]
"""
from __future__ import annotations

import argparse
import csv
import math
import pathlib

import numpy as np


def load(folder: pathlib.Path) -> list[dict]:
    with open(folder / "results.csv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def unstable(row: dict) -> bool:
    return row["status"] != "complete" or row.get("hit_stop", "false") == "true"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=pathlib.Path)
    ap.add_argument("-o", "--output", type=pathlib.Path, default=None)
    a = ap.parse_args()
    rows = load(a.folder)
    out = a.output or a.folder / "robustness-map.png"
    key = lambda r, k: float(r[k])   # noqa: E731
    tubes = sorted({key(r, "params.line.tube_length_m") for r in rows})
    loads = sorted({key(r, "payload.mass_kg") for r in rows})
    freqs = sorted({1.0 / key(r, "reference.period_s") for r in rows})
    amps = sorted({key(r, "reference.amplitude") for r in rows})
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(tubes), len(loads), figsize=(3.4 * len(loads), 2.9 * len(tubes)),
                             sharex=True, sharey=True, squeeze=False)
    bad = []
    im = None
    for i, tube in enumerate(tubes):
        for j, load_kg in enumerate(loads):
            ax = axes[i][j]
            grid = np.full((len(amps), len(freqs)), np.nan)
            for r in rows:
                if key(r, "params.line.tube_length_m") != tube or key(r, "payload.mass_kg") != load_kg:
                    continue
                fi = freqs.index(1.0 / key(r, "reference.period_s"))
                ai = amps.index(key(r, "reference.amplitude"))
                if unstable(r):
                    ax.plot(fi, ai, "kx", ms=12, mew=2.5)
                    bad.append((tube, load_kg, freqs[fi], amps[ai], r["status"]))
                else:
                    grid[ai, fi] = 100.0 * float(r["max_error_deg"]) / amps[ai]
            im = ax.imshow(grid, origin="lower", cmap="viridis_r", vmin=0, vmax=60, aspect="auto")
            for ai in range(len(amps)):
                for fi in range(len(freqs)):
                    if math.isfinite(grid[ai, fi]):
                        ax.text(fi, ai, f"{grid[ai, fi]:.0f}", ha="center", va="center", fontsize=8,
                                color="w" if grid[ai, fi] > 30 else "k")
            ax.set_title(f"tube {tube:g} m, payload {load_kg:g} kg", fontsize=9)
            ax.set_xticks(range(len(freqs)), [f"{f:g}" for f in freqs])
            ax.set_yticks(range(len(amps)), [f"{x:g}" for x in amps])
            if i == len(tubes) - 1:
                ax.set_xlabel("sine frequency, Hz")
            if j == 0:
                ax.set_ylabel("amplitude, deg")
    fig.suptitle("Cascade on the bench twin: max tracking error, % of the amplitude (x: unstable)", fontsize=11)
    fig.colorbar(im, ax=axes, shrink=0.6, label="max |error| / amplitude, %")
    fig.savefig(out, dpi=90)
    print(f"map: {out}")
    print(f"{len(rows)} runs, {len(bad)} unstable" + (": " if bad else ""))
    for tube, load_kg, f, amp, status in bad:
        print(f"- tube {tube:g} m, payload {load_kg:g} kg, {f:g} Hz, {amp:g} deg ({status})")


if __name__ == "__main__":
    main()
