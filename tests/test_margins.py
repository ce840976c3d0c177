"""Loop analysis: margins read off sampled loops, the identification machinery on known linear loops, the
design's linear model against python-control, and `pamtwin margins` on the twin."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq

from pamtwin.analysis import margins as mg


def _analytic(L, w_lo, w_hi):
    """Crossover and phase margin by root finding on |L(jw)| = 1 (one crossing in the bracket)."""
    wc = brentq(lambda w: abs(L(w)) - 1.0, w_lo, w_hi, xtol=1e-12)
    return wc, math.degrees(np.angle(L(wc))) + 180.0


def test_margins_of_a_delayed_integrator_loop():
    """L(s) = K e^{-s tau} / (s (s + a)): crossover, phase margin and gain margin found independently."""
    K, a, tau = 400.0, 10.0, 0.004

    def L(w):
        s = 1j * w
        return K * np.exp(-s * tau) / (s * (s + a))
    wc, pm = _analytic(L, 1.0, 1e3)
    phase = lambda w: -90.0 - math.degrees(math.atan2(w, a)) - math.degrees(w * tau) + 180.0   # noqa: E731
    w180 = brentq(phase, wc, 1e4, xtol=1e-12)
    f = np.geomspace(0.05, 500.0, 4000)
    m = mg.loop_margins(mg.FrequencyResponse(f, L(2 * np.pi * f)))
    assert m.crossover_hz == pytest.approx(wc / (2 * np.pi), rel=1e-4)
    assert m.phase_margin_deg == pytest.approx(pm, abs=0.05)
    assert m.gain_margin == pytest.approx(1.0 / abs(L(w180)), rel=1e-3)
    assert m.gain_margin_lower == 0.0            # nothing bounds a gain reduction here


def test_conditionally_stable_loop_has_a_lower_gain_margin():
    """L(s) = K (1 + s/w1)^2 / (s^3 (1 + s/w2)^2): phase -270 deg low, above -180 between, so both margins."""
    K, w1, w2 = 2.0e3, 5.0, 400.0

    def L(w):
        s = 1j * w
        return K * (1 + s / w1) ** 2 / (s ** 3 * (1 + s / w2) ** 2)

    def phase180(w):   # the unwrapped phase + 180 (deg)
        return (-270.0 + 2 * math.degrees(math.atan(w / w1)) - 2 * math.degrees(math.atan(w / w2))) + 180.0
    lo = brentq(phase180, 0.01, math.sqrt(w1 * w2), xtol=1e-12)
    hi = brentq(phase180, math.sqrt(w1 * w2), 1e5, xtol=1e-12)
    f = np.geomspace(0.01, 2e3, 6000)
    m = mg.loop_margins(mg.FrequencyResponse(f, L(2 * np.pi * f)))
    assert abs(L(lo)) > 1.0 > abs(L(hi))
    assert m.gain_margin_lower == pytest.approx(1.0 / abs(L(lo)), rel=1e-3)
    assert m.gain_margin == pytest.approx(1.0 / abs(L(hi)), rel=1e-3)
    wc, pm = _analytic(L, lo, hi)
    assert m.phase_margin_deg == pytest.approx(pm, abs=0.05)


def test_identification_recovers_a_known_discrete_loop():
    """The multisine machinery on a known plant inside a loop: ZOH of 1/(s (s + a)) under a discrete PD law,
    broken at the plant input; the estimate equals C(z) P(z) at every excited line."""
    T, a, kp, kd = 1e-3, 20.0, 900.0, 25.0
    e = math.exp(-a * T)
    # ZOH of 1/(s (s + a)): y(z)/u(z) = (b1 z + b0) / ((z - 1)(z - e))
    b1 = (a * T - 1 + e) / a ** 2
    b0 = (1 - e - a * T * e) / a ** 2

    def P(z):
        return (b1 * z + b0) / ((z - 1) * (z - e))

    def C(z):                                   # c = -(kp + kd (1 - z^-1) / T) y
        return kp + kd * (1 - 1 / z) / T

    def run(exc):
        n = len(exc)
        y = np.zeros(n + 2)
        u = np.zeros(n)
        c = np.zeros(n)
        for k in range(n):
            c[k] = -(kp * y[k] + kd * (y[k] - (y[k - 1] if k else 0.0)) / T)
            u[k] = c[k] + exc[k]
            # y[k+1] = (1 + e) y[k] - e y[k-1] + b1 u[k] + b0 u[k-1]
            y[k + 1] = (1 + e) * y[k] - e * (y[k - 1] if k else 0.0) + b1 * u[k] + b0 * (u[k - 1] if k else 0.0)
        return {"u": u, "c": c}
    fr = mg.identify(run, T, rms=1.0, lead_samples=100, periods=2)
    z = np.exp(2j * np.pi * fr.freq_hz * T)
    np.testing.assert_allclose(fr.response, C(z) * P(z), rtol=1e-6)
    # and the margins read off the identified lines are those of the exact loop on a fine grid
    f = np.geomspace(fr.freq_hz[0], fr.freq_hz[-1], 20000)
    zz = np.exp(2j * np.pi * f * T)
    exact = mg.loop_margins(mg.FrequencyResponse(f, C(zz) * P(zz)))
    got = mg.loop_margins(fr)
    assert got.crossover_hz == pytest.approx(exact.crossover_hz, rel=0.03)
    assert got.phase_margin_deg == pytest.approx(exact.phase_margin_deg, abs=2.0)


@pytest.mark.filterwarnings("ignore:stability_margins:UserWarning")
def test_model_pressure_loop_against_python_control():
    """The design's pressure loop -K(z) T/(z - 1) against python-control's margin() on the same matrices."""
    control = pytest.importorskip("control")
    from controllers import CascadeController, NominalPlant
    from pamtwin.run.closed_loop import pressure_loop_synthesis
    h = pressure_loop_synthesis(-100.0, 15.0, 1e-3)
    ctrl = CascadeController(NominalPlant.example(), __import__("controllers").CascadeConfig(
        hinf_result=h, gpc_error_units="rad", gpc_horizon=300))
    m = mg.model_margins(ctrl)
    K = control.ss(h.AKd, h.BKd, h.CKd, h.DKd, 1e-3)
    P = control.tf([1e-3], [1, -1], 1e-3)
    gm, pm, wcg, wcp = control.margin(-K * P)
    assert m["pressure_1"].crossover_hz == pytest.approx(wcp / (2 * np.pi), rel=1e-3)
    assert m["pressure_1"].phase_margin_deg == pytest.approx(pm, abs=0.05)
    # the position loop: the GPC's RST law on its double integrator, times the closed pressure loop
    g = ctrl.gpc.design.to_transfer_functions(1e-3)
    Tp = control.feedback(-K * P, 1)
    gm_p, pm_p, _, wcp_p = control.margin(g.feedback * g.plant * Tp)
    assert m["position"].crossover_hz == pytest.approx(wcp_p / (2 * np.pi), rel=1e-3)
    assert m["position"].phase_margin_deg == pytest.approx(pm_p, abs=0.05)


def test_margins_cli_json_keys(tmp_path):
    out = subprocess.run([sys.executable, "-m", "pamtwin", "margins", "square-4bar", "--profile", "ideal", "--json",
                          "--periods", "1", "--plot", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert set(d["loops"]) == {"pressure_1", "pressure_2", "torque", "position"}
    for name, loop in d["loops"].items():
        assert set(loop) >= {"crossover_hz", "gain_margin", "gain_margin_lower", "phase_margin_deg", "model"}
    assert d["separation"] is None or d["separation"] > 0
    assert d["loops"]["pressure_1"]["model"]["crossover_hz"] == pytest.approx(13.57, rel=0.01)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"margins-square-4bar-{n}.png" for n in ("pressure_1", "pressure_2", "torque", "position"))


@pytest.mark.parametrize("args, message", [
    (["open-loop-steps"], "kind = 'open-loop'"),
    (["pid-square-4bar"], "controller.type = 'pid-cascade'"),
    (["--at", "-1"], "--at = -1"),
    (["--amplitude", "0"], "--amplitude = 0"),
])
def test_margins_cli_refuses_bad_input(args, message):
    out = subprocess.run([sys.executable, "-m", "pamtwin", "margins", *args], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert message in out.stderr and len(out.stderr.strip().splitlines()) == 1
