"""`pamtwin synth`: the printed designs, checked independently of how they were computed."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pamtwin.cli import main


def synth_json(capsys, *args) -> dict:
    assert main(["synth", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def doc():
    import argparse

    from pamtwin.cli.synth import synthesize
    args = argparse.Namespace(region=None, pm_bar=None, horizon=None, lam=None, error_units=None, params=None, set=None)
    return synthesize(args)


def closed_loop(doc):
    """Closed loop of eq. (37) with u = K(s) y, built here from the printed matrices."""
    h = doc["hinf"]
    P = {k: np.array(v) for k, v in h["plant"].items() if k != "equation"}
    AK, BK, CK, DK = (np.array(h[k]) for k in "ABCD")
    A = np.block([[P["A"] + P["B2"] @ DK @ P["C2"], P["B2"] @ CK], [BK @ P["C2"], AK]])
    B = np.vstack([P["B1"] + P["B2"] @ DK @ P["D21"], BK @ P["D21"]])
    C = np.hstack([P["C1"] + P["D12"] @ DK @ P["C2"], P["D12"] @ CK])
    D = P["D11"] + P["D12"] @ DK @ P["D21"]
    return A, B, C, D


def test_json_has_the_documented_keys(doc):
    for k in ("A", "B", "C", "D", "gamma", "closed_loop_poles", "region", "plant", "Ts", "Ad", "Bd", "Cd", "Dd",
              "discretization"):
        assert k in doc["hinf"], k
    for k in ("horizon", "lambda", "Ts", "K", "A", "B", "R", "S", "T"):
        assert k in doc["gpc"], k
    assert len(doc["gpc"]["K"]) == doc["gpc"]["horizon"] == 300


def test_printed_poles_are_the_eigenvalues_and_lie_in_the_region(doc):
    A, *_ = closed_loop(doc)
    eig = np.sort_complex(np.linalg.eigvals(A))
    printed = np.sort_complex(np.array([complex(re, im) for re, im in doc["hinf"]["closed_loop_poles"]]))
    np.testing.assert_allclose(eig, printed, rtol=1e-9)
    alpha, beta = (np.array(doc["hinf"]["region"][k]) for k in ("alpha", "beta"))
    for z in eig:
        f = alpha + z * beta + np.conj(z) * beta.T
        assert np.max(np.linalg.eigvalsh(f)) < 0, z


def test_hinf_norm_by_frequency_sweep_is_at_most_gamma(doc):
    A, B, C, D = closed_loop(doc)
    worst = 0.0
    for w in np.logspace(-3, 6, 6000):
        T = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
        worst = max(worst, np.linalg.svd(T, compute_uv=False)[0])
    assert worst <= doc["hinf"]["gamma"]
    assert worst > 0.5 * doc["hinf"]["gamma"]   # the bound is not vacuous


def test_discrete_controller_is_the_tustin_form(doc):
    from scipy.signal import cont2discrete
    h = doc["hinf"]
    Ad, Bd, Cd, Dd, _ = cont2discrete(tuple(np.array(h[k]) for k in "ABCD"), h["Ts"], method="bilinear")
    for mine, printed in ((Ad, "Ad"), (Bd, "Bd"), (Cd, "Cd"), (Dd, "Dd")):
        np.testing.assert_allclose(mine, np.array(h[printed]), rtol=1e-12)


def test_gpc_gain_is_the_least_squares_minimizer_of_cost_33(doc):
    """Predictions built by simulating the CARIMA model step by step, not by the Diophantine recursion."""
    g = doc["gpc"]
    N, lam = g["horizon"], g["lambda"]
    a, b = np.array(g["A"]), np.array(g["B"])
    a_tilde = np.convolve(a, [1.0, -1.0])

    def response(du):   # y(t+1..t+N) from rest, for increments du(t..t+N-1): Atilde y(t) = B du(t-1)
        y = np.zeros(N + len(a_tilde))
        u = np.concatenate([np.zeros(len(b)), du])
        for t in range(N):
            k = t + len(a_tilde)
            acc = sum(b[i] * u[len(b) + t - i] for i in range(len(b)) if len(b) + t - i >= 0)
            y[k] = acc - sum(a_tilde[i] * y[k - i] for i in range(1, len(a_tilde)))
        return y[len(a_tilde):len(a_tilde) + N]

    G = np.column_stack([response(np.eye(N)[j]) for j in range(N)])
    rng = np.random.default_rng(3)
    for _ in range(3):
        e = rng.normal(size=N)      # w - f
        du, *_ = np.linalg.lstsq(np.vstack([G, np.sqrt(lam) * np.eye(N)]), np.concatenate([e, np.zeros(N)]),
                                 rcond=None)
        assert np.dot(g["K"], e) == pytest.approx(du[0], rel=1e-7)


def test_to_statespace_closed_around_eq_37_gives_the_printed_poles():
    control = pytest.importorskip("control")
    from controllers import synthesize_hinf
    r = synthesize_hinf()
    plant = control.ss(0.0, 1.0, 1.0, 0.0)          # eq. (37) from u to y
    cl = control.feedback(plant, r.to_statespace(), sign=+1)
    np.testing.assert_allclose(np.sort_complex(cl.poles()), np.sort_complex(r.closed_loop_poles), rtol=1e-9)
    kd = r.to_statespace(discrete=True)
    assert kd.dt == r.sample_time_s
    np.testing.assert_allclose(kd.A, r.AKd)


def test_gpc_transfer_functions_have_the_characteristic_poles():
    pytest.importorskip("control")
    from controllers import design_gpc
    from controllers.gpc import closed_loop_characteristic
    d = design_gpc(horizon=150)
    tf = d.to_transfer_functions(1e-3)
    _, poles = closed_loop_characteristic(d)
    got = np.sort_complex(tf.closed_loop.poles())
    got = got[np.abs(got) > 1e-9]                    # padding to a common degree adds poles at z = 0
    want = np.sort_complex(poles[np.abs(poles) > 1e-9])
    np.testing.assert_allclose(got, want, rtol=1e-6)
    # static gain 1: the GPC has integral action
    assert float(np.real(tf.closed_loop(1.0))) == pytest.approx(1.0, rel=1e-6)


def test_regions_and_human_summary(capsys):
    d = synth_json(capsys, "--region", "sector:45", "--region", "halfplane:-50", "--horizon", "150")
    assert "sector" in d["hinf"]["region"]["description"] and "half_plane" in d["hinf"]["region"]["description"]
    assert all(re < -50 for re, _ in d["hinf"]["closed_loop_poles"])
    assert d["gpc"]["horizon"] == 150
    assert main(["synth"]) == 0
    out = capsys.readouterr().out
    assert "gamma" in out and "stable for N >=" in out


@pytest.mark.parametrize("args, names", [
    (["--region", "ellipse:1"], "--region"), (["--region", "disk:-100"], "--region"),
    (["--region", "disk:10,5"], "--region"), (["--region", "halfplane:5"], "--region"),
    (["--pm-bar", "8.5"], "--pm-bar"), (["--pm-bar", "20"], "pm_bar"), (["--horizon", "0"], "gpc_horizon"), (["--lambda", "-1"], "gpc_lambda"),
    (["--set", "sim.control_dt_s=-1"], "sim.control_dt_s"), (["--set", "nonsense"], "--set"),
])
def test_bad_settings_are_one_line_exit_2(capsys, args, names):
    assert main(["synth", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and names in err and "Traceback" not in err
