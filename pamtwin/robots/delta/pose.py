"""The Delta's closed chains assembled at any joint angles: the full ``qpos`` a pose needs (twin, render, play).

A Delta's pose is not its three joint angles alone: the six rods' universal joints and the plate's free
joint follow from them through the kinematics (:func:`pamtwin.robots.delta.kinematics.forward`).
:class:`ClosedChains` reads the model's layout once (joint addresses, each rod's reference frame) and
writes the assembled ``qpos`` of any angles; the twin resets with it, and a log render poses the model
with it without any physics.
"""
from __future__ import annotations

import math
from typing import Sequence

import mujoco
import numpy as np

from pamtwin.errors import ParameterError
from pamtwin.robots.delta.kinematics import DeltaGeometry, forward
from pamtwin.robots.delta.params import AXES

__all__ = ["ClosedChains"]


class ClosedChains:
    """The assembled ``qpos`` of a Delta model at joint angles ``theta`` (rods and plate solved)."""

    def __init__(self, model: mujoco.MjModel, geometry: DeltaGeometry):
        m = model
        self.model, self.geometry = m, geometry
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, a) for a in AXES]
        if min(jid) < 0:
            raise ParameterError(f"model: needs the hinge joints {', '.join(AXES)}")
        self.qadr = [int(m.jnt_qposadr[j]) for j in jid]
        self.dadr = [int(m.jnt_dofadr[j]) for j in jid]
        self.plate_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "plate")
        self.plate_qadr = int(m.jnt_qposadr[m.body_jntadr[self.plate_body]])
        self.base_pos = np.array(m.body_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base")])
        self._rods = []   # (pin qpos address, reference frame of the rod in its upper arm, axis index)
        for k in range(3):
            for j in ("a", "b"):
                b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"rod_{k + 1}_{j}")
                r0 = np.empty(9)
                mujoco.mju_quat2Mat(r0, m.body_quat[b])
                self._rods.append((int(m.jnt_qposadr[m.body_jntadr[b]]), r0.reshape(3, 3), k))

    def qpos(self, theta: Sequence[float]) -> np.ndarray:
        th = np.asarray(theta, float).reshape(3)
        g = self.geometry
        p = forward(g, th)
        q = np.array(self.model.qpos0)
        for k in range(3):
            q[self.qadr[k]] = th[k]
        e = p[None, :] + g.plate_radius_m * g.radial - (g.base_radius_m * g.radial + g.upper_arm_m * (
            np.cos(th)[:, None] * g.radial - np.sin(th)[:, None] * np.array([0, 0, 1.0])))
        for adr, r0, k in self._rods:
            c, s = math.cos(g.azimuths_rad[k]), math.sin(g.azimuths_rad[k])
            rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
            ct, st = math.cos(th[k]), math.sin(th[k])
            ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
            v = r0.T @ ((rz @ ry).T @ (e[k] / np.linalg.norm(e[k])))    # the rod's direction in its reference frame
            q2 = math.asin(max(-1.0, min(1.0, v[0])))
            q1 = math.atan2(-v[1], v[2])
            q[adr], q[adr + 1] = q1, q2
        q[self.plate_qadr:self.plate_qadr + 3] = p + self.base_pos
        q[self.plate_qadr + 3:self.plate_qadr + 7] = [1.0, 0.0, 0.0, 0.0]
        return q
