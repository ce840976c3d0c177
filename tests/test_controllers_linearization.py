"""Tests for controllers.linearization (eqs. 7-9 and inverse valve)."""

import dataclasses
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from controllers.errors import ControllerConfigError
from controllers.linearization import FeedbackLinearization, inverse_valve_v, mass_flow_for_rate_kg_s
from controllers.nominal import NominalPlant

PLANT = NominalPlant.example()
GAMMA, RT = 1.4, 287.0 * 293.15
B = 0.4929
K = 130.15


def _vol(s):  # written out from the example's physics, not from the coefficients
    return (B * B * s - s**3) / K


def _dvol(s):
    return (B * B - 3 * s**2) / K


def _psi(p):
    return 2.1e-4 - 2.0e-5 * p / 7.0e5


def _eq7(q, p, s, sdot):
    """Eq. (7) written out independently."""
    return GAMMA * RT / _vol(s) * q - GAMMA / _vol(s) * _dvol(s) * sdot * p


@settings(max_examples=200, deadline=None)
@given(
    p=st.floats(1.2e5, 6.8e5),
    s=st.floats(0.33, 0.45),
    sdot=st.floats(-0.5, 0.5),
    v=st.floats(-3e5, 3e5),
)
def test_flow_then_eq7_returns_desired_rate(p, s, sdot, v):
    q = mass_flow_for_rate_kg_s(PLANT, v, p, s, sdot)
    assert _eq7(q, p, s, sdot) == pytest.approx(v, rel=1e-9, abs=1e-6)


@settings(max_examples=200, deadline=None)
@given(p=st.floats(1.2e5, 6.8e5), s=st.floats(0.33, 0.45), sdot=st.floats(-0.2, 0.2), v=st.floats(-2e5, 2e5))
def test_voltage_through_valve_and_eq7_returns_rate_inside_saturation(p, s, sdot, v):
    fl = FeedbackLinearization(PLANT)
    u = fl.step(v, p, s, sdot)
    q = -5.0 * _psi(p) + _psi(p) * u  # eq. (5) of the example valve, written out
    if 0.0 < u < 10.0:
        assert _eq7(q, p, s, sdot) == pytest.approx(v, rel=1e-8, abs=1e-3)
    else:
        # saturated: the achieved rate is the closest the valve can give
        rate = _eq7(q, p, s, sdot)
        assert (u == 10.0 and rate <= v + 1e-6) or (u == 0.0 and rate >= v - 1e-6)


def test_saturation_edges():
    p = 4e5
    q_max = PLANT.valve_flow_kg_s(10.0, p)
    q_min = PLANT.valve_flow_kg_s(0.0, p)
    assert inverse_valve_v(PLANT, q_max, p) == pytest.approx(10.0)
    assert inverse_valve_v(PLANT, q_min, p) == pytest.approx(0.0)
    assert inverse_valve_v(PLANT, 2 * q_max, p) == 10.0
    assert inverse_valve_v(PLANT, 2 * q_min, p) == 0.0
    assert inverse_valve_v(PLANT, 0.0, p) == pytest.approx(5.0)
    # custom limits
    assert inverse_valve_v(PLANT, 2 * q_max, p, u_min_v=1.0, u_max_v=9.0) == 9.0
    # vectorised
    out = inverse_valve_v(PLANT, np.array([2 * q_min, 0.0, 2 * q_max]), np.array([p, p, p]))
    np.testing.assert_allclose(out, [0.0, 5.0, 10.0])


def test_vanishing_psi_uses_floor_and_saturates_in_the_right_direction():
    flat = dataclasses.replace(PLANT, valve_psi_coeffs=(0.0,), valve_phi_coeffs=(0.0,))
    # psi = 0 -> floor -> any demanded inflow opens fully, outflow exhausts fully
    assert inverse_valve_v(flat, 1e-5, 4e5) == 10.0
    assert inverse_valve_v(flat, -1e-5, 4e5) == 0.0
    assert inverse_valve_v(flat, 1e-12, 4e5, psi_floor_kg_s_v=1e-12) == pytest.approx(1.0)
    assert np.isfinite(inverse_valve_v(flat, 0.0, 4e5))


def test_bad_config():
    with pytest.raises(ControllerConfigError, match="u_min_v"):
        FeedbackLinearization(PLANT, u_min_v=5.0, u_max_v=1.0)
    with pytest.raises(ValueError, match="psi_floor"):
        FeedbackLinearization(PLANT, psi_floor_kg_s_v=0.0)


@settings(max_examples=200, deadline=None)
@given(v=st.floats(-5e6, 5e6), p=st.floats(1.1e5, 6.9e5), s=st.floats(0.34, 0.45), sd=st.floats(-0.5, 0.5))
def test_inlined_step_equals_the_composed_laws(v, p, s, sd):
    fl = FeedbackLinearization(PLANT)
    composed = inverse_valve_v(PLANT, float(mass_flow_for_rate_kg_s(PLANT, v, p, s, sd)), p)
    assert fl.step(v, p, s, sd) == pytest.approx(composed, rel=1e-12, abs=1e-12)


def test_valve_centre_compensation_inverts_the_datasheet_curve():
    """Through the datasheet curve, the compensated set-point opens the valve as eq. (5)'s linear valve would."""
    from pamtwin.params import load_params
    from pamtwin.physics.valve import curve_opening
    from pamtwin.run.closed_loop import nominal_plant
    p = load_params(None)
    nom = nominal_plant(p)
    fl = FeedbackLinearization(nom, centre_compensation=True)
    plain = FeedbackLinearization(nom)
    rng = np.random.default_rng(2)
    for u in rng.uniform(0.0, 10.0, 400):
        x = curve_opening(fl.compensate(u), p.valve.opening_curve_v, p.valve.opening_curve)
        assert x == pytest.approx((u - 5.0) / 5.0, abs=1e-12)
    for args in [(2e5, 5.0e5, 0.4, 0.01), (-3e5, 3.0e5, 0.38, -0.05), (1e4, 4e5, 0.41, 0.0)]:
        assert fl.step(*args) == pytest.approx(fl.compensate(plain.step(*args)), abs=1e-12)
    # near the centre the soft curve needs a larger set-point step than the linear valve
    assert abs(fl.compensate(5.05) - 5.0) > 3 * 0.05
    # without a curve in the nominal model the compensation is off
    bare = dataclasses.replace(nom, valve_curve_v=(), valve_curve_opening=())
    assert not FeedbackLinearization(bare, centre_compensation=True).centre_compensation
