"""Generalized Predictive Control (GPC) of the computed-torque double integrator.

Notes
-----
Chikh et al. (2010), Section III-C, eqs. (25)-(36).

* CARIMA model (25) with ``C = 1`` and no extra delay (``d = 0``; the unit
  delay is the ``u(t-1)`` of eq. 25): ``A(z^-1) y(t) = B(z^-1) u(t-1) +
  e(t)/Delta``.  Defaults (paper, Ts = 1 ms): ``A = 1 - 2 z^-1 + z^-2``,
  ``B = 5e-7 (1 + z^-1)``, i.e. the ZOH double integrator ``B = Ts^2/2 (1 +
  z^-1)``; ``lambda = 0.09``.
* Diophantine equation (27) ``1 = E_j(z^-1) Atilde(z^-1) + z^-j F_j(z^-1)``
  with ``Atilde = Delta A`` (the paper prints ``A_j A``; ``E_j`` is meant),
  solved by the usual recursion ``E_1 = 1``, ``F_1 = z (1 - Atilde)``,
  ``E_{j+1} = E_j + f_{j,0} z^-j``, ``F_{j+1} = z (F_j - f_{j,0} Atilde)``.
* Predictions (29)-(32): ``y = G du + f`` with ``G_j = E_j B``; ``G`` holds
  the step-response coefficients, ``f`` the free response from ``F_j y(t)``
  and the past increments (``G'`` of eq. 31).
* Cost (33) with ``N2 = Nu = N``; the paper takes ``N1 = 0``, whose j = 0
  term ``(y(t) - w(t))^2`` does not depend on the decision variables, so
  the predictions ``j = 1..N`` are used (``w = [w(t+1) .. w(t+N)]``).
* Control (35)-(36): ``du(t) = K (w - f)``, ``K`` the first row of
  ``(G^T G + lambda I)^-1 G^T``; receding horizon; the output is ``v(t) =
  v(t-1) + du(t)``, the double-integrator input in rad/s^2.

Reference preview: with ``future_ref`` the known future reference fills
``w``; without it the current reference is held over the horizon.

Error units: with ``error_units='rad'`` the GPC's ``y``/``w`` are in rad.
With ``'deg'`` they are in degrees and the internal model gain is scaled,
``B_int = (180/pi) B``, so the prediction stays exact for ``v`` in rad/s^2;
this is the radian GPC with ``lambda_eff = lambda (pi/180)^2`` (cost (33)
multiplied by ``(180/pi)^2``), i.e. a much less penalised control effort.
With ``'deg-as-rad'`` the GPC is the radian design (``B`` unscaled: the
paper's ``B = Ts^2/2`` is a unit double integrator in its own units) fed
the error in degrees, its output taken as rad/s^2: the radian loop with a
57.3 times higher gain, the literal reading of a bench whose software
works in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import config_error
from .interop import python_control
from .threads import single_threaded

__all__ = ["diophantine", "GPCDesign", "RST", "GPCTransferFunctions", "design_gpc", "GPC",
           "closed_loop_characteristic"]

_DEG_PER_RAD = 180.0 / math.pi


def diophantine(a_tilde, n_steps: int):
    """Solve ``1 = E_j Atilde + z^-j F_j`` for ``j = 1..n_steps`` (eq. 27).

    Parameters
    ----------
    a_tilde : array_like
        Monic coefficients of ``Atilde(z^-1)`` in ascending powers of ``z^-1``.
    n_steps : int
        Largest ``j``.

    Returns
    -------
    E : list of ndarray
        ``E[j-1]`` has ``j`` coefficients (degree ``j - 1``).
    F : list of ndarray
        ``F[j-1]`` has ``len(a_tilde) - 1`` coefficients (degree ``na``).
    """
    at = np.asarray(a_tilde, dtype=float)
    if at.ndim != 1 or at.size < 2 or at[0] != 1.0:
        raise config_error("a_tilde", a_tilde, "a monic polynomial (first coefficient 1) of degree >= 1")
    if n_steps < 1:
        raise config_error("n_steps", n_steps, "an integer >= 1")
    E = [np.array([1.0])]
    F = [-at[1:].copy()]
    for _ in range(1, n_steps):
        f0 = F[-1][0]
        E.append(np.append(E[-1], f0))
        shifted = np.append(F[-1][1:], 0.0)
        F.append(shifted - f0 * at[1:])
    return E, F


@dataclass(frozen=True)
class GPCDesign:
    """Matrices of a GPC design (eqs. 30-36), in the GPC's internal units.

    Attributes
    ----------
    G : ndarray, shape (N, N)
        Dynamic matrix (step-response coefficients), eq. (32).
    F : ndarray, shape (N, na + 1)
        Free-response coefficients on ``y(t), y(t-1), ...``.
    Gp : ndarray, shape (N, nb)
        Free-response coefficients on ``du(t-1), du(t-2), ...`` (``G'``).
    K : ndarray, shape (N,)
        First row of ``(G^T G + lambda I)^-1 G^T`` (eq. 36).
    a, b : ndarray
        Internal ``A`` and ``B`` polynomials (``B`` scaled for 'deg').
    lam : float
        Control weighting ``lambda``.
    scale : float
        Output scale (1 for 'rad', 180/pi for 'deg').
    """

    G: np.ndarray
    F: np.ndarray
    Gp: np.ndarray
    K: np.ndarray
    a: np.ndarray
    b: np.ndarray
    lam: float
    scale: float

    def rst(self) -> "RST":
        """The control law (36) as polynomials in ``z^-1``.

        ``S(z^-1) du(t) = -R(z^-1) y(t) + T . w``, with ``S = [1, K Gp]``,
        ``R = K F`` and ``T = K`` acting on ``w = [w(t+1) .. w(t+N)]``
        (without preview ``w`` holds ``w(t)``, so ``T`` reduces to ``sum(K)``);
        ``du = (1 - z^-1) v`` and ``y``, ``w`` in the GPC's units.
        """
        S = np.concatenate([[1.0], self.K @ self.Gp]) if self.Gp.size else np.array([1.0])
        return RST(R=self.K @ self.F, S=S, T=self.K.copy())

    def to_transfer_functions(self, sample_time_s: float = 1e-3) -> "GPCTransferFunctions":
        """python-control discrete transfer functions of the GPC loop (no preview).

        ``controller`` is ``v = C(z) (w - y)`` only where ``R`` sums to ``T``
        (true for the CARIMA GPC); here the two-degree-of-freedom form is
        returned: ``feedback = R / (Delta S)`` (from ``-y`` to ``v``),
        ``reference = sum(K) / (Delta S)`` (from ``w`` to ``v``), the plant
        ``B z^-1 / A`` (from ``v`` to ``y``) and the position closed loop
        ``y / w``.  Polynomials in ``z^-1`` are turned into ``z`` by padding
        to a common degree.
        """
        control = python_control()
        r = self.rst()
        delta_s = np.convolve(r.S, [1.0, -1.0])
        plant_num = np.concatenate([[0.0], self.b])          # z^-1 B
        feedback = _tf_zinv(control, r.R, delta_s, sample_time_s)
        reference = _tf_zinv(control, [float(np.sum(r.T))], delta_s, sample_time_s)
        plant = _tf_zinv(control, plant_num, self.a, sample_time_s)
        char, _ = closed_loop_characteristic(self)
        closed = _tf_zinv(control, np.convolve(plant_num, [float(np.sum(r.T))]), char, sample_time_s)
        return GPCTransferFunctions(feedback=feedback, reference=reference, plant=plant, closed_loop=closed)


class RST(NamedTuple):
    """Polynomials of the GPC law in ascending powers of ``z^-1`` (see :meth:`GPCDesign.rst`)."""
    R: np.ndarray
    S: np.ndarray
    T: np.ndarray


class GPCTransferFunctions(NamedTuple):
    """python-control transfer functions of a GPC loop (see :meth:`GPCDesign.to_transfer_functions`)."""
    feedback: object
    reference: object
    plant: object
    closed_loop: object


def _tf_zinv(control, num, den, dt: float):
    """Transfer function of ``num(z^-1) / den(z^-1)`` (ascending powers) in powers of ``z``."""
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    n = max(num.size, den.size)
    # multiply through by z^(n-1): the ascending z^-1 coefficients become descending z coefficients
    return control.tf(np.pad(num, (0, n - num.size)), np.pad(den, (0, n - den.size)), dt)


#: The readings of the GPC's error (module docstring).
ERROR_UNITS = ("rad", "deg", "deg-as-rad")


@single_threaded
def design_gpc(a=(1.0, -2.0, 1.0), b=(5e-7, 5e-7), horizon: int = 100, lam: float = 0.09,
               error_units: str = "rad") -> GPCDesign:
    """Compute the GPC matrices (eqs. 27-36).

    Parameters
    ----------
    a : sequence of float
        Monic ``A(z^-1)`` coefficients.
    b : sequence of float
        ``B(z^-1)`` coefficients, output units per (rad/s^2) with ``y`` in rad.
    horizon : int
        ``N = N2 = Nu`` (samples).
    lam : float
        ``lambda >= 0`` of cost (33).
    error_units : {'rad', 'deg', 'deg-as-rad'}
        Units of the GPC's ``y`` and ``w`` (see module docstring).

    Returns
    -------
    GPCDesign
    """
    if error_units not in ERROR_UNITS:
        raise config_error("error_units", error_units, "'rad', 'deg' or 'deg-as-rad'")
    if not (isinstance(horizon, (int, np.integer)) and horizon >= 1):
        raise config_error("horizon", horizon, "an integer >= 1")
    if not (math.isfinite(lam) and lam >= 0):
        raise config_error("lam", lam, "a finite number >= 0")
    a = np.asarray(a, dtype=float)
    if a.ndim != 1 or a.size < 1 or a[0] != 1.0:
        raise config_error("a", a.tolist(), "a monic polynomial with a[0] == 1")
    scale = 1.0 if error_units == "rad" else _DEG_PER_RAD
    # 'deg' keeps the prediction exact (B in degrees per rad/s^2); 'deg-as-rad' keeps the unit B
    b = np.asarray(b, dtype=float) * (scale if error_units == "deg" else 1.0)
    if b.ndim != 1 or b.size < 1 or not np.any(b):
        raise config_error("b", b.tolist(), "a non-zero polynomial")
    N = int(horizon)
    a_tilde = np.convolve(a, [1.0, -1.0])
    E, F = diophantine(a_tilde, N)
    nb = b.size
    g_steps = np.convolve(E[-1], b)[:N]  # g_0..g_{N-1}: same for all j (E_j is a prefix of E_N)
    G = np.zeros((N, N))
    Gp = np.zeros((N, max(nb - 1, 0)))
    for j in range(1, N + 1):
        gj = np.convolve(E[j - 1], b)
        G[j - 1, :j] = g_steps[:j][::-1]
        for m in range(nb - 1):
            Gp[j - 1, m] = gj[j + m] if j + m < gj.size else 0.0
    H = G.T @ G + lam * np.eye(N)
    K = np.linalg.solve(H, G.T)[0]
    return GPCDesign(G=G, F=np.vstack(F), Gp=Gp, K=K, a=a, b=b, lam=float(lam), scale=scale)


def closed_loop_characteristic(design: GPCDesign):
    """Closed-loop characteristic polynomial and poles of GPC + CARIMA plant.

    Parameters
    ----------
    design : GPCDesign
        GPC design; the plant is its own (exact) CARIMA model.

    Returns
    -------
    coeffs : ndarray
        ``Atilde (1 + z^-1 S) + z^-1 B R`` in ascending powers of ``z^-1``.
    poles : ndarray
        Closed-loop poles in the z-plane (the reference preview does not
        change them; it only enters the feedforward).

    Notes
    -----
    The control law (36) is ``du(t) (1 + z^-1 S) = -R y(t) + K w`` with
    ``S_m = K Gp[:, m]`` and ``R_i = K F[:, i]``.
    """
    d = design
    a_tilde = np.convolve(d.a, [1.0, -1.0])
    S = np.concatenate([[1.0], d.K @ d.Gp]) if d.Gp.size else np.array([1.0])
    Rp = d.K @ d.F
    c1 = np.convolve(a_tilde, S)
    c2 = np.concatenate([[0.0], np.convolve(d.b, Rp)])
    L = max(c1.size, c2.size)
    c = np.zeros(L)
    c[: c1.size] += c1
    c[: c2.size] += c2
    return c, np.roots(c)


class GPC:
    """Receding-horizon GPC position controller (outputs ``v`` in rad/s^2).

    Parameters
    ----------
    horizon : int
        ``N = N2 = Nu`` in samples.
    lam : float
        Control weighting ``lambda`` (0.09).
    a, b : sequence of float
        CARIMA polynomials (defaults: paper double integrator at 1 ms).
    error_units : {'rad', 'deg'}
        Units of the GPC's ``y``/``w`` (see module docstring).
    preview : bool
        Whether to use ``future_ref_rad`` when given (default True).
    v_limit_rad_s2 : float or None
        Optional symmetric clip of ``v``; the clipped value is what enters
        the increment history (so the free response stays consistent).

    Notes
    -----
    Eqs. (25)-(36); see the module docstring.
    """

    def __init__(self, horizon: int = 100, lam: float = 0.09, a=(1.0, -2.0, 1.0), b=(5e-7, 5e-7),
                 error_units: str = "rad", preview: bool = True,
                 v_limit_rad_s2: float | None = None) -> None:
        self.design = design_gpc(a, b, horizon, lam, error_units)
        if v_limit_rad_s2 is not None and not (v_limit_rad_s2 > 0):
            raise config_error("v_limit_rad_s2", v_limit_rad_s2, "None or a number > 0")
        self.horizon = int(horizon)
        self.preview = bool(preview)
        self.v_limit_rad_s2 = v_limit_rad_s2
        self.reset()

    def reset(self, angle_rad: float = 0.0, v_rad_s2: float = 0.0) -> None:
        """Restart from rest at ``angle_rad`` with output ``v_rad_s2``."""
        d = self.design
        self._y = np.full(d.F.shape[1], angle_rad * d.scale)
        self._du = np.zeros(d.Gp.shape[1])
        self._v = float(v_rad_s2)
        # runtime form of eq. (36): du = K w - (K F) y_past - (K G') du_past, in plain floats
        self._kF = [float(x) for x in d.K @ d.F]
        self._kG = [float(x) for x in d.K @ d.Gp] if d.Gp.size else []
        self._ksum = float(np.sum(d.K))

    def reference_vector(self, angle_ref_rad: float, future_ref_rad=None) -> np.ndarray:
        """``w = [w(t+1) .. w(t+N)]`` in rad (held constant without preview)."""
        N = self.horizon
        if not self.preview or future_ref_rad is None:
            return np.full(N, float(angle_ref_rad))
        fr = np.asarray(future_ref_rad, dtype=float).ravel()
        if fr.size == 0:
            return np.full(N, float(angle_ref_rad))
        if fr.size >= N:
            return fr[:N].copy()
        return np.concatenate([fr, np.full(N - fr.size, fr[-1])])

    def free_response(self) -> np.ndarray:
        """Free response ``f`` (internal units) from the stored past."""
        d = self.design
        f = d.F @ self._y
        if d.Gp.size:
            f = f + d.Gp @ self._du
        return f

    def step(self, angle_ref_rad: float, angle_rad: float, future_ref_rad=None) -> float:
        """One GPC sample: returns ``v`` (rad/s^2).

        Parameters
        ----------
        angle_ref_rad : float
            Current reference ``w(t)``, rad.
        angle_rad : float
            Measured angle ``y(t)``, rad.
        future_ref_rad : array_like, optional
            ``w(t+1), w(t+2), ...`` in rad (padded with its last value,
            truncated to ``N``); used when ``preview`` is True.
        """
        d = self.design
        ys = self._ys
        ys.insert(0, angle_rad * d.scale)
        ys.pop()
        if self.preview and future_ref_rad is not None and len(future_ref_rad) >= self.horizon:
            fr = future_ref_rad if type(future_ref_rad) is np.ndarray and len(future_ref_rad) == self.horizon \
                else np.asarray(future_ref_rad[:self.horizon], dtype=float)
            kw = float(d.K.dot(fr)) * d.scale
        elif self.preview and future_ref_rad is not None and len(future_ref_rad):
            kw = float(d.K @ self.reference_vector(angle_ref_rad, future_ref_rad)) * d.scale
        else:
            kw = self._ksum * angle_ref_rad * d.scale
        du = kw
        for k, y in zip(self._kF, ys):
            du -= k * y
        for k, x in zip(self._kG, self._dus):
            du -= k * x
        v = self._v + du
        if self.v_limit_rad_s2 is not None:
            v = min(self.v_limit_rad_s2, max(-self.v_limit_rad_s2, v))
            du = v - self._v
        self._v = v
        if self._dus:
            self._dus.insert(0, du)
            self._dus.pop()
        return v

    # past outputs and increments, kept as float lists for speed; arrays for inspection
    @property
    def _y(self) -> np.ndarray:
        return np.array(self._ys)

    @_y.setter
    def _y(self, value) -> None:
        self._ys = [float(x) for x in np.ravel(value)]

    @property
    def _du(self) -> np.ndarray:
        return np.array(self._dus)

    @_du.setter
    def _du(self, value) -> None:
        self._dus = [float(x) for x in np.ravel(value)]
