"""MuJoCo's inverse dynamics of the Delta along a path: the axis torques the full multibody model needs.

The model is a closed chain, so ``mj_inverse`` alone does not give the three
axis torques: with the constraints disabled it gives the generalized force
``f = M qacc + c - passive`` over all 21 degrees of freedom (axes, rod
joints, plate), and ``f = S^T tau + J_eq^T lambda`` (``S`` picks the axes,
``J_eq`` the 18 rows of the six connect equalities) is solved exactly for the
torques ``tau`` and the rod forces ``lambda``.  ``qvel`` and ``qacc`` of the
whole chain come from the assembled pose as a function of the joint angles,
differentiated along the path (central differences of step ``h`` rad).
Joint Coulomb friction (a constraint in MuJoCo) is left out, as it is of the
nominal model.  The rods' rotational inertia is in; the lumped model of
:mod:`controllers.delta` neglects it: that is what this comparison measures.
"""
from __future__ import annotations

import mujoco
import numpy as np

import pamtwin.twin.callbacks as callbacks
from pamtwin.robots.delta.trajectory import PlatePath
from pamtwin.robots.delta.twin import DeltaTwin

__all__ = ["mujoco_axis_torques"]


def mujoco_axis_torques(tw: DeltaTwin, path: PlatePath, payload_kg: float = 0.0, every: int = 1,
                        h: float = 1e-5) -> np.ndarray:
    """Axis torques (N m), one row per ``every``-th sample of ``path`` (which needs its joint references)."""
    m = _plain_model(tw)
    m.body_mass[m.body("payload").id] = max(payload_kg, 1e-6)
    m.body_inertia[m.body("payload").id] = [max(payload_kg, 1e-6) * 0.04 ** 2 / 6] * 3
    d = mujoco.MjData(m)
    mujoco.mj_setConst(m, d)
    nv = m.nv
    s = np.zeros((nv, 3))
    for k, a in enumerate(tw.dadr):
        s[a, k] = 1.0
    out = []
    for i in range(0, len(path.t_s), every):
        th, w, al = path.theta_rad[i], path.thetadot_rad_s[i], path.thetaddot_rad_s2[i]
        q0 = tw.assembled_qpos(th)
        qp, qm = tw.assembled_qpos(th + h * w), tw.assembled_qpos(th - h * w)
        vp, vm = np.empty(nv), np.empty(nv)
        mujoco.mj_differentiatePos(m, vp, h, q0, qp)
        mujoco.mj_differentiatePos(m, vm, h, qm, q0)
        qvel = (vp + vm) / 2
        curv = (vp - vm) / h                       # d2q along thetadot
        jq = np.empty((nv, 3))                     # dq/dtheta
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            a, b = np.empty(nv), np.empty(nv)
            mujoco.mj_differentiatePos(m, a, h, q0, tw.assembled_qpos(th + e))
            mujoco.mj_differentiatePos(m, b, h, tw.assembled_qpos(th - e), q0)
            jq[:, k] = (a + b) / 2
        qacc = jq @ al + curv
        d.qpos[:], d.qvel[:], d.qacc[:] = q0, qvel, qacc
        # the equality rows at this pose
        m.opt.disableflags = 0
        mujoco.mj_forward(m, d)
        eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        jeq = d.efc_J.reshape(d.nefc, nv)[eq]
        d.qacc[:] = qacc
        m.opt.disableflags = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        mujoco.mj_inverse(m, d)
        f = d.qfrc_inverse.copy()
        sol = np.linalg.solve(np.hstack([s, jeq.T]), f)
        out.append(sol[:3])
    m.opt.disableflags = 0
    return np.array(out)


def _plain_model(tw: DeltaTwin) -> mujoco.MjModel:
    """The Delta's model without the twin's PAM physics (a plain compile of the same files)."""
    with callbacks.hooks_removed():   # a compile must not run with the hooks set (see pamtwin.twin.callbacks)
        return mujoco.MjModel.from_xml_path(str(tw.model_path))
