"""replay (open, pressure, closed) and fit: a perturbed, noisy twin run treated as hardware is fitted back."""
import json

import numpy as np
import pytest

from pamtwin.analysis.compare import compare_signals
from pamtwin.log.csvio import export_csv, import_csv
from pamtwin.log import read_log, write_log
from pamtwin.params import load_params
from pamtwin.analysis.replay import ReplayError, replay
from pamtwin.run.loop import run_scenario
from pamtwin.run.scenario import load_scenario


@pytest.fixture(scope="module")
def chirp(tmp_path_factory):
    d = tmp_path_factory.mktemp("chirp")
    run_scenario(load_scenario("open-loop-chirp", duration_s=1.0), d / "c.mcap", progress=False)
    return d / "c.mcap"


def test_open_replay_of_a_twin_log_reproduces_it(chirp, tmp_path):
    res = replay(chirp, "open", out=tmp_path / "r.mcap")
    a, b = read_log(chirp).signals, read_log(tmp_path / "r.mcap")
    assert b.source == "twin" and np.array_equal(a["t_s"], b.signals["t_s"])
    c = compare_signals(a, b.signals)
    assert all(c.signals[k].fit_pct > 99.999 for k in ("angle", "p1", "p2", "f1", "f2"))
    assert res["samples"] == 1000


def test_pressure_replay_follows_pressures_and_external_torque(chirp, tmp_path):
    s = dict(read_log(chirp).signals)
    s["tau_ext_nm"] = np.where(s["t_s"] > 0.5, 2.0, 0.0)
    for k in ("u1_v", "u2_v"):
        s[k] = np.full(len(s["t_s"]), np.nan)  # no valve channel
    rec = write_log(tmp_path / "p.mcap", s, {"name": "p", "kind": "hardware"}, {}, "hardware")
    with pytest.raises(ReplayError, match="valve voltages"):
        replay(rec, "open")
    out = replay(rec, "pressure")["signals"]
    assert np.allclose(out["p1_pa"][10:], s["p1_pa"][10:], rtol=0, atol=3e3)
    free = replay(rec, "pressure", overrides={})["signals"]
    assert np.array_equal(out["tau_ext_nm"], s["tau_ext_nm"])
    base = dict(s)
    base.pop("tau_ext_nm")
    rec0 = write_log(tmp_path / "p0.mcap", base, {"name": "p", "kind": "hardware"}, {}, "hardware")
    no_tau = replay(rec0, "pressure")["signals"]
    assert free["angle_rad"][-1] > no_tau["angle_rad"][-1] + 1e-3  # +2 N m lifts the arm


def test_closed_replay_runs_the_recorded_controller(cli, tmp_path):
    src = tmp_path / "cl.mcap"
    assert cli("run", "square-no-load", "--duration", "0.8", "-o", src).returncode == 0
    proc = cli("replay", src, "--mode", "closed", "-o", tmp_path / "r.mcap")
    assert proc.returncode == 0, proc.stderr
    # the controller tracked the recorded reference, and the replay logs it
    np.testing.assert_array_equal(read_log(tmp_path / "r.mcap").signals["angle_ref_rad"],
                                  read_log(src).signals["angle_ref_rad"])
    proc = cli("compare", src, tmp_path / "r.mcap", "--tolerance", "angle=fit>99.9", "--tolerance", "p1=fit>99.9")
    assert proc.returncode == 0, proc.stdout


def test_fit_recovers_a_perturbed_noisy_twin(tmp_path, capsys):
    """(b) +12 % valve conductance, -13 % viscous friction, +10 % force; noise; fitted back within 3 %."""
    base = load_params()
    true = {"valve.sonic_conductance_m3_s_pa": base.valve.sonic_conductance_m3_s_pa * 1.12,
            "arm.viscous_friction_nm_s_rad": base.arm.viscous_friction_nm_s_rad * 0.87,
            "muscle.force_coeffs": [c * 1.10 for c in base.muscle.force_coeffs]}
    run_scenario(load_scenario("open-loop-chirp", duration_s=3.0), tmp_path / "true.mcap",
                 params=load_params(None, true), progress=False)
    s = dict(read_log(tmp_path / "true.mcap").signals)
    rng = np.random.default_rng(7)
    n = len(s["t_s"])
    s["angle_rad"] = s["angle_rad"] + np.radians(0.05) * rng.standard_normal(n)  # encoder-like noise
    s["velocity_rad_s"] = s["velocity_rad_s"] + 0.01 * rng.standard_normal(n)
    for k in ("p1_pa", "p2_pa"):
        s[k] = s[k] + 1000.0 * rng.standard_normal(n)                            # 10 mbar sensor noise
    for k in ("f1_n", "f2_n", "s1_m", "s2_m", "p1_ref_pa", "p2_ref_pa", "angle_ref_rad"):
        s.pop(k)  # hardware would not measure these
    write_log(tmp_path / "noisy.mcap", s, {"name": "n", "kind": "hardware"}, base.to_dict(), "hardware")
    export_csv(tmp_path / "noisy.mcap", tmp_path / "noisy.csv")  # treated as hardware: through CSV
    import_csv(tmp_path / "noisy.csv", None, None, tmp_path / "hw.mcap")
    from pamtwin.analysis.fit import fit_log, format_fit, write_params
    res = fit_log(tmp_path / "hw.mcap", "force,valve.sonic_conductance_m3_s_pa,arm.viscous_friction_nm_s_rad")
    with capsys.disabled():
        print("\n" + format_fit(res))
    scales = {p["name"]: p for p in res.parameters}
    for name, want in (("muscle.force_coeffs", 1.10), ("valve.sonic_conductance_m3_s_pa", 1.12),
                       ("arm.viscous_friction_nm_s_rad", 0.87)):
        p = scales[name]
        assert abs(p["scale"] / want - 1) < 0.03, (name, p["scale"], want)
        assert 0 < p["scale_std"] < 0.05
    assert all(res.after[k]["fit_pct"] >= 95 for k in ("angle", "p1", "p2")), res.after
    assert res.after["angle"]["fit_pct"] > res.before["angle"]["fit_pct"]
    assert np.array_equal(res.replay_after["t_s"], res.recording["t_s"])
    assert res.params.valve.sonic_conductance_m3_s_pa == pytest.approx(scales["valve.sonic_conductance_m3_s_pa"]["value"])
    out = write_params(res, tmp_path / "fitted.yaml")
    p = load_params(out)
    assert p.valve.sonic_conductance_m3_s_pa == pytest.approx(scales["valve.sonic_conductance_m3_s_pa"]["value"])
    assert "fit to hw.mcap" in out.read_text()


def test_fit_cli_json_and_bad_groups(cli, chirp, tmp_path):
    proc = cli("fit", chirp, "--fit", "inertia", "-o", tmp_path / "f.yaml", "--json", "--max-nfev", "3",
               "--duration", "0.3")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert set(res) >= {"parameters", "before", "after", "cost_before", "cost_after", "nfev", "output"}
    assert res["parameters"][0]["name"] == "arm.arm_inertia_kg_m2"
    from pamtwin import Twin
    Twin(tmp_path / "f.yaml").close()  # the twin loads it as it is
    for bad, needle in (("forse", "not a group or a parameter"), ("force_poly", "only for a static force map"),
                        ("valve.model", "is not numeric")):
        proc = cli("fit", chirp, "--fit", bad, "-o", tmp_path / "g.yaml")
        assert proc.returncode == 2 and needle in proc.stderr, proc.stderr
