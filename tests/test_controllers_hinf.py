"""Tests for controllers.hinf, checked independently of the synthesis."""

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from controllers.errors import ControllerConfigError, SynthesisInfeasible
from controllers.hinf import (
    HinfPlant,
    LMIRegion,
    PressureLoop,
    synthesize_hinf,
    unconstrained_hinf_gamma,
)

T_S = 1e-3


@pytest.fixture(scope="module")
def paper():
    return synthesize_hinf()  # eq. (37) plant, disk centre -100 radius 15


def _closed_loop_eq37(res):
    """Closed loop of eq. (37) and u = K y, written out by hand.

    States (x, xk); inputs w = (b, v); outputs e = (b - x, u).
    x' = b + u, y = x + v, u = CK xk + DK y, xk' = AK xk + BK y.
    """
    ak, bk, ck, dk = (float(np.squeeze(m)) for m in (res.AK, res.BK, res.CK, res.DK))
    A = np.array([[dk, ck], [bk, ak]])
    B = np.array([[1.0, dk], [0.0, bk]])
    C = np.array([[-1.0, 0.0], [dk, ck]])
    D = np.array([[1.0, 0.0], [0.0, dk]])
    return A, B, C, D


def _sigma_max(A, B, C, D, w):
    G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
    return np.linalg.svd(G, compute_uv=False)[0]


def _hinf_norm_sweep(A, B, C, D):
    ws = np.logspace(-3, 7, 6000)
    vals = np.array([_sigma_max(A, B, C, D, w) for w in ws])
    k = int(np.argmax(vals))
    lo, hi = ws[max(k - 1, 0)], ws[min(k + 1, len(ws) - 1)]
    ref = minimize_scalar(lambda lw: -_sigma_max(A, B, C, D, 10**lw), bounds=(np.log10(lo), np.log10(hi)),
                          method="bounded", options={"xatol": 1e-10})
    peak = max(vals.max(), -ref.fun, np.linalg.svd(D, compute_uv=False)[0])  # include w -> inf
    return peak


def test_paper_poles_in_disk(paper):
    A, _, _, _ = _closed_loop_eq37(paper)
    poles = np.linalg.eigvals(A)
    assert np.all(np.abs(poles - (-100.0)) < 15.0)
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(paper.closed_loop_poles), rtol=1e-8)


def test_paper_hinf_norm_consistent_with_gamma(paper):
    A, B, C, D = _closed_loop_eq37(paper)
    norm = _hinf_norm_sweep(A, B, C, D)
    assert norm <= paper.gamma * (1 + 1e-6)
    # not far under the bound: the bound is the stage-1 optimum plus 2 % slack
    assert norm >= 0.5 * paper.gamma
    assert paper.gamma_opt <= paper.gamma <= 1.03 * paper.gamma_opt


def test_gamma_above_unconstrained_lower_bound(paper):
    plant = HinfPlant.paper_pressure_plant()
    g_unc = unconstrained_hinf_gamma(plant)
    # independent bracket of the unconstrained optimum: T(inf) contains D11[0,0] = 1,
    # and a hand-made stabilising controller u = -0.01 y gives an upper bound.
    k = 0.01
    A = np.array([[-k]])
    B = np.array([[1.0, -k]])
    C = np.array([[-1.0], [-k]])
    D = np.array([[1.0, 0.0], [0.0, -k]])
    upper = _hinf_norm_sweep(A, B, C, D)
    assert g_unc >= 1.0 - 1e-6, g_unc           # no controller removes the direct feedthrough D11 = 1
    assert g_unc <= upper + 1e-6, (g_unc, upper)  # the optimum is no worse than the hand-made controller
    assert paper.gamma >= g_unc - 1e-6


def test_generic_region_intersection_and_geometry():
    theta = 0.6
    region = LMIRegion.half_plane(20.0) & LMIRegion.sector(theta) & LMIRegion.disk(0.0, 400.0)
    res = synthesize_hinf(region=region)
    A, B, C, D = _closed_loop_eq37(res)
    for z in np.linalg.eigvals(A):
        assert z.real < -20.0
        assert abs(z.imag) < -z.real * np.tan(theta)
        assert abs(z) < 400.0
    assert _hinf_norm_sweep(A, B, C, D) <= res.gamma * (1 + 1e-6)


def test_mimo_plant_general_code_path():
    # 2-state plant, independent check of poles and norm with a generic closed loop
    plant = HinfPlant(
        A=[[0.0, 1.0], [-2.0, -0.5]], B1=[[0.0, 0.0], [1.0, 0.0]], B2=[[0.0], [1.0]],
        C1=[[1.0, 0.0], [0.0, 0.0]], C2=[[1.0, 0.0]],
        D11=[[0.0, 0.0], [0.0, 0.0]], D12=[[0.0], [1.0]], D21=[[0.0, 1.0]],
    )
    region = LMIRegion.disk(-5.0, 4.0)
    res = synthesize_hinf(plant, region)
    p = plant
    Acl = np.block([[p.A + p.B2 @ res.DK @ p.C2, p.B2 @ res.CK], [res.BK @ p.C2, res.AK]])
    Bcl = np.vstack([p.B1 + p.B2 @ res.DK @ p.D21, res.BK @ p.D21])
    Ccl = np.hstack([p.C1 + p.D12 @ res.DK @ p.C2, p.D12 @ res.CK])
    Dcl = p.D11 + p.D12 @ res.DK @ p.D21
    assert np.all(np.abs(np.linalg.eigvals(Acl) + 5.0) < 4.0)
    norm = _hinf_norm_sweep(Acl, Bcl, Ccl, Dcl)
    assert 0.5 * res.gamma <= norm <= res.gamma * (1 + 1e-6)


def test_discrete_loop_with_zoh_plant(paper):
    # ZOH of x' = u is x+ = x + T u exactly; discrete controller in the loop with y = x
    A = np.array([[1.0 + T_S * paper.DKd[0, 0], T_S * paper.CKd[0, 0]],
                  [paper.BKd[0, 0], paper.AKd[0, 0]]])
    z = np.linalg.eigvals(A)
    assert np.all(np.abs(z) < 1.0)
    s = np.log(z.astype(complex)) / T_S
    assert np.all(np.abs(s + 100.0) < 15.0)
    assert paper.discrete_poles_in_region
    # Tustin: controller pole maps as (1 + aT/2)/(1 - aT/2)
    a = paper.AK[0, 0]
    assert paper.AKd[0, 0] == pytest.approx((1 + a * T_S / 2) / (1 - a * T_S / 2), rel=1e-9)


def test_infeasible_regions_raise():
    with pytest.raises(SynthesisInfeasible, match="left half plane"):
        synthesize_hinf(region=LMIRegion.disk(50.0, 10.0))
    # plant with an uncontrollable, unobservable-by-design mode at -1: poles cannot all reach the disk
    plant = HinfPlant(
        A=[[-1.0, 0.0], [0.0, 0.0]], B1=[[1.0, 0.0], [1.0, 0.0]], B2=[[0.0], [1.0]],
        C1=[[-1.0, -1.0], [0.0, 0.0]], C2=[[1.0, 1.0]],
        D11=[[1.0, 0.0], [0.0, 0.0]], D12=[[0.0], [1.0]], D21=[[0.0, 1.0]],
    )
    with pytest.raises(SynthesisInfeasible, match="disk"):
        synthesize_hinf(plant, LMIRegion.disk(-100.0, 15.0))


def test_region_membership_and_bad_inputs():
    d = LMIRegion.disk(-100.0, 15.0)
    assert d.contains(-100 + 14j) and not d.contains(-100 + 16j) and not d.contains(-80.0)
    h = LMIRegion.half_plane(3.0)
    assert h.contains(-3.1) and not h.contains(-2.9 + 100j)
    sct = LMIRegion.sector(np.pi / 4)
    assert sct.contains(-1 + 0.9j) and not sct.contains(-1 + 1.1j)
    with pytest.raises(ControllerConfigError, match="radius"):
        LMIRegion.disk(-1.0, -2.0)
    with pytest.raises(ValueError, match="theta_rad"):
        LMIRegion.sector(2.0)
    with pytest.raises(ValueError, match="sample_time_s"):
        synthesize_hinf(sample_time_s=0.0)
    with pytest.raises(ValueError, match="D12=.*shape"):
        HinfPlant(A=[[0.0]], B1=[[1.0]], B2=[[1.0, 2.0, 3.0]], C1=[[1.0]], C2=[[1.0]],
                  D11=[[0.0]], D12=[[0.0]], D21=[[0.0]])


def test_pressure_loop_tracks_step_and_ramp(paper):
    loop = PressureLoop(paper, feedforward=True)
    p = 2e5
    ref = 4e5
    v0 = loop.step(ref, p)
    assert v0 > 0  # pressure too low -> positive rate demand
    loop.reset()
    for _ in range(200):
        p += T_S * loop.step(ref, p)
    assert p == pytest.approx(ref, abs=1.0)
    # ramp with feedforward: zero steady-state error on the sampled integrator
    loop.reset()
    p = 3e5
    for k in range(400):
        r = 3e5 + 1e5 * k * T_S
        p += T_S * loop.step(r, p, pressure_ref_rate_pa_s=1e5)
    assert p - (3e5 + 1e5 * 400 * T_S) == pytest.approx(0.0, abs=150.0)  # one sample of ramp = 100 Pa
    # without feedforward the ramp lags
    loop2 = PressureLoop(paper, feedforward=False)
    p = 3e5
    for k in range(400):
        p += T_S * loop2.step(3e5 + 1e5 * k * T_S, p)
    assert (3e5 + 1e5 * 399 * T_S) - p > 500.0


def test_gamma_no_better_than_python_control_hinfsyn(paper):
    """python-control's unconstrained Riccati synthesis (SLICOT SB10AD) is a lower bound on the constrained gamma."""
    import control                 # a dependency of the package
    import slycot  # noqa: F401    # control.hinfsyn needs it; in the test extra, so always here
    p = HinfPlant.paper_pressure_plant()
    B = np.hstack([p.B1, p.B2])
    C = np.vstack([p.C1, p.C2])
    D = np.block([[p.D11, p.D12], [p.D21, np.zeros((p.D21.shape[0], p.B2.shape[1]))]])
    _, _, gam, _ = control.hinfsyn(control.ss(p.A, B, C, D), p.C2.shape[0], p.B2.shape[1])
    assert gam == pytest.approx(unconstrained_hinf_gamma(p), rel=1e-4)   # two methods agree
    assert paper.gamma >= gam * (1 - 1e-6)


# --------------------------------------------------------------------------- solvers
LAGGED = dict(A=[[0, 0], [200, -200]], B1=[[1, 0], [0, 0]], B2=[[1], [0]], C1=[[-1, 0], [0, 0]],
              C2=[[0, 1]], D11=[[1, 0], [0, 0]], D12=[[0], [1]], D21=[[0, 1]])   # (37) with a sensor lag


def _check_design(plant, region, res):
    """Poles by eigenvalues, the norm by this file's own sweep: no LMI involved."""
    from controllers.hinf import closed_loop_matrices
    A, B, C, D = closed_loop_matrices(plant, res.AK, res.BK, res.CK, res.DK)
    assert all(region.contains(z) for z in np.linalg.eigvals(A))
    assert _hinf_norm_sweep(A, B, C, D) <= res.gamma * (1 + 1e-6)


@pytest.mark.parametrize("solver", __import__("controllers.hinf", fromlist=["sdp_solvers"]).sdp_solvers())
@pytest.mark.parametrize("case", ["paper", "lagged"])
def test_synthesis_under_each_installed_solver(solver, case):
    plant = HinfPlant.paper_pressure_plant() if case == "paper" else HinfPlant(**LAGGED)
    region = LMIRegion.disk() if case == "paper" else LMIRegion.half_plane(20.0)
    res = synthesize_hinf(plant, region, solvers=(solver,))
    assert res.solver.split()[0] == solver
    _check_design(plant, region, res)


def test_inaccurate_solve_kept_only_when_certified(monkeypatch):
    """A solver that says optimal_inaccurate: its design is kept when it passes the certificate."""
    import controllers.hinf as hinf
    real = hinf._run_solver

    def inaccurate(problem, solver):
        real(problem, solver)
        return "optimal_inaccurate"

    monkeypatch.setattr(hinf, "_run_solver", inaccurate)
    plant, region = HinfPlant(**LAGGED), LMIRegion.half_plane(20.0)
    res = synthesize_hinf(plant, region, solvers=("CLARABEL",))
    assert res.solver == "CLARABEL (optimal_inaccurate, certified)"
    _check_design(plant, region, res)


def test_inaccurate_solve_that_fails_the_certificate_falls_to_the_next_solver(monkeypatch):
    """A first solver whose stage-2 answer is spoiled (DK destabilises the loop): rejected, the next one designs it.

    The first "solver" is Clarabel under another name, so the test needs no second SDP solver installed."""
    import controllers.hinf as hinf
    real = hinf._run_solver
    calls = []

    def spoiled(problem, solver):
        calls.append(solver)
        status = real(problem, "CLARABEL")
        if solver == "SPOILED" and "trace" in str(problem.objective).lower():     # stage 2
            next(v for v in problem.variables() if v.name() == "DK").value = np.array([[1e6]])
            return "optimal_inaccurate"
        return status

    monkeypatch.setattr(hinf, "_run_solver", spoiled)
    plant, region = HinfPlant.paper_pressure_plant(), LMIRegion.disk()
    res = synthesize_hinf(plant, region, solvers=("SPOILED", "CLARABEL"))
    assert res.solver == "CLARABEL"
    assert calls.count("SPOILED") >= 2         # stage 1 and the rejected stage 2
    _check_design(plant, region, res)


def test_every_solver_rejected_names_each_attempt(monkeypatch):
    import controllers.hinf as hinf
    monkeypatch.setattr(hinf, "_run_solver", lambda problem, solver: "infeasible_inaccurate")
    with pytest.raises(SynthesisInfeasible, match="CLARABEL: infeasible_inaccurate; SCS: infeasible_inaccurate"):
        synthesize_hinf(solvers=("CLARABEL", "SCS"))


def test_certificate_sweep_matches_a_first_order_norm():
    """||1/(s+a)||_inf = 1/a at w = 0; ||s/(s+a)||_inf = 1 as w -> inf; a resonance 1/(2 zeta sqrt(1-zeta^2))."""
    from controllers.hinf import hinf_norm_sweep
    assert hinf_norm_sweep([[-4.0]], [[1.0]], [[1.0]], [[0.0]]) == pytest.approx(0.25, rel=1e-9)
    assert hinf_norm_sweep([[-4.0]], [[1.0]], [[-4.0]], [[1.0]]) == pytest.approx(1.0, rel=1e-9)
    wn, zeta = 30.0, 0.05
    A = [[0.0, 1.0], [-wn**2, -2 * zeta * wn]]
    peak = 1.0 / (2 * zeta * np.sqrt(1 - zeta**2))
    assert hinf_norm_sweep(A, [[0.0], [wn**2]], [[1.0, 0.0]], [[0.0]]) == pytest.approx(peak, rel=1e-8)
