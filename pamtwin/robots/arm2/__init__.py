"""The 2-DOF planar PAM arm's own code: the 2-link inverse dynamics of the controller's computed torque.

The classical planar two-link arm (e.g. Spong, Hutchinson & Vidyasagar,
*Robot Modeling and Control*, sec. 7.4), in the arm's conventions: both
joints turn about -y, a positive angle lifts the tip, 0 is the upper arm
horizontal and the forearm in line with it.  Link ``i`` has mass ``m_i``, its
centre of mass ``c_i`` along the link from its joint, inertia ``I_i`` about
that centre; the payload is a point mass at ``tip_m`` on the forearm.  With
``s = q1 + q2``:

* ``M11 = I1 + I2' + m1 c1^2 + m2' (l1^2 + c2'^2 + 2 l1 c2' cos q2)``,
  ``M12 = I2' + m2' (c2'^2 + l1 c2' cos q2)``, ``M22 = I2' + m2' c2'^2``,
  where the forearm and payload are lumped (``m2' = m2 + m_p``, ``c2'`` their
  centre, ``I2'`` their inertia about it);
* ``h = m2' l1 c2' sin q2``, Coriolis ``C qd = (-h (2 qd1 qd2 + qd2^2), h qd1^2)``;
* gravity ``g1 = (m1 c1 + m2' l1) g cos q1 + m2' c2' g cos s``,
  ``g2 = m2' c2' g cos s``;
* ``tau = M qdd + C qd + g + b qd``.

``tests/test_arm2.py`` checks it against MuJoCo's own inverse dynamics of
``models/arm2/arm2.xml``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

import numpy as np

from pamtwin.errors import ParameterError

__all__ = ["TwoLinkModel", "nominal_model"]


@dataclasses.dataclass(frozen=True)
class TwoLinkModel:
    upper_arm_m: float
    upper_mass_kg: float
    upper_com_m: float
    upper_inertia_kg_m2: float
    fore_mass_kg: float
    fore_com_m: float
    fore_inertia_kg_m2: float
    tip_m: float
    viscous_nm_s_rad: float = 0.0
    payload_kg: float = 0.0
    gravity_m_s2: float = 9.81

    def with_payload(self, payload_kg: float) -> "TwoLinkModel":
        return dataclasses.replace(self, payload_kg=float(payload_kg))

    def _fore(self) -> tuple[float, float, float]:
        """The forearm and the payload lumped: mass, centre from the elbow, inertia about that centre."""
        m, mp = self.fore_mass_kg, self.payload_kg
        mt = m + mp
        c = (m * self.fore_com_m + mp * self.tip_m) / mt
        inertia = self.fore_inertia_kg_m2 + m * (self.fore_com_m - c) ** 2 + mp * (self.tip_m - c) ** 2
        return mt, c, inertia

    @property
    def arm_inertia_kg_m2(self) -> np.ndarray:
        """The diagonal of ``M`` at ``q2 = 0`` (for the cascade without coupling)."""
        return np.diag(self.mass_matrix([0.0, 0.0]))

    def mass_matrix(self, q) -> np.ndarray:
        l1, m1, c1, i1 = self.upper_arm_m, self.upper_mass_kg, self.upper_com_m, self.upper_inertia_kg_m2
        m2, c2, i2 = self._fore()
        cq = math.cos(float(q[1]))
        m12 = i2 + m2 * (c2 * c2 + l1 * c2 * cq)
        return np.array([[i1 + i2 + m1 * c1 * c1 + m2 * (l1 * l1 + c2 * c2 + 2 * l1 * c2 * cq), m12],
                         [m12, i2 + m2 * c2 * c2]])

    def gravity_torque_nm(self, q) -> np.ndarray:
        l1, m1, c1 = self.upper_arm_m, self.upper_mass_kg, self.upper_com_m
        m2, c2, _ = self._fore()
        g = self.gravity_m_s2
        q1, s = float(q[0]), float(q[0]) + float(q[1])
        g2 = m2 * c2 * g * math.cos(s)
        return np.array([(m1 * c1 + m2 * l1) * g * math.cos(q1) + g2, g2])

    def inverse_dynamics(self, theta, thetadot, thetaddot) -> np.ndarray:
        q, qd, qdd = (np.asarray(x, float).reshape(2) for x in (theta, thetadot, thetaddot))
        m2, c2, _ = self._fore()
        h = m2 * self.upper_arm_m * c2 * math.sin(q[1])
        coriolis = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
        return self.mass_matrix(q) @ qdd + coriolis + self.gravity_torque_nm(q) + self.viscous_nm_s_rad * qd


def nominal_model(mechanics: Mapping[str, Any], gravity_m_s2: float, payload_kg: float = 0.0) -> TwoLinkModel:
    """The controller's model from a parameter file's ``mechanics`` section (every field required, > 0)."""
    names = [f.name for f in dataclasses.fields(TwoLinkModel) if f.name not in ("payload_kg", "gravity_m_s2")]
    for k in mechanics:
        if k not in names:
            raise ParameterError(f"mechanics.{k}: unknown key; allowed: {', '.join(names)}")
    vals = {}
    for k in names:
        v = mechanics.get(k, 0.0 if k == "viscous_nm_s_rad" else None)
        if isinstance(v, Mapping):
            v = v.get("value")
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v < 0 or \
                (v == 0 and k != "viscous_nm_s_rad"):
            raise ParameterError(f"mechanics.{k} = {v!r}: must be a number > 0")
        vals[k] = float(v)
    return TwoLinkModel(**vals, payload_kg=payload_kg, gravity_m_s2=gravity_m_s2)
