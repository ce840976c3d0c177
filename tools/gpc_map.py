"""Plot the GPC stability map over the horizon N (rad and deg, with and without preview).

``python tools/gpc_map.py [-o docs/gpc-stability.png]``: spectral radius of
the closed loop GPC + discrete double integrator (controllers.gpc_stability)
for N = 1..400, and the first stable horizon of each case, printed.
"""
import argparse
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from controllers.gpc_stability import first_stable_horizon, gpc_stability_map  # noqa: E402
from pamtwin.analysis.plots import pyplot  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-o", "--output", default="docs/gpc-stability.png")
    args = ap.parse_args()
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)
    horizons = range(5, 401, 5)
    for i, (units, preview) in enumerate([("rad", False), ("rad", True), ("deg", False), ("deg", True)]):
        pts = gpc_stability_map(horizons, error_units=units, preview=preview)
        n0 = first_stable_horizon(pts)
        print(f"GPC error in {units}, preview {'on' if preview else 'off'}: stable for N >= {n0} (scanned 5..400)")
        ax.plot([p.horizon for p in pts], [p.spectral_radius for p in pts], ls="-" if not preview else "--",
                color=f"C{i // 2}", lw=1.6 if not preview else 1.0,
                label=f"{units}, preview {'on' if preview else 'off'} (stable N >= {n0})")
    ax.axhline(1.0, color="0.3", lw=0.8)
    ax.set_ylim(0.96, 1.02)
    ax.set_xlabel("horizon N (samples of 1 ms)")
    ax.set_ylabel("closed-loop spectral radius")
    ax.set_title("GPC on the double integrator: lambda = 0.09, B = 5e-7 (1 + z^-1)")
    ax.grid(True, color="0.9")
    ax.legend(frameon=False)
    fig.savefig(args.output, dpi=110)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
