"""The Delta's workspace: where the plate can go with every joint inside its stops (less a margin).

``python tools/delta_workspace.py docs/delta-workspace.png`` draws two
slices (the base plane at the Adept cycle's low level, and the vertical
plane through axis 1) with the Adept path, and prints the largest circle
about the axis inside each horizontal slice.
"""
from __future__ import annotations

import sys

import numpy as np

from pamtwin.robots.delta.kinematics import DeltaGeometry, KinematicsError, inverse

#: joints kept this far from their stops (rad) for a point to count as reachable
MARGIN_RAD = 0.05


def reachable(g: DeltaGeometry, limits: np.ndarray, pts: np.ndarray, margin: float = MARGIN_RAD) -> np.ndarray:
    """For each plate position (rows of ``pts``, base frame): all three joint angles within the stops less ``margin``."""
    out = np.zeros(len(pts), dtype=bool)
    for i, p in enumerate(pts):
        try:
            th = inverse(g, p)
        except KinematicsError:
            continue
        out[i] = bool(np.all(th >= limits[:, 0] + margin) and np.all(th <= limits[:, 1] - margin))
    return out


def inscribed_radius(g: DeltaGeometry, limits: np.ndarray, z: float, n_dirs: int = 36, step: float = 0.0025) -> float:
    """The radius of the largest circle about the axis at height ``z`` that lies in the workspace, m."""
    best = np.inf
    for a in np.linspace(0, 2 * np.pi, n_dirs, endpoint=False):
        r = 0.0
        while True:
            p = np.array([[(r + step) * np.cos(a), (r + step) * np.sin(a), z]])
            if not reachable(g, limits, p)[0]:
                break
            r += step
        best = min(best, r)
    return float(best)


def plot_workspace(out: str) -> dict:
    from pamtwin.analysis.plots import pyplot
    plt = pyplot("the workspace figure")
    from pamtwin.robots.delta.params import load_delta
    from pamtwin.robots.delta.trajectory import adept_cycle
    s = load_delta()
    g = s.delta.kinematics()
    lim = np.array([[s.delta.axis(k).mid_angle_rad - s.delta.axis(k).angle_limit_rad,
                     s.delta.axis(k).mid_angle_rad + s.delta.axis(k).angle_limit_rad] for k in range(3)])
    path = adept_cycle(1e-3, 1.0)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 5))
    xs = np.linspace(-0.3, 0.3, 121)
    for z, col in ((-0.36, "tab:blue"), (-0.335, "tab:green")):
        X, Y = np.meshgrid(xs, xs)
        ok = reachable(g, lim, np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], 1)).reshape(X.shape)
        ax1.contour(X * 1e3, Y * 1e3, ok.astype(float), levels=[0.5], colors=col)
        ax1.plot([], [], color=col, label=f"z = {z * 1e3:.0f} mm")
    ax1.plot(path.x_m[:, 0] * 1e3, path.x_m[:, 1] * 1e3, "k-", lw=2, label="Adept cycle (305 mm across)")
    for k in range(3):
        u = g.radial[k] * g.base_radius_m * 1e3
        ax1.plot(u[0], u[1], "s", color="0.3")
        ax1.annotate(f"axis {k + 1}", (u[0], u[1]), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax1.set_aspect("equal")
    ax1.set_xlabel("x, mm (base frame)")
    ax1.set_ylabel("y, mm")
    ax1.set_title("horizontal slices: joints 0.05 rad inside the stops")
    ax1.legend(loc="lower left", fontsize=8)
    zs = np.linspace(-0.56, -0.15, 83)
    X, Z = np.meshgrid(xs, zs)
    ok = reachable(g, lim, np.stack([X.ravel(), np.zeros(X.size), Z.ravel()], 1)).reshape(X.shape)
    ax2.contourf(X * 1e3, Z * 1e3, ok.astype(float), levels=[0.5, 1.5], colors=["#9ecae1"])
    ax2.plot(path.x_m[:, 0] * 1e3, path.x_m[:, 2] * 1e3, "k-", lw=2)
    ax2.set_aspect("equal")
    ax2.set_xlabel("x, mm (along axis 1)")
    ax2.set_ylabel("z, mm (below the base)")
    ax2.set_title("vertical slice y = 0")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    radii = {z: inscribed_radius(g, lim, z) for z in (-0.30, -0.32, -0.335, -0.36, -0.40, -0.44)}
    return radii


if __name__ == "__main__":
    r = plot_workspace(sys.argv[1] if len(sys.argv) > 1 else "delta-workspace.png")
    for z, rad in r.items():
        print(f"z = {z * 1e3:.0f} mm: inscribed circle radius {rad * 1e3:.1f} mm")
