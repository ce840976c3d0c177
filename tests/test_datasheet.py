"""tools/from_datasheet.py: catalogue numbers -> a parameter file that reproduces them within the errors it prints."""
import importlib.util
import math
import pathlib

import numpy as np
import pytest
import yaml

from pamtwin.params import DEFAULT_PARAMS, load_params
from pamtwin.physics import iso6358_mass_flow
from pamtwin.physics.muscle import force_n

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHEET = ROOT / "docs" / "examples" / "mas20-mpye5-datasheet.yaml"
_spec = importlib.util.spec_from_file_location("from_datasheet", ROOT / "tools" / "from_datasheet.py")
fd = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fd)


@pytest.fixture(scope="module")
def mas20(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "mas20.yaml"
    assert fd.main([str(SHEET), "-o", str(out)]) == 0
    return out


def test_the_file_reproduces_the_catalogue_forces_within_the_printed_rms(mas20, capsys):
    sheet = yaml.safe_load(SHEET.read_text())
    _, report, fit = fd.from_datasheet(sheet, yaml.safe_load(DEFAULT_PARAMS.read_text()))
    p = load_params(mas20)                                      # the written file, as --params loads it
    p0 = p.gas.atmospheric_pa
    rest = sheet["muscle"]["nominal_length_m"]
    got, want = [], []
    for c in sheet["muscle"]["force_curves"]:
        for kappa, force in c["points"]:
            got.append(force_n(p0 + c["pressure_bar"] * 1e5, rest * (1 - kappa), p0, p.muscle.force_coeffs))
            want.append(force)
    err = np.array(got) - np.array(want)
    rms = math.sqrt(np.mean(err ** 2))
    assert rms == pytest.approx(fit["force_rms_n"], rel=1e-9)
    assert np.max(np.abs(err)) == pytest.approx(fit["force_max_error_n"], rel=1e-9)
    assert f"force fit: rms {rms:.1f} N, max |error| {np.max(np.abs(err)):.1f} N over 9 catalogue points" in report[1]
    assert rms < 15.0     # the separable law meets the five 0 % forces and the four zero crossings this closely
    assert p.muscle.rest_length_m == 0.45 and p.muscle.min_length_m == pytest.approx(0.3375, abs=1e-15)


def test_the_mpye5_numbers_give_the_datasheet_conductance_and_b(mas20):
    p = load_params(mas20)
    assert p.valve.sonic_conductance_m3_s_pa == pytest.approx(6.25e-8, rel=1e-12)
    assert p.valve.critical_pressure_ratio == 0.23
    assert p.valve.supply_pa == pytest.approx(p.gas.atmospheric_pa + 6e5, rel=1e-12)
    qn = fd.nominal_flow_l_min(p.valve.sonic_conductance_m3_s_pa, 0.23, p.gas.atmospheric_pa)
    assert qn == pytest.approx(1525, abs=5)                     # the reference's own check of C, b: about 1525
    assert abs(qn / 1400 - 1) < 0.10                            # inside the catalogue's 1400 l/min +/- 10 %


def test_the_nominal_flow_route_gives_back_the_conductance():
    p0 = 101325.0
    qn = fd.nominal_flow_l_min(6.25e-8, 0.23, p0)
    c = fd.conductance_from_nominal_flow(qn, 0.23, p0)
    assert c == pytest.approx(6.25e-8, rel=1e-12)
    q = iso6358_mass_flow(p0 + 6e5, p0 + 5e5, c, 0.23)          # the flow it stands for, kg/s
    assert float(q) / 1.185 * 60e3 == pytest.approx(qn, rel=1e-12)


def test_the_volume_points_give_the_testbed_braid():
    vcoef, b, n = fd.volume_from_points([[0.45, 1.4e-4], [0.33, 3.4e-4]])
    assert np.allclose(vcoef, load_params().muscle.volume_coeffs, rtol=1e-9, atol=0)
    for s, v in ((0.45, 1.4e-4), (0.33, 3.4e-4)):
        assert s * (b * b - s * s) / (4 * math.pi * n * n) == pytest.approx(v, rel=1e-12)


def test_a_separable_catalogue_is_recovered():
    """Curves made by the testbed's own eq. (6): the fit must find the law again (to 1 N)."""
    p = load_params()
    p0 = p.gas.atmospheric_pa
    kappas = np.linspace(0.0, 0.2, 6)
    curves = [{"pressure_bar": pb, "points": [[k, float(force_n(p0 + pb * 1e5, 0.45 * (1 - k), p0,
                                                                p.muscle.force_coeffs))] for k in kappas]}
              for pb in (1, 2, 3, 4, 5)]
    s, pa, f = fd.force_points(curves, 0.45, p0)
    coef = fd.force_from_curves(s, pa, f, p0, p.muscle.volume_coeffs, (0.3375, 0.45))
    assert np.max(np.abs(np.asarray(force_n(pa, s, p0, coef)) - f)) < 1.0


def test_an_impossible_volume_is_one_line_and_exit_2(tmp_path, capsys):
    sheet = yaml.safe_load(SHEET.read_text())
    sheet["muscle"]["volume_points"] = [[0.45, 3.4e-4], [0.33, 1.4e-4]]   # volume falling as the muscle shortens
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(sheet))
    assert fd.main([str(bad), "-o", str(tmp_path / "x.yaml")]) == 2
    err = capsys.readouterr().err
    assert "muscle.volume_points" in err and err.count("\n") == 1
    assert not (tmp_path / "x.yaml").exists()
