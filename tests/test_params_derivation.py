"""The fitted entries of models/testbed/params/bench.yaml are what tools/derive_params.py derives (its docstring gives each)."""
import importlib.util
import pathlib

import numpy as np
import pytest

from pamtwin.params import PROFILES, load_params

ROOT = pathlib.Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("derive_params", ROOT / "tools" / "derive_params.py")
derive = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(derive)

P = load_params()
PRINTED = 1e-9   # the file holds the printed values (10 to 12 significant digits)


def test_volume_law_is_the_ideal_braid_through_fig3_end_points():
    coeffs, b, n = derive.volume_law()
    assert P.muscle.volume_coeffs == pytest.approx(coeffs, rel=PRINTED, abs=1e-18)
    assert P.muscle.volume_coeffs[0] == 0.0 and P.muscle.volume_coeffs[2] == 0.0
    v = lambda s: sum(c * s ** i for i, c in enumerate(P.muscle.volume_coeffs))  # noqa: E731
    assert v(0.45) == pytest.approx(1.4e-4, rel=1e-8) and v(0.33) == pytest.approx(3.4e-4, rel=1e-8)
    assert (b, n) == (pytest.approx(0.49294, abs=1e-5), pytest.approx(3.2182, abs=1e-4))


def test_sonic_conductance_and_polynomial_valve_are_the_datasheet_fit():
    ideal = load_params(PROFILES["ideal"])       # the G1/8 valve from its 700 l/min
    c = derive.sonic_conductance()
    assert ideal.valve.sonic_conductance_m3_s_pa == pytest.approx(c, rel=1e-5)    # printed with 6 digits
    phi, psi, _rms, _qmax = derive.valve_fit(c, ideal.valve.critical_pressure_ratio)   # as main() does
    assert ideal.valve.psi_coeffs == pytest.approx(psi, rel=PRINTED)
    assert ideal.valve.phi_coeffs == pytest.approx(phi, rel=PRINTED)
    # the bench: the G1/4 valve's data-sheet C and b, and the controller's eq. (5) fitted to it
    assert (P.valve.sonic_conductance_m3_s_pa, P.valve.critical_pressure_ratio) == (6.25e-8, 0.23)
    phi, psi, _rms, _qmax = derive.valve_fit(P.valve.sonic_conductance_m3_s_pa, P.valve.critical_pressure_ratio)
    assert P.valve.psi_coeffs == pytest.approx(psi, rel=PRINTED)
    assert P.valve.phi_coeffs == pytest.approx(phi, rel=PRINTED)


@pytest.mark.skipif(not derive.DATA.exists(), reason=f"force map folder {derive.DATA} is absent (public "
                                                     f"recordings are not shipped with the project)")
def test_force_law_is_the_constrained_fit_of_the_dmsp20_map():
    """The shipped g(s) is a fresh constrained fit's, judged by the forces it gives: SLSQP's optimum moves with
    the scipy release (a raw-power coefficient by 2e-6 relative, the forces by 1e-5 N of up to 1650 N), so the
    shipped law must give a fresh fit's forces to 1e-3 N, a hundredth of the map's 0.1 N resolution, at the map's
    points and over the fitted lengths at its highest pressure."""
    coeffs, _rms, _n = derive.force_law(derive.volume_law()[0])   # as main() does
    s, pg, _f = derive.load_forcemap()
    fresh, shipped = np.polynomial.Polynomial(coeffs), np.polynomial.Polynomial(P.muscle.force_coeffs)
    assert np.abs(pg * (shipped(s) - fresh(s))).max() < 1e-3
    grid = np.linspace(*derive.S_RANGE, 200)
    assert pg.max() * np.abs(shipped(grid) - fresh(grid)).max() < 1e-3
