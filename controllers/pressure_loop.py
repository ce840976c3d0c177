"""The H-infinity pressure loop at run time, and the data of its design (no cvxpy here).

What a closed-loop run needs of the synthesis of :mod:`controllers.hinf`,
without the solver stack (cvxpy and its SDP solvers) that the synthesis
imports:

* :class:`LMIRegion`, :class:`HinfPlant`, :func:`closed_loop_matrices` and
  :class:`HinfResult`: the problem and its answer, as plain numpy data;
* :class:`PressureLoop`: the discrete controller of one muscle, at 1 kHz;
* :func:`design_pressure_loop`: the design for a region and a period.  The
  paper's disk (centre -100, radius 15 rad/s) at 1 ms for the plant of
  eq. (37), the cascade's default, ships with the package
  (``controllers/deploy/hinf_paper_disk_1ms.json``, written by
  :func:`controllers.hinf.write_shipped_design`; a test pins it to a fresh
  synthesis), so a run with it imports no cvxpy and solves no LMI; any other
  region or period is synthesized (:func:`controllers.hinf.synthesize_hinf`,
  which imports cvxpy then).

Every name here is also importable from :mod:`controllers.hinf` and
:mod:`controllers`, where it was defined before.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field, replace
from importlib import resources

import numpy as np

from .errors import config_error
from .interop import python_control

__all__ = [
    "LMIRegion",
    "HinfPlant",
    "HinfResult",
    "closed_loop_matrices",
    "PressureLoop",
    "SHIPPED_DESIGN",
    "design_pressure_loop",
    "shipped_design",
    "design_to_dict",
    "design_from_dict",
]

#: The shipped design of the paper's disk at 1 ms (a file of the package's ``deploy`` folder).
SHIPPED_DESIGN = "hinf_paper_disk_1ms.json"


def _block_diag(*blocks: np.ndarray) -> np.ndarray:
    """Block-diagonal stack of 2-D arrays (``scipy.linalg.block_diag``, without importing SciPy)."""
    rows = sum(b.shape[0] for b in blocks)
    cols = sum(b.shape[1] for b in blocks)
    out = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        out[r:r + b.shape[0], c:c + b.shape[1]] = b
        r += b.shape[0]
        c += b.shape[1]
    return out


# =========================================================================== regions
@dataclass(frozen=True)
class LMIRegion:
    """LMI region ``{z : alpha + z beta + conj(z) beta^T < 0}`` (eq. 11).

    Parameters
    ----------
    alpha : ndarray, shape (m, m)
        Symmetric matrix.
    beta : ndarray, shape (m, m)
        Real matrix.
    max_real : float
        Upper bound of ``Re z`` over the region (used to reject regions that
        leave the open left half plane).
    description : str
        Human-readable description.

    Notes
    -----
    Use the constructors :meth:`disk`, :meth:`half_plane`, :meth:`sector`
    and :meth:`intersect` (or ``&``).
    """

    alpha: np.ndarray
    beta: np.ndarray
    max_real: float
    description: str = ""

    def __post_init__(self) -> None:
        a = np.atleast_2d(np.asarray(self.alpha, dtype=float))
        b = np.atleast_2d(np.asarray(self.beta, dtype=float))
        if a.shape != b.shape or a.shape[0] != a.shape[1]:
            raise config_error("alpha/beta", (a.shape, b.shape), "square matrices of the same shape")
        if not np.allclose(a, a.T):
            raise config_error("alpha", a.tolist(), "a symmetric matrix")
        object.__setattr__(self, "alpha", a)
        object.__setattr__(self, "beta", b)

    # ---------------------------------------------------------------- constructors
    @classmethod
    def disk(cls, center: float = -100.0, radius: float = 15.0) -> "LMIRegion":
        """Open disk of centre ``(center, 0)`` and ``radius`` in rad/s (eq. 12)."""
        if not (math.isfinite(center) and math.isfinite(radius) and radius > 0):
            raise config_error("radius", radius, "a finite number > 0 with a finite center")
        q = -float(center)
        r = float(radius)
        return cls(
            np.array([[-r, q], [q, -r]]),
            np.array([[0.0, 1.0], [0.0, 0.0]]),
            max_real=center + r,
            description=f"disk(center={center}, radius={r})",
        )

    @classmethod
    def half_plane(cls, a: float) -> "LMIRegion":
        """Half plane ``Re z < -a`` (``a`` in rad/s; ``a > 0`` for a decay rate)."""
        if not math.isfinite(a):
            raise config_error("a", a, "a finite number")
        return cls(np.array([[2.0 * a]]), np.array([[1.0]]), max_real=-float(a),
                   description=f"half_plane(Re z < {-a})")

    @classmethod
    def sector(cls, theta_rad: float) -> "LMIRegion":
        """Conic sector ``|Im z| < -Re z tan(theta)`` with apex at the origin.

        Parameters
        ----------
        theta_rad : float
            Half-angle measured from the negative real axis, in (0, pi/2) rad.
            Poles in it have damping ratio ``> cos(theta)``.
        """
        if not (0.0 < theta_rad < math.pi / 2):
            raise config_error("theta_rad", theta_rad, "a half-angle in (0, pi/2) rad")
        s, c = math.sin(theta_rad), math.cos(theta_rad)
        return cls(np.zeros((2, 2)), np.array([[s, c], [-c, s]]), max_real=0.0,
                   description=f"sector(theta={theta_rad:.4g} rad)")

    @classmethod
    def intersect(cls, *regions: "LMIRegion") -> "LMIRegion":
        """Intersection of regions (block-diagonal ``alpha`` and ``beta``)."""
        if not regions:
            raise config_error("regions", regions, "at least one LMIRegion")
        return cls(
            _block_diag(*[r.alpha for r in regions]),
            _block_diag(*[r.beta for r in regions]),
            max_real=min(r.max_real for r in regions),
            description=" & ".join(r.description for r in regions),
        )

    def __and__(self, other: "LMIRegion") -> "LMIRegion":
        return LMIRegion.intersect(self, other)

    # ---------------------------------------------------------------- queries
    @property
    def order(self) -> int:
        """Size ``m`` of the characteristic function."""
        return self.alpha.shape[0]

    def characteristic(self, z: complex) -> np.ndarray:
        """Hermitian matrix ``f_D(z) = alpha + z beta + conj(z) beta^T`` (eq. 11)."""
        return self.alpha + z * self.beta + np.conj(z) * self.beta.T

    def margin(self, z: complex) -> float:
        """Largest eigenvalue of ``f_D(z)``; negative inside the region."""
        return float(np.max(np.linalg.eigvalsh(self.characteristic(z))))

    def contains(self, z: complex, tol: float = 0.0) -> bool:
        """Whether ``z`` lies in the region (``margin(z) < tol``)."""
        return self.margin(z) < tol

    def tightened(self, eps: float) -> "LMIRegion":
        """Sub-region ``alpha + eps I + z beta + conj(z) beta^T < 0`` (``eps >= 0``)."""
        return LMIRegion(self.alpha + eps * np.eye(self.order), self.beta, self.max_real,
                         self.description + f" tightened by {eps:.3g}")


# =========================================================================== plant
@dataclass(frozen=True)
class HinfPlant:
    """Generalised plant of eq. (13) with ``D22 = 0``.

    Parameters
    ----------
    A, B1, B2, C1, C2, D11, D12, D21 : ndarray
        State-space matrices; shapes ``(n,n)``, ``(n,m1)``, ``(n,m2)``,
        ``(p1,n)``, ``(p2,n)``, ``(p1,m1)``, ``(p1,m2)``, ``(p2,m1)``.
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray

    def __post_init__(self) -> None:
        for name in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21"):
            m = np.atleast_2d(np.asarray(getattr(self, name), dtype=float))
            if not np.all(np.isfinite(m)):
                raise config_error(name, m.tolist(), "finite entries")
            object.__setattr__(self, name, m)
        n = self.A.shape[0]
        m1, m2 = self.B1.shape[1], self.B2.shape[1]
        p1, p2 = self.C1.shape[0], self.C2.shape[0]
        expected = {
            "A": (n, n), "B1": (n, m1), "B2": (n, m2), "C1": (p1, n), "C2": (p2, n),
            "D11": (p1, m1), "D12": (p1, m2), "D21": (p2, m1),
        }
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise config_error(name, getattr(self, name).shape, f"shape {shape}")

    @classmethod
    def paper_pressure_plant(cls) -> "HinfPlant":
        """Feedback-linearized pressure plant of eq. (37).

        ``x' = u + b``; ``e = (b - x, u)``; ``y = x + v`` with ``w = (b, v)``.
        """
        return cls(
            A=[[0.0]], B1=[[1.0, 0.0]], B2=[[1.0]],
            C1=[[-1.0], [0.0]], C2=[[1.0]],
            D11=[[1.0, 0.0], [0.0, 0.0]], D12=[[0.0], [1.0]], D21=[[0.0, 1.0]],
        )

    @property
    def n(self) -> int:
        """Plant order."""
        return self.A.shape[0]


def closed_loop_matrices(plant: HinfPlant, AK, BK, CK, DK):
    """Closed-loop ``(Acl, Bcl, Ccl, Dcl)`` of plant and ``u = K y`` (text after eq. 14).

    Parameters
    ----------
    plant : HinfPlant
        Generalised plant.
    AK, BK, CK, DK : ndarray
        Controller state-space matrices (eq. 14).

    Returns
    -------
    tuple of ndarray
        ``Acl, Bcl, Ccl, Dcl``.
    """
    p = plant
    Acl = np.block([[p.A + p.B2 @ DK @ p.C2, p.B2 @ CK], [BK @ p.C2, AK]])
    Bcl = np.vstack([p.B1 + p.B2 @ DK @ p.D21, BK @ p.D21])
    Ccl = np.hstack([p.C1 + p.D12 @ DK @ p.C2, p.D12 @ CK])
    Dcl = p.D11 + p.D12 @ DK @ p.D21
    return Acl, Bcl, Ccl, Dcl


# =========================================================================== result
@dataclass(frozen=True)
class HinfResult:
    """Result of :func:`synthesize_hinf`.

    Attributes
    ----------
    gamma : float
        H-infinity bound certified by the returned controller (stage 2).
    gamma_opt : float
        Optimal value of stage 1 (tightened region, no conditioning guard).
    AK, BK, CK, DK : ndarray
        Continuous controller ``u = K(s) y``.
    AKd, BKd, CKd, DKd : ndarray
        Tustin discretisation of the controller at ``sample_time_s``.
    closed_loop_poles : ndarray
        Continuous closed-loop poles (rad/s).
    discrete_closed_loop_poles : ndarray
        Poles of the discrete controller with the ZOH plant.
    discrete_equivalent_poles : ndarray
        ``log(z) / T`` of the discrete poles (rad/s).
    discrete_poles_in_region : bool
        Whether the discrete-equivalent poles lie in the requested region.
    sample_time_s : float
        Sampling period used for the discretisation, s.
    region : LMIRegion or None
        Requested (un-tightened) region.
    coupling_beta : float
        ``beta`` used in ``[[R, beta I], [beta I, S]] >= 0`` at stage 2.
    solver : str
        Solver that produced the stage-2 solution.
    """

    gamma: float
    gamma_opt: float
    AK: np.ndarray
    BK: np.ndarray
    CK: np.ndarray
    DK: np.ndarray
    AKd: np.ndarray
    BKd: np.ndarray
    CKd: np.ndarray
    DKd: np.ndarray
    closed_loop_poles: np.ndarray
    discrete_closed_loop_poles: np.ndarray
    discrete_equivalent_poles: np.ndarray
    discrete_poles_in_region: bool
    sample_time_s: float
    region: LMIRegion | None
    coupling_beta: float
    solver: str
    info: dict = field(default_factory=dict)

    def to_statespace(self, discrete: bool = False):
        """The controller ``u = K(s) y`` as a python-control ``StateSpace``.

        ``discrete=True`` gives the Tustin form run at 1 kHz (``dt =
        sample_time_s``).  Close it around the plant of eq. (37) with
        positive feedback, ``control.feedback(P, K, sign=+1)``, where ``P``
        maps ``u`` to ``y``: its poles are :attr:`closed_loop_poles`.
        """
        control = python_control()
        if discrete:
            return control.ss(self.AKd, self.BKd, self.CKd, self.DKd, self.sample_time_s)
        return control.ss(self.AK, self.BK, self.CK, self.DK)



# =========================================================================== runtime
class PressureLoop:
    """Discrete H-infinity pressure loop for one muscle (runs at 1 kHz).

    Parameters
    ----------
    result : HinfResult
        Synthesis result; its discrete matrices ``AKd..DKd`` are used.
    feedforward : bool, optional
        Add the reference derivative ``dp_ref/dt`` to the output (default True).
    rate_limit_pa_s : float or None, optional
        Optional symmetric clip of the output rate, Pa/s.

    Notes
    -----
    Sign convention: the error is ``e = p_ref - p`` (positive when the
    pressure is too low).  The synthesised controller follows the paper's
    ``u = K(s) y`` with ``y = x`` the pressure *deviation* ``x = p - p_ref``
    (eq. 37), so the controller input is ``y = -e`` and the output is::

        v = K(p - p_ref) + dp_ref/dt   [Pa/s]

    (``x' = v - dp_ref/dt = u``, so the feedforward makes the linearized
    deviation dynamics exactly those the controller was designed for).  If
    ``step`` gets no ``pressure_ref_rate_pa_s``, the rate is a backward
    difference of the reference (0 on the first call after ``reset``).
    """

    def __init__(self, result: HinfResult, feedforward: bool = True,
                 rate_limit_pa_s: float | None = None) -> None:
        self.A = np.asarray(result.AKd, dtype=float)
        self.B = np.asarray(result.BKd, dtype=float)
        self.C = np.asarray(result.CKd, dtype=float)
        self.D = np.asarray(result.DKd, dtype=float)
        if self.B.shape[1] != 1 or self.C.shape[0] != 1:
            raise config_error("result", (self.B.shape, self.C.shape), "a SISO controller (1 input, 1 output)")
        if rate_limit_pa_s is not None and not (rate_limit_pa_s > 0):
            raise config_error("rate_limit_pa_s", rate_limit_pa_s, "None or a number > 0")
        self.sample_time_s = result.sample_time_s
        self.feedforward = bool(feedforward)
        self.rate_limit_pa_s = rate_limit_pa_s
        self._scalar = self.A.shape == (1, 1)
        if self._scalar:
            self._a, self._b = float(self.A[0, 0]), float(self.B[0, 0])
            self._c, self._d = float(self.C[0, 0]), float(self.D[0, 0])
        self.reset()

    def reset(self) -> None:
        """Zero the controller state and forget the previous reference."""
        self.x = np.zeros(self.A.shape[0])
        self._xs = 0.0
        self._last_ref: float | None = None

    def step(self, pressure_ref_pa: float, pressure_pa: float,
             pressure_ref_rate_pa_s: float | None = None) -> float:
        """Advance one sample and return the desired pressure rate ``v`` in Pa/s.

        Parameters
        ----------
        pressure_ref_pa : float
            Reference pressure (absolute), Pa.
        pressure_pa : float
            Measured pressure (absolute), Pa.
        pressure_ref_rate_pa_s : float, optional
            Reference derivative for the feedforward, Pa/s.
        """
        y = pressure_pa - pressure_ref_pa
        if self._scalar:       # first-order controller (the paper's): plain floats
            u = self._c * self._xs + self._d * y
            self._xs = self._a * self._xs + self._b * y
        else:
            u = float((self.C @ self.x)[0] + self.D[0, 0] * y)
            self.x = self.A @ self.x + self.B[:, 0] * y
        if self.feedforward:
            if pressure_ref_rate_pa_s is None:
                rate = 0.0 if self._last_ref is None else (pressure_ref_pa - self._last_ref) / self.sample_time_s
            else:
                rate = float(pressure_ref_rate_pa_s)
            u += rate
        self._last_ref = float(pressure_ref_pa)
        if self.rate_limit_pa_s is not None:
            u = min(self.rate_limit_pa_s, max(-self.rate_limit_pa_s, u))
        return u



# =========================================================================== design data
_PLANT_KEYS = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")
_MATRICES = ("AK", "BK", "CK", "DK", "AKd", "BKd", "CKd", "DKd")
_POLES = ("closed_loop_poles", "discrete_closed_loop_poles", "discrete_equivalent_poles")
DESIGN_FORMAT = "pamtwin-hinf-design"


def _complex(z) -> dict:
    z = np.asarray(z, dtype=complex).ravel()
    return {"re": z.real.tolist(), "im": z.imag.tolist()}


def design_to_dict(result: HinfResult, plant: HinfPlant | None = None, provenance: dict | None = None) -> dict:
    """``result`` (synthesized for ``plant``, default eq. 37) as JSON-ready data.

    :func:`design_from_dict` reads it back exactly (JSON keeps every bit of a
    float); complex numbers are ``{"re": [...], "im": [...]}`` in the
    result's order.  ``provenance`` (e.g. the versions that solved it) is
    stored as given.
    """
    plant = HinfPlant.paper_pressure_plant() if plant is None else plant
    reg = result.region
    return {
        "format": DESIGN_FORMAT, "version": 1,
        "description": "H-infinity pressure controller u = K(s) y (Chikh et al. 2010, eqs. 10-24, 37): "
                       "continuous AK..DK, Tustin AKd..DKd at sample_time_s",
        "plant": {k: getattr(plant, k).tolist() for k in _PLANT_KEYS},
        "region": None if reg is None else {"description": reg.description, "alpha": reg.alpha.tolist(),
                                            "beta": reg.beta.tolist(), "max_real": float(reg.max_real)},
        "sample_time_s": float(result.sample_time_s),
        "gamma": float(result.gamma), "gamma_opt": float(result.gamma_opt),
        "coupling_beta": float(result.coupling_beta), "solver": result.solver,
        **{k: np.asarray(getattr(result, k), dtype=float).tolist() for k in _MATRICES},
        **{k: _complex(getattr(result, k)) for k in _POLES},
        "discrete_poles_in_region": bool(result.discrete_poles_in_region),
        "info": {k: (float(v) if isinstance(v, (int, float, np.floating)) else v) for k, v in result.info.items()},
        "provenance": dict(provenance or {}),
    }


def design_from_dict(doc: dict) -> tuple[HinfResult, HinfPlant]:
    """The :class:`HinfResult` and its plant from :func:`design_to_dict`'s data."""
    if not isinstance(doc, dict) or doc.get("format") != DESIGN_FORMAT or doc.get("version") != 1:
        raise config_error("format", doc.get("format") if isinstance(doc, dict) else type(doc).__name__,
                           f"a {DESIGN_FORMAT!r} document of version 1")
    plant = HinfPlant(**doc["plant"])
    reg = doc["region"]
    region = None if reg is None else LMIRegion(reg["alpha"], reg["beta"], reg["max_real"], reg["description"])
    result = HinfResult(
        gamma=float(doc["gamma"]), gamma_opt=float(doc["gamma_opt"]),
        **{k: np.asarray(doc[k], dtype=float) for k in _MATRICES},
        **{k: np.asarray(doc[k]["re"], dtype=float) + 1j * np.asarray(doc[k]["im"], dtype=float) for k in _POLES},
        discrete_poles_in_region=bool(doc["discrete_poles_in_region"]),
        sample_time_s=float(doc["sample_time_s"]), region=region,
        coupling_beta=float(doc["coupling_beta"]), solver=str(doc["solver"]), info=dict(doc.get("info", {})),
    )
    return result, plant


@functools.lru_cache(maxsize=1)
def _shipped_text() -> str:
    return resources.files(__package__).joinpath("deploy", SHIPPED_DESIGN).read_text(encoding="utf-8")


def _same_region(a: LMIRegion, b: LMIRegion) -> bool:
    return (a.alpha.shape == b.alpha.shape and np.array_equal(a.alpha, b.alpha) and np.array_equal(a.beta, b.beta)
            and a.max_real == b.max_real)


def shipped_design(region: LMIRegion | None = None, sample_time_s: float = 1e-3) -> HinfResult | None:
    """The shipped design where it answers the request, else ``None``.

    It answers the plant of eq. (37) with the region ``region`` (default
    the paper's disk; the same ``alpha``, ``beta``) at the period
    ``sample_time_s`` (within 1e-12 relative): the request of
    :func:`~controllers.hinf.synthesize_hinf` with its default margins.
    """
    result, _ = design_from_dict(json.loads(_shipped_text()))
    region = LMIRegion.disk() if region is None else region
    if result.region is None or not _same_region(region, result.region):
        return None
    if not (isinstance(sample_time_s, (int, float)) and math.isclose(sample_time_s, result.sample_time_s,
                                                                      rel_tol=1e-12, abs_tol=0.0)):
        return None
    return replace(result, region=region, info={**result.info, "source": f"controllers/deploy/{SHIPPED_DESIGN}"})


def design_pressure_loop(region: LMIRegion | None = None, sample_time_s: float = 1e-3) -> HinfResult:
    """The pressure loop's design for ``region`` at ``sample_time_s``: the shipped one, else a synthesis.

    The shipped design (:func:`shipped_design`: the paper's disk at 1 ms)
    needs no solver; any other request is
    :func:`controllers.hinf.synthesize_hinf` (cvxpy, imported then), with
    its errors.
    """
    shipped = shipped_design(region, sample_time_s)
    if shipped is not None:
        return shipped
    from .hinf import synthesize_hinf   # cvxpy only for a design that is not shipped
    return synthesize_hinf(region=region, sample_time_s=sample_time_s)
