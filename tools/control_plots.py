"""Bode plot of the pressure loop and step response of the position loop, with python-control.

The example of ``docs/python-control.md``: the designs come from the same
synthesis the cascade runs (``HinfResult.to_statespace``,
``GPCDesign.to_transfer_functions``) and python-control does the rest::

    python tools/control_plots.py docs/
"""
from __future__ import annotations

import pathlib
import sys

import control
import numpy as np

from controllers import design_gpc, synthesize_hinf
from pamtwin.analysis.plots import pyplot


def main(argv=None) -> int:
    out = pathlib.Path((argv or sys.argv[1:] or ["."])[0])
    out.mkdir(parents=True, exist_ok=True)
    plt = pyplot()

    hinf = synthesize_hinf()                          # the paper's disk, 1 kHz
    K = hinf.to_statespace()                          # u = K(s) y
    P = control.ss(0.0, 1.0, 1.0, 0.0)                # eq. (37): the linearized muscle, u -> y
    L = -K * P                                        # loop gain of the negative-feedback equivalent
    w = np.logspace(0, 4, 400)
    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True, constrained_layout=True)
    for sys_, label in ((L, "loop gain -K P"), (control.feedback(L, 1), "closed loop y / y_ref")):
        resp = control.frequency_response(sys_, w)
        ax[0].semilogx(w, 20 * np.log10(np.abs(resp.complex.ravel())), label=label)
        ax[1].semilogx(w, np.degrees(np.unwrap(np.angle(resp.complex.ravel()))), label=label)
    gm, pm, _, wc = control.margin(L)
    ax[0].set_ylabel("magnitude (dB)")
    ax[0].set_title(f"H-infinity pressure loop on eq. (37), gamma = {hinf.gamma:.1f}\n"
                    f"phase margin {pm:.0f} deg at {wc:.0f} rad/s", fontsize=10)
    ax[1].set_ylabel("phase (deg)")
    ax[1].set_xlabel("frequency (rad/s)")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.legend()
    fig.savefig(out / "pressure-loop-bode.png", dpi=120)
    plt.close(fig)

    gpc = design_gpc(horizon=300, lam=0.09, error_units="rad")   # the twin's calibrated setting
    tf = gpc.to_transfer_functions(1e-3)
    t = np.arange(0, 1.5, 1e-3)
    resp = control.forced_response(tf.closed_loop, T=t, U=np.ones_like(t))
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    ax.plot(resp.time, resp.outputs, label="angle / reference (GPC on its double integrator)")
    ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle / reference")
    ax.set_title("GPC position loop, N = 300, lambda = 0.09 (no preview): unit step")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.savefig(out / "position-loop-step.png", dpi=120)
    plt.close(fig)
    print(f"{out / 'pressure-loop-bode.png'}\n{out / 'position-loop-step.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
