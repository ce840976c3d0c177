"""replay (open, pressure, closed) and fit: a perturbed, noisy twin run treated as hardware is fitted back."""
import json

import numpy as np
import pytest

from pamtwin.params import PROFILES
from pamtwin.analysis.compare import compare_signals
from pamtwin.log.csvio import export_csv, import_csv
from pamtwin.log import read_log, write_log
from pamtwin.params import load_params
from pamtwin.analysis.replay import ReplayError, replay
from pamtwin.run.loop import run_scenario
from pamtwin.run.scenario import load_scenario

#: The fits here start from the ideal twin (no braid friction, engine joint friction) and add to it.
IDEAL = PROFILES["ideal"]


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
    base = load_params(IDEAL)
    true = {"valve.sonic_conductance_m3_s_pa": base.valve.sonic_conductance_m3_s_pa * 1.12,
            "arm.viscous_friction_nm_s_rad": base.arm.viscous_friction_nm_s_rad * 0.87,
            "muscle.force_coeffs": [c * 1.10 for c in base.muscle.force_coeffs]}
    run_scenario(load_scenario("open-loop-chirp", duration_s=3.0), tmp_path / "true.mcap",
                 params=load_params(IDEAL, true), progress=False)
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
    res = fit_log(tmp_path / "hw.mcap", "force,valve.sonic_conductance_m3_s_pa,arm.viscous_friction_nm_s_rad", base)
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
    out = write_params(res, tmp_path / "fitted.yaml", base_path=IDEAL)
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


# ---- the non-idealities' groups, ranges and the held-out score ------------------------
SHARED_DATA = __import__("pathlib").Path(__file__).resolve().parents[2] / "shared" / "data"
PNEUSIM_PARAMS = __import__("pathlib").Path(__file__).resolve().parents[1] / "docs" / "pneusim-params.yaml"


def needs_shared_data(sub: str):  # as tests/conftest.py (not importable under --import-mode=importlib)
    path = SHARED_DATA / sub
    return pytest.mark.skipif(not path.exists(), reason=f"hardware data folder {path} is absent (public recordings "
                                                        f"are not shipped with the project)")


def _pressure_recording(tmp_path, true, seconds=3.0, noise_deg=0.02):
    """A twin run on prescribed antagonistic pressures (co-contraction 2.5 -> 4.5 bar gauge, a 0.7 Hz
    difference of +/-0.6 bar) and an external torque, with ``true`` parameters; angle noise added,
    saved as a hardware recording of what a real bench would measure (pressures, torque, angle)."""
    from pamtwin.analysis.replay import ReplayInputs, simulate
    p = load_params(IDEAL, true)
    dt = p.sim.control_dt_s
    n = int(round(seconds / dt)) + 1
    t = np.arange(n) * dt
    pm = p.gas.atmospheric_pa + 2.5e5 + 2.0e5 * t / seconds
    dp = 0.6e5 * np.sin(2 * np.pi * 0.7 * t)
    pr = np.column_stack([pm + dp, pm - dp])
    tau = 0.5 * np.sin(2 * np.pi * 0.3 * t + 0.4)
    inp = ReplayInputs("pressure", t, 0.0, n, dt, 0.0, 0.0, [float(pr[0, 0]), float(pr[0, 1])], 0.0, None, pr, tau,
                       None, None, "synthetic")
    out = simulate(inp, p)
    rng = np.random.default_rng(3)
    sig = {"t_s": t, "angle_rad": out["angle_rad"] + np.radians(noise_deg) * rng.standard_normal(n),
           "p1_pa": pr[:, 0], "p2_pa": pr[:, 1], "tau_ext_nm": tau, "payload_kg": np.zeros(n)}
    return write_log(tmp_path / "hyst.mcap", sig, {"name": "h", "kind": "hardware"}, p.to_dict(), "hardware")


def test_fit_recovers_braid_hysteresis_within_its_uncertainty(tmp_path, capsys):
    """The Dahl braid friction (f_0, f_1, k_h) of a noisy twin run on prescribed pressures is fitted back from
    a start 30-50 % off: each within 3 of its standard uncertainties, which are small against the values."""
    true = {"muscle.friction_n": 5.0, "muscle.friction_n_per_pa": 2.0e-5, "muscle.friction_stiffness_n_m": 2.0e5,
            "arm.gravity_m_s2": 0.0}
    rec = _pressure_recording(tmp_path, true)
    from pamtwin.analysis.fit import fit_log, format_fit, write_params
    start = load_params(IDEAL, {"muscle.friction_n": 3.0, "muscle.friction_n_per_pa": 1.3e-5,
                               "muscle.friction_stiffness_n_m": 1.0e5, "arm.gravity_m_s2": 0.0})
    res = fit_log(rec, "hysteresis", start, mode="pressure", max_nfev=12, start_s=0.0, duration_s=2.0,
                  holdout=True)
    with capsys.disabled():
        print("\n" + format_fit(res))
    got = {p["name"]: p for p in res.parameters}
    for name, want in true.items():
        if name in got:
            p = got[name]
            assert 0 < p["std"] < 0.1 * want, (name, p)
            assert abs(p["value"] - want) < 3 * p["std"], (name, p["value"], want, p["std"])
    assert set(got) == {"muscle.friction_n", "muscle.friction_n_per_pa", "muscle.friction_stiffness_n_m"}
    assert res.after["angle"]["fit_pct"] > 95 > res.before["angle"]["fit_pct"]
    # the held-out second (2-3 s) is replayed from the recording's start with the fitted values
    h = res.holdout
    assert h["fitted_window_s"] == [0.0, 2.0] and h["held_out_window_s"][0] == pytest.approx(2.001)
    assert h["held_out_samples"] == 1000 and h["held_out"]["angle"]["fit_pct"] > 95
    assert h["in_sample"]["angle"]["fit_pct"] == pytest.approx(res.after["angle"]["fit_pct"], abs=1e-9)
    assert "holdout" in res.to_json() and "replay" not in res.to_json()["holdout"]
    out = write_params(res, tmp_path / "fitted.yaml")
    assert load_params(out).muscle.friction_n == pytest.approx(got["muscle.friction_n"]["value"])


def test_fit_parameters_bounds_ranges_and_requirements(tmp_path):
    """A stated range bounds the search (theta's box maps onto it exactly); a base of 0 is searched over
    its range's width; without a range the old 0.05-20 scale box holds, within the field's own bounds;
    the LuGre group needs the LuGre joint; a fitted file keeps the range (still refused outside it)."""
    from pamtwin.analysis.fit import FitError, expand_groups, fit_parameter, stated_ranges
    ranges = stated_ranges(PNEUSIM_PARAMS)
    base = load_params(PNEUSIM_PARAMS)
    d = base.to_dict()
    assert ranges["muscle.friction_stiffness_n_m"] == (100.0, 1.0e6)
    f = fit_parameter("arm.coulomb_friction_nm", 0.3, d, ranges)
    assert (f.bounded_by, f.value(f.lo), f.value(f.hi)) == ("range", 0.01, 1.0)
    assert f.value(1.0) == 0.3 and f.value(2.0) == pytest.approx(0.6)
    z = fit_parameter("muscle.friction_n_per_pa", 0.0, d, {"muscle.friction_n_per_pa": (0.0, 4.0e-5)})
    assert z.value(1.0) == 0.0 and z.value(z.hi) == pytest.approx(4.0e-5) and z.std(0.5) == pytest.approx(2e-5)
    v = fit_parameter("arm.viscous_friction_nm_s_rad", 0.05, d, {})
    assert (v.bounded_by, v.lo, v.hi) == ("scale", 0.05, 20.0)   # as the fit always bounded it
    s = fit_parameter("valve.spool_damping_ratio", 0.7, d, {})   # field bounds 0.1-2 inside the box's 0.035-14
    assert s.bounded_by == "field" and s.value(s.lo) == pytest.approx(0.1) and s.value(s.hi) == pytest.approx(2.0)
    # every physical parameter has a range now: a value of 0 is fitted within its field's bounds
    t = fit_parameter("tendon.stiffness_n_m", 0.0, d, {})
    assert t.bounded_by == "field" and t.value(t.hi) == pytest.approx(1e9)
    with pytest.raises(FitError, match="outside the bounds"):
        fit_parameter("arm.coulomb_friction_nm", 2.0, d, ranges)
    assert expand_groups("joint", d)[:2] == ["arm.coulomb_friction_nm", "arm.stiction_nm"]
    with pytest.raises(FitError, match="arm.friction_model = lugre"):
        expand_groups("joint", load_params(IDEAL).to_dict())
    assert expand_groups("hysteresis,damping,tendon", d) == [
        "muscle.friction_n", "muscle.friction_n_per_pa", "muscle.friction_stiffness_n_m", "muscle.damping_n_s_m",
        "tendon.stiffness_n_m", "tendon.damping_n_s_m"]


@needs_shared_data("pneusim-antagonistic-pam")
def test_pneusim_hysteresis_fit_and_held_out_replay(cli, tmp_path, capsys):
    """On the real recording: a short fit (2 s, 2 evaluations) of the balance offset and the braid friction's
    pressure term from the pneusim base file stays in its ranges, reports uncertainties and a held-out score;
    replay --window scores the same held-out part."""
    csv = SHARED_DATA / "pneusim-antagonistic-pam" / "data_converted.csv"
    hw = tmp_path / "pn.mcap"
    proc = cli("import", csv, "--duration", "6", "-o", hw, "--map",
               "t_s=t_s,x_m=angle_rad,dx_m_per_s=velocity_rad_s,p1_kPa=p1_pa,p2_kPa=p2_pa,F_N=tau_ext_nm",
               "--units", "x_m=m@0.006875", "--units", "dx_m_per_s=m/s@0.006875", "--units", "p1_kPa=kPa",
               "--units", "p2_kPa=kPa", "--units", "F_N=N@0.006875", "--const", "payload_kg=0")
    assert proc.returncode == 0, proc.stderr
    fitted = tmp_path / "f.yaml"
    proc = cli("fit", hw, "--mode", "pressure", "--fit", "muscles.muscle_2.length_offset_m,muscle.friction_n_per_pa",
               "--params", PNEUSIM_PARAMS, "--duration", "2", "--max-nfev", "2", "--holdout", "-o", fitted, "--json", "-q")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    ranges = {"muscle.friction_n_per_pa": [0.0, 4.6e-05], "muscles.muscle_2.length_offset_m": [-0.005, 0.005]}
    for p in res["parameters"]:
        assert p["bounds_by"] == "range" and p["bounds"] == ranges[p["name"]]
        assert ranges[p["name"]][0] <= p["value"] <= ranges[p["name"]][1] and p["std"] > 0
    h = res["holdout"]
    assert h["held_out_window_s"][0] == pytest.approx(2.001) and h["held_out_samples"] == 4000
    leaf = __import__("yaml").safe_load(fitted.read_text())["muscle"]["friction_n_per_pa"]
    assert leaf["range"] == [0.0, 4.6e-5] and "fit to pn.mcap" in leaf["source"]   # the fit keeps its bounds
    assert h["held_out"]["angle"]["fit_pct"] > 50   # the balance angle found in 2 s holds over the next 4 (a swing down and back)
    proc = cli("replay", hw, "--mode", "pressure", "--params", fitted, "--window", "2.001:", "-o",
               tmp_path / "r.mcap", "--json", "-q")
    assert proc.returncode == 0, proc.stderr
    w = json.loads(proc.stdout)["window"]
    assert w["samples"] == 4000
    assert w["signals"]["angle"]["fit_pct"] == pytest.approx(h["held_out"]["angle"]["fit_pct"], abs=1e-9)
    proc = cli("replay", hw, "--mode", "pressure", "--window", "3:2", "-o", tmp_path / "x.mcap")
    assert proc.returncode == 2 and "--window '3:2'" in proc.stderr
    with capsys.disabled():
        print(f"\n[pneusim, 2 s offset + braid friction fit, 2 evaluations] angle fit in sample "
              f"{h['in_sample']['angle']['fit_pct']:.1f} %, held out (2-6 s) {h['held_out']['angle']['fit_pct']:.1f} %")
