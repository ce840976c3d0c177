"""The Delta's part of a render (:mod:`pamtwin.robot.render` draws every robot's log, pose only).

What the generic renderer cannot know from the description: a Delta is posed by its closed chains
(:class:`pamtwin.robots.delta.pose.ClosedChains`: the rods and the plate follow from the three joint
angles), the plate's reference is marked by a translucent sphere, and the caption gives the plate's
error and axis 1's pressures.
"""
from __future__ import annotations

import numpy as np

from pamtwin.render.backend import RenderError
from pamtwin.robots.delta.log import read_delta
from pamtwin.robots.delta.params import load_delta
from pamtwin.robots.delta.pose import ClosedChains

__all__ = ["DeltaLogView"]


class DeltaLogView:
    """The Delta's poses, reference marker and caption of a run log at the frame ``times``."""

    def __init__(self, model, log, times: np.ndarray):
        from pamtwin.config import to_plain
        setup = load_delta()
        logged = log.json_meta("params") or {}
        logged = logged.get("mechanics", logged.get("delta"))      # "delta" in logs before robots were data
        if logged is not None and logged != to_plain(setup.delta):
            raise RenderError(f"{log.path}: its Delta parameters differ from models/delta/params/ideal.yaml's; "
                              f"drawing a Delta of other dimensions from its log is not built")
        d = read_delta(log)
        if d is None:
            raise RenderError(f"{log.path}: no /pam/plate topic (not a Delta run log)")
        self.chains = ClosedChains(model, setup.delta.kinematics())
        t = d.plate["t_s"]
        ref = np.stack([np.interp(times, t, d.plate[f]) for f in ("x_ref_m", "y_ref_m", "z_ref_m")], 1)
        x = np.stack([np.interp(times, t, d.plate[f]) for f in ("x_m", "y_m", "z_m")], 1)
        self.err_mm = 1e3 * np.linalg.norm(x - ref, axis=1)
        self.ref_world = ref + self.chains.base_pos

    def qpos(self, theta) -> np.ndarray:
        return self.chains.qpos(theta)

    def marker(self, i: int):
        return self.ref_world[i]

    def caption(self, i: int, pressures_pa, atm: float) -> str:
        return (f"plate error {self.err_mm[i]:.2f} mm  axis 1: {(pressures_pa[0] - atm) / 1e5:.2f} / "
                f"{(pressures_pa[1] - atm) / 1e5:.2f} bar")

