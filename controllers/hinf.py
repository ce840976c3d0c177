"""Constrained H-infinity output-feedback synthesis with LMI pole placement.

Implements the multi-objective synthesis of Chilali & Gahinet (1996) used by
Chikh et al. (2010), Section III-B, eqs. (10)-(24), for a generic plant
(eq. 13, ``D22 = 0``)::

    x' = A x + B1 w + B2 u
    e  = C1 x + D11 w + D12 u
    y  = C2 x + D21 w

and a full-order controller ``u = K(s) y`` (eq. 14).  The default plant is
the feedback-linearized pressure integrator of eq. (37).

Notes
-----
*LMI regions* (eq. 11): ``D = {z : alpha + z beta + conj(z) beta^T < 0}``.
:class:`LMIRegion` offers the disk of eq. (12) (paper default centre -100,
radius 15), the half plane ``Re z < -a``, the conic sector
``{|Im z| < -Re z tan(theta)}`` and intersections (block-diagonal stacking
of ``alpha`` and ``beta``).

*Synthesis* (Theorem 1, eqs. 21-24): unknowns ``R, S, Ahat, Bhat, Chat, DK,
gamma``; constraints (21) ``[[R, I], [I, S]] > 0``, (22) the region LMI on
``Phi`` (eq. 24), (23) the bounded-real LMI obtained from eq. (16) by the
congruence ``diag(Pi2, I, I)`` with ``Pi2 = [[I, S], [0, N^T]]``.  The
controller is rebuilt by an SVD full-rank factorisation ``M N^T = I - R S``
and eq. (19) solved for ``BK``, ``CK`` then ``AK``.

*Conditioning guard* (why and what): at the exact optimum of ``gamma`` the
LMIs are only marginally feasible; ``[[R, I], [I, S]]`` tends to become
singular, i.e. ``I - R S`` -> singular, and ``M``, ``N`` (hence the
controller realisation) blow up, while closed-loop poles sit on the region
boundary.  We therefore solve in two stages:

1. minimise ``gamma`` over the region *tightened* by ``alpha -> alpha + eps I``
   (``eps = region_margin * ||alpha||``; for a disk this shrinks the radius
   by ``eps``, for a half plane it shifts it left by ``eps / 2``), giving
   ``gamma_opt``;
2. fix ``gamma = gamma_opt (1 + gamma_margin)`` and re-solve with the
   coupling constraint ``[[R, beta I], [beta I, S]] >= 0`` with ``beta = 1 +
   coupling_margin`` (which forces every eigenvalue of ``R S`` to be at least
   ``beta^2``, so ``I - R S`` stays invertible with eigenvalues
   ``<= 1 - beta^2``; the bound is invariant to state-coordinate changes),
   minimising ``trace(R) + trace(S)`` to keep the Lyapunov matrix bounded.
   If that is infeasible the coupling margin is halved (down to 1e-4).

The returned ``gamma`` is the stage-2 bound, which the returned controller
certifies (``||T_we||_inf <= gamma``); ``gamma_opt`` is the stage-1 value.

*Discretisation* for the 1 kHz loop: the controller is discretised with the
bilinear (Tustin) transform, which maps the stable left half plane onto the
unit disk (a stable controller stays stable), keeps the direct feedthrough
``DK`` and needs no pre-warping at these frequencies (closed-loop poles at
~100 rad/s, ``|s T| ~ 0.1``).  :func:`synthesize_hinf` then closes the loop
with the zero-order-hold discretisation of the plant (exact for the sampled
integrator) and reports the discrete poles, the continuous-equivalent poles
``log(z) / T`` and whether these lie in the (un-tightened) region; the
``|sT|`` ~ 0.1 mismatch moves them by a few percent (for the paper's plant
and disk they stay inside, see the tests).

*Run time*: the loop that runs the design (:class:`PressureLoop`) and the
data of the problem and its answer (:class:`LMIRegion`, :class:`HinfPlant`,
:class:`HinfResult`) live in :mod:`controllers.pressure_loop`, which imports
no cvxpy, and are re-exported here; so is the design of the paper's disk at
1 ms, shipped with the package (:func:`write_shipped_design` writes it).  This
module imports cvxpy only when a synthesis starts.

*Lower bound*: :func:`unconstrained_hinf_gamma` computes the optimal
unconstrained H-infinity level with the controller-free elimination LMIs of
Gahinet & Apkarian (1994) (``python-control``'s ``hinfsyn`` needs slycot,
which is not installed).  It is a different formulation and serves as an
independent lower bound for the constrained ``gamma``.
"""

from __future__ import annotations

import importlib
import math
import warnings

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar
from scipy.signal import cont2discrete

from .errors import SynthesisInfeasible, config_error
from .pressure_loop import (SHIPPED_DESIGN, HinfPlant, HinfResult, LMIRegion, PressureLoop, closed_loop_matrices,
                            design_to_dict)
from .threads import single_threaded


class _Cvxpy:
    """``cvxpy``, imported on first use: importing this module (or a name it re-exports) costs no cvxpy."""

    def __getattr__(self, name: str):
        module = importlib.import_module("cvxpy")
        globals()["cp"] = module        # later uses go to the module itself
        return getattr(module, name)


cp = _Cvxpy()

__all__ = [
    "LMIRegion",
    "HinfPlant",
    "HinfResult",
    "synthesize_hinf",
    "unconstrained_hinf_gamma",
    "closed_loop_matrices",
    "PressureLoop",
    "write_shipped_design",
]


# =========================================================================== LMIs
#: SDP solvers in the order they are tried.  Clarabel (interior point) is the
#: accurate one; SCS (first order) is the fallback; the commercial ones are used
#: where installed.
SDP_SOLVERS = ("CLARABEL", "SCS", "MOSEK", "CVXOPT", "COPT")
_SOLVER_OPTIONS = {"SCS": {"eps": 1e-9, "max_iters": 200000}}


def sdp_solvers() -> tuple[str, ...]:
    """The installed solvers of :data:`SDP_SOLVERS`, in the order they are tried."""
    installed = set(cp.installed_solvers())
    return tuple(s for s in SDP_SOLVERS if s in installed)


def _run_solver(problem: cp.Problem, solver: str) -> str:
    """One solve; return cvxpy's status (the seam the tests use to force a status)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        problem.solve(solver=solver, **_SOLVER_OPTIONS.get(solver, {}))
    return problem.status


def _solve(problem: cp.Problem, certify=None, solvers=None) -> str:
    """Solve with each solver in turn until one gives an accepted solution.

    A solution is accepted when the solver reports ``optimal`` and ``certify``
    (if given) passes, or when it reports ``optimal_inaccurate`` and
    ``certify`` passes: an inaccurate solve is kept only on an independent
    check of what it produced.  ``certify()`` reads the variables' values and
    returns ``None`` when they pass, or the reason they fail.  Returns the
    solver's name (with ``optimal_inaccurate, certified`` where that applies);
    raises :class:`SynthesisInfeasible` naming every attempt.
    """
    attempts = []
    for solver in (sdp_solvers() if solvers is None else tuple(solvers)):
        try:
            status = _run_solver(problem, solver)
        except (cp.error.SolverError, ArithmeticError, ValueError) as exc:
            attempts.append(f"{solver}: {type(exc).__name__}")
            continue
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            reason = None if certify is None and status == cp.OPTIMAL else (
                "no independent check" if certify is None else certify())
            if reason is None:
                return solver if status == cp.OPTIMAL else f"{solver} ({status}, certified)"
            attempts.append(f"{solver}: {status}, rejected: {reason}")
            continue
        attempts.append(f"{solver}: {status}")
        # a clean infeasibility certificate from an interior-point solver is trusted
        if status == cp.INFEASIBLE and solver in ("CLARABEL", "MOSEK"):
            break
    if not attempts:
        raise SynthesisInfeasible(f"LMI problem not solved: no SDP solver installed (one of {', '.join(SDP_SOLVERS)})")
    raise SynthesisInfeasible(f"LMI problem not solved: {'; '.join(attempts)}")


def hinf_norm_sweep(A, B, C, D, n_points: int = 4000) -> float:
    """H-infinity norm of a stable ``(A, B, C, D)`` by a frequency sweep.

    The grid spans three decades below the slowest and above the fastest
    pole (plus ``w = 0`` and ``w -> inf``), and the peak is refined by a
    bounded scalar search around the best grid point.  A sweep gives a lower
    bound that converges to the norm; it is independent of any LMI.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    n = A.shape[0]

    def sigma(w):
        return np.linalg.svd(C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D, compute_uv=False)[0]

    mags = np.abs(np.linalg.eigvals(A))
    mags = mags[mags > 0]
    lo = math.log10(mags.min()) - 3 if mags.size else -3.0
    hi = math.log10(mags.max()) + 3 if mags.size else 3.0
    lws = np.linspace(lo, hi, n_points)
    vals = np.array([sigma(10.0 ** lw) for lw in lws])
    k = int(np.argmax(vals))
    ref = minimize_scalar(lambda lw: -sigma(10.0 ** lw), bounds=(lws[max(k - 1, 0)], lws[min(k + 1, n_points - 1)]),
                          method="bounded", options={"xatol": 1e-10})
    dc = np.linalg.svd(D - C @ np.linalg.solve(A, B), compute_uv=False)[0]
    return float(max(vals.max(), -ref.fun, dc, np.linalg.svd(D, compute_uv=False)[0]))


def certificate(plant: "HinfPlant", AK, BK, CK, DK, region: "LMIRegion | None", gamma: float,
                rel_tol: float = 1e-6) -> str | None:
    """Check a controller independently of the LMIs that produced it.

    The closed loop's poles (eigenvalues of its state matrix) must lie in
    ``region`` (the open left half plane if ``None``) and its H-infinity
    norm, by :func:`hinf_norm_sweep`, must not exceed ``gamma (1 + rel_tol)``.
    Returns ``None`` when both hold, else the reason.
    """
    mats = [np.asarray(M, dtype=float) for M in (AK, BK, CK, DK)]
    if not all(np.all(np.isfinite(M)) for M in mats):
        return "the controller has non-finite entries"
    Acl, Bcl, Ccl, Dcl = closed_loop_matrices(plant, *mats)
    poles = np.linalg.eigvals(Acl)
    outside = [z for z in poles if not (region.contains(z) if region is not None else z.real < 0)]
    if outside:
        where = region.description if region is not None else "the open left half plane"
        return f"closed-loop pole {complex(outside[0]):.6g} outside {where}"
    norm = hinf_norm_sweep(Acl, Bcl, Ccl, Dcl)
    if not norm <= gamma * (1.0 + rel_tol):
        return f"H-infinity norm {norm:.6g} by frequency sweep exceeds gamma {gamma:.6g}"
    return None


def _sym(M):
    return 0.5 * (M + M.T)


def _build_lmis(plant: HinfPlant, region: LMIRegion | None, eps: float):
    p = plant
    n = p.n
    m1, m2 = p.B1.shape[1], p.B2.shape[1]
    p1, p2 = p.C1.shape[0], p.C2.shape[0]
    R = cp.Variable((n, n), symmetric=True, name="R")
    S = cp.Variable((n, n), symmetric=True, name="S")
    Ah = cp.Variable((n, n), name="Ahat")
    Bh = cp.Variable((n, p2), name="Bhat")
    Ch = cp.Variable((m2, n), name="Chat")
    DK = cp.Variable((m2, p2), name="DK")
    gamma = cp.Variable(nonneg=True, name="gamma")
    I = np.eye(n)
    X = cp.bmat([[R, I], [I, S]])
    Phi = cp.bmat([[p.A @ R + p.B2 @ Ch, p.A + p.B2 @ DK @ p.C2], [Ah, S @ p.A + Bh @ p.C2]])
    Bhat = cp.vstack([p.B1 + p.B2 @ DK @ p.D21, S @ p.B1 + Bh @ p.D21])
    Chat = cp.hstack([p.C1 @ R + p.D12 @ Ch, p.C1 + p.D12 @ DK @ p.C2])
    Dcl = p.D11 + p.D12 @ DK @ p.D21
    Psi = cp.bmat([
        [Phi + Phi.T, Bhat, Chat.T],
        [Bhat.T, -gamma * np.eye(m1), Dcl.T],
        [Chat, Dcl, -gamma * np.eye(p1)],
    ])
    N = 2 * n + m1 + p1
    cons = [_sym(Psi) << -eps * np.eye(N)]
    if region is not None:
        m = region.order
        blocks = [[region.alpha[k, l] * X + region.beta[k, l] * Phi + region.beta[l, k] * Phi.T
                   for l in range(m)] for k in range(m)]
        reg = cp.bmat(blocks)
        cons.append(_sym(reg) << -eps * np.eye(2 * n * m))
    vars_ = dict(R=R, S=S, Ah=Ah, Bh=Bh, Ch=Ch, DK=DK, gamma=gamma)
    return vars_, cons, X


def unconstrained_hinf_gamma(plant: HinfPlant, eps: float = 1e-9) -> float:
    """Optimal unconstrained H-infinity level by elimination LMIs.

    Parameters
    ----------
    plant : HinfPlant
        Generalised plant (``D22 = 0``).
    eps : float
        Strictness margin of the LMIs.

    Returns
    -------
    float
        ``gamma_inf``: infimum of ``||T_we||_inf`` over stabilising
        controllers (no pole constraint).

    Notes
    -----
    Gahinet & Apkarian (1994), Thm. 4.3 (with the ``A R + R A^T`` convention
    of Chikh et al. eqs. 16, 20): with ``N_R`` a basis of
    ``ker [B2^T D12^T]`` and ``N_S`` of ``ker [C2 D21]``, minimise ``gamma``
    subject to the two projected bounded-real LMIs and ``[[R, I], [I, S]] >=
    0``.  Independent of the change of variables (19) used by
    :func:`synthesize_hinf`.
    """
    p = plant
    n = p.n
    m1 = p.B1.shape[1]
    p1 = p.C1.shape[0]
    NR = sla.null_space(np.hstack([p.B2.T, p.D12.T]))
    NS = sla.null_space(np.hstack([p.C2, p.D21]))
    R = cp.Variable((n, n), symmetric=True)
    S = cp.Variable((n, n), symmetric=True)
    g = cp.Variable(nonneg=True)
    MR = cp.bmat([
        [p.A @ R + R @ p.A.T, R @ p.C1.T, p.B1],
        [p.C1 @ R, -g * np.eye(p1), p.D11],
        [p.B1.T, p.D11.T, -g * np.eye(m1)],
    ])
    MS = cp.bmat([
        [p.A.T @ S + S @ p.A, S @ p.B1, p.C1.T],
        [p.B1.T @ S, -g * np.eye(m1), p.D11.T],
        [p.C1, p.D11, -g * np.eye(p1)],
    ])
    TR = sla.block_diag(NR, np.eye(m1))
    TS = sla.block_diag(NS, np.eye(p1))
    cons = [
        _sym(TR.T @ MR @ TR) << -eps * np.eye(TR.shape[1]),
        _sym(TS.T @ MS @ TS) << -eps * np.eye(TS.shape[1]),
        _sym(cp.bmat([[R, np.eye(n)], [np.eye(n), S]])) >> 0,
    ]
    prob = cp.Problem(cp.Minimize(g), cons)
    _solve(prob)
    return float(g.value)


def _extract(plant: HinfPlant, v: dict):
    p = plant
    n = p.n
    R, S = v["R"].value, v["S"].value
    R, S = _sym(R), _sym(S)
    Ah, Bh, Ch, DK = v["Ah"].value, v["Bh"].value, v["Ch"].value, v["DK"].value
    U, sig, Vt = np.linalg.svd(np.eye(n) - R @ S)
    M = U * np.sqrt(sig)
    Nm = Vt.T * np.sqrt(sig)  # M N^T = U diag(sig) V^T = I - R S
    # eq. (19), solved for BK, CK, AK in this order
    BK = np.linalg.solve(Nm, Bh - S @ p.B2 @ DK)
    CK = np.linalg.solve(M, (Ch - DK @ p.C2 @ R).T).T
    rhs = Ah - Nm @ BK @ p.C2 @ R - S @ p.B2 @ CK @ M.T - S @ (p.A + p.B2 @ DK @ p.C2) @ R
    AK = np.linalg.solve(Nm, np.linalg.solve(M, rhs.T).T)
    return AK, BK, CK, DK, float(np.linalg.cond(np.eye(n) - R @ S))


@single_threaded
def synthesize_hinf(
    plant: HinfPlant | None = None,
    region: LMIRegion | None = None,
    sample_time_s: float = 1e-3,
    region_margin: float = 1e-3,
    gamma_margin: float = 0.02,
    coupling_margin: float = 0.05,
    eps: float = 1e-8,
    solvers: tuple[str, ...] | None = None,
) -> HinfResult:
    """H-infinity synthesis with LMI pole placement (Theorem 1, eqs. 21-24).

    Parameters
    ----------
    plant : HinfPlant, optional
        Generalised plant; default :meth:`HinfPlant.paper_pressure_plant` (eq. 37).
    region : LMIRegion, optional
        Pole region; default the paper's disk (centre -100, radius 15 rad/s).
        Pass ``LMIRegion.half_plane(0.0)``-like regions for plain stability.
    sample_time_s : float
        Sampling period of the discrete controller, s (1 ms).
    region_margin : float
        Relative tightening ``eps_r = region_margin * ||alpha||_2`` of the region.
    gamma_margin : float
        Relative slack on ``gamma`` allowed at stage 2.
    coupling_margin : float
        ``beta - 1`` of the stage-2 coupling constraint.
    eps : float
        Strictness margin used for the ``< 0`` LMIs.
    solvers : tuple of str, optional
        SDP solvers to try, in order; default every installed one of
        :data:`SDP_SOLVERS`.  The one that produced the design is
        ``HinfResult.solver``.

    Returns
    -------
    HinfResult
        Controller, bounds and closed-loop poles.

    Raises
    ------
    SynthesisInfeasible
        If the region is not in the open left half plane, or the LMIs are
        infeasible (no full-order controller places the poles in the region).
    ControllerConfigError
        For invalid margins or sample time.

    Notes
    -----
    See the module docstring for the two-stage conditioning guard and the
    Tustin discretisation.  Eqs. (15)-(24) of Chikh et al. (2010).
    """
    plant = HinfPlant.paper_pressure_plant() if plant is None else plant
    region = LMIRegion.disk() if region is None else region
    if not (math.isfinite(sample_time_s) and sample_time_s > 0):
        raise config_error("sample_time_s", sample_time_s, "a finite number > 0")
    for name, val in (("region_margin", region_margin), ("gamma_margin", gamma_margin),
                      ("coupling_margin", coupling_margin)):
        if not (math.isfinite(val) and 0.0 <= val < 1.0):
            raise config_error(name, val, "a number in [0, 1)")
    if region.max_real > 0:
        raise SynthesisInfeasible(
            f"region {region.description} is not contained in the open left half plane "
            f"(max Re z = {region.max_real}); Theorem 1 requires a stable region"
        )
    eps_r = region_margin * float(np.linalg.norm(region.alpha, 2) or 1.0)
    tight = region.tightened(eps_r)
    n = plant.n

    # ---------------- stage 1: optimal gamma
    # Its value is only the level stage 2 aims at: an inaccurate stage-1 solve
    # is kept if it gives a finite level, because stage 2's controller is what
    # gets certified, and stage 2 fails loudly if that level is out of reach.
    v, cons, X = _build_lmis(plant, tight, eps)
    prob1 = cp.Problem(cp.Minimize(v["gamma"]), cons + [_sym(X) >> eps * np.eye(2 * n)])

    def level_is_finite():
        g = v["gamma"].value
        return None if g is not None and math.isfinite(float(g)) and float(g) >= 0 else f"gamma = {g}"

    try:
        _solve(prob1, certify=level_is_finite, solvers=solvers)
    except SynthesisInfeasible as exc:
        raise SynthesisInfeasible(
            f"no controller of order {n} places the closed-loop poles in {region.description} "
            f"with a finite H-infinity level ({exc})"
        ) from None
    gamma_opt = float(v["gamma"].value)

    # ---------------- stage 2: conditioning guard
    gamma2 = gamma_opt * (1.0 + gamma_margin) + eps
    beta = 1.0 + coupling_margin
    # Every stage-2 solution, accurate or not, is certified independently:
    # closed-loop poles by eigenvalues, the norm by a frequency sweep.
    solver = ""
    while True:
        v, cons, X = _build_lmis(plant, tight, eps)
        I = np.eye(n)
        coup = cp.bmat([[v["R"], beta * I], [beta * I, v["S"]]])
        prob2 = cp.Problem(cp.Minimize(cp.trace(v["R"]) + cp.trace(v["S"])),
                           cons + [_sym(coup) >> 0, v["gamma"] <= gamma2])

        def controller_passes():
            if any(v[k].value is None for k in ("R", "S", "Ah", "Bh", "Ch", "DK")):
                return "no solution values"
            try:
                AK, BK, CK, DK, _ = _extract(plant, v)
            except np.linalg.LinAlgError as exc:
                return f"controller reconstruction failed ({exc})"
            return certificate(plant, AK, BK, CK, DK, region, gamma2)

        try:
            solver = _solve(prob2, certify=controller_passes, solvers=solvers)
            break
        except SynthesisInfeasible as exc:
            if beta - 1.0 < 1e-4:
                raise SynthesisInfeasible(
                    f"no controller of order {n} places the closed-loop poles in {region.description} with "
                    f"gamma = {gamma2:.6g}: the stage-2 re-solve failed for every coupling margin ({exc})"
                ) from None
            beta = 1.0 + 0.5 * (beta - 1.0)

    AK, BK, CK, DK, cond = _extract(plant, v)
    Acl, _, _, _ = closed_loop_matrices(plant, AK, BK, CK, DK)
    poles = np.linalg.eigvals(Acl)

    # ---------------- discretisation: Tustin controller, ZOH plant
    T = float(sample_time_s)
    AKd, BKd, CKd, DKd, _ = cont2discrete((AK, BK, CK, DK), T, method="bilinear")
    Ad, Bd, _, _, _ = cont2discrete((plant.A, plant.B2, plant.C2, np.zeros((plant.C2.shape[0], plant.B2.shape[1]))),
                                    T, method="zoh")
    Acl_d = np.block([[Ad + Bd @ DKd @ plant.C2, Bd @ CKd], [BKd @ plant.C2, AKd]])
    zpoles = np.linalg.eigvals(Acl_d)
    with np.errstate(divide="ignore"):
        seq = np.log(zpoles.astype(complex)) / T
    in_region = bool(np.all(np.abs(zpoles) < 1.0) and all(region.contains(s) for s in seq))

    return HinfResult(
        gamma=float(gamma2), gamma_opt=gamma_opt,
        AK=AK, BK=BK, CK=CK, DK=DK,
        AKd=np.asarray(AKd), BKd=np.asarray(BKd), CKd=np.asarray(CKd), DKd=np.asarray(DKd),
        closed_loop_poles=poles, discrete_closed_loop_poles=zpoles,
        discrete_equivalent_poles=seq, discrete_poles_in_region=in_region,
        sample_time_s=T, region=region, coupling_beta=beta, solver=solver,
        info={"cond_I_minus_RS": cond, "region_eps": eps_r},
    )


def write_shipped_design(path=None):
    """Synthesize the paper's disk (centre -100, radius 15 rad/s) at 1 ms and write it as the shipped design.

    ``path`` defaults to the package's ``controllers/deploy/`` file that
    :func:`controllers.pressure_loop.design_pressure_loop` reads; the versions
    that solved it go in its ``provenance``.  Run it after a change of the
    synthesis (``python -c "from controllers.hinf import write_shipped_design;
    write_shipped_design()"``): ``tests/test_extras.py`` checks the file
    against a fresh synthesis.  Returns the path written.
    """
    import json
    import pathlib
    from importlib import metadata

    result = synthesize_hinf(region=LMIRegion.disk(), sample_time_s=1e-3)
    versions = {}
    for dist in ("cvxpy", "cvxpy-base", "clarabel", "scs", "numpy", "scipy"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    out = pathlib.Path(path) if path is not None else pathlib.Path(__file__).with_name("deploy") / SHIPPED_DESIGN
    doc = design_to_dict(result, provenance={"written_by": "controllers.hinf.write_shipped_design", **versions})
    text = "{\n" + ",\n".join(f" {json.dumps(k)}: {json.dumps(v)}" for k, v in doc.items()) + "\n}\n"
    out.write_text(text, encoding="utf-8")
    return out
