"""Closed loop on the twin: sensors only, nominal model separate from the twin's, noise options.

On the ideal profile, whose numbers these checks name; the bench profile's closed loop is measured
by the claims' scoreboard (tests/test_claims.py).
"""
import math

import numpy as np
import pytest

from pamtwin import ScenarioError
from pamtwin.run.closed_loop import nominal_plant
from pamtwin.run.drivers import ClosedLoopDriver
from pamtwin.params import PROFILES, load_params
from pamtwin.run.loop import run_scenario, scenario_params
from pamtwin.run.scenario import load_scenario
from pamtwin.twin.core import Twin


IDEAL = f"params_file={PROFILES['ideal']}"
RAD = "controller.gpc_error_units=rad"     # the ideal twin's numbers here were measured with the radian GPC


def _run(name, sets=(), duration=1.5):
    rows = []
    run_scenario(load_scenario(name, [IDEAL, RAD, *sets], duration_s=duration), None, progress=False, on_sample=rows.append)
    return rows


def test_nominal_model_is_separate_from_the_twin():
    p = load_params(PROFILES["ideal"])
    nom = nominal_plant(p, payload_kg=2.0)
    a = p.arm
    assert nom.inertia_kg_m2 == pytest.approx(a.arm_inertia_kg_m2 + 0.5 * a.pulley_mass_kg * a.pulley_radius_m ** 2
                                              + 2.0 * a.payload_distance_m ** 2)
    assert nom.valve_psi_coeffs == p.valve.psi_coeffs   # the controller inverts the polynomial valve
    sc = load_scenario("square-4bar", [IDEAL, RAD, "controller.nominal.arm.arm_inertia_kg_m2=0.1"])
    params = scenario_params(sc)
    tw = Twin(params)
    drv = ClosedLoopDriver(sc, tw, params)
    assert tw.params.arm.arm_inertia_kg_m2 == 0.0327          # the twin keeps its own
    assert drv.nominal.inertia_kg_m2 > 0.1
    tw.close()


def test_mismatched_nominal_changes_the_response_not_the_twin():
    base = _run("square-4bar", duration=1.2)
    mism = _run("square-4bar", ["controller.nominal.valve.psi_coeffs=[0.0025, 0, 0, 0, 0, 0]",
                                "controller.nominal.valve.phi_coeffs=[-0.0125, 0, 0, 0, 0, 0]"], duration=1.2)
    a0 = np.array([r["angle_rad"] for r in base])
    a1 = np.array([r["angle_rad"] for r in mism])
    assert np.max(np.abs(a0 - a1)) > 1e-4
    assert abs(math.degrees(a1[-1]) - 10.0) < 1.0     # still tracks


def test_sensor_noise_is_seeded_and_quantization_applies():
    sets = ["controller.noise.angle_std_deg=0.05", "controller.noise.pressure_std_bar=0.01"]
    a = _run("square-4bar", sets + ["controller.noise.seed=1"], duration=0.6)
    b = _run("square-4bar", sets + ["controller.noise.seed=1"], duration=0.6)
    c = _run("square-4bar", sets + ["controller.noise.seed=2"], duration=0.6)
    assert a == b and a != c
    sc = load_scenario("square-4bar", [IDEAL, RAD, "controller.noise.encoder_counts_per_rev=4096"])
    params = scenario_params(sc)
    tw = Twin(params)
    tw.reset(angle_rad=0.01234, pressures_pa=[4e5, 4e5])
    drv = ClosedLoopDriver(sc, tw, params)
    angle, p1, p2 = drv.measure(tw)
    q = 2 * math.pi / 4096
    assert angle == pytest.approx(round(0.01234 / q) * q, abs=1e-15)
    assert (p1, p2) == tuple(tw.pressures_pa())
    tw.close()


def test_pressure_sensor_at_the_valve_end_reads_the_tube_node():
    sc = load_scenario("tube-10m", [IDEAL, RAD])
    params = scenario_params(sc)
    tw = Twin(params)
    tw.reset(pressures_pa=[3e5, 3e5])
    for _ in range(20):
        tw.step([9.0, 1.0])
    drv = ClosedLoopDriver(sc, tw, params)
    _, p1, p2 = drv.measure(tw)
    assert [p1, p2] == tw.valve_end_pressures_pa() != tw.pressures_pa()
    tw.close()


def test_controller_errors_are_one_line():
    with pytest.raises(ScenarioError, match=r"controller.type = 'mpc': must be one of"):
        run_scenario(load_scenario("square-4bar", [IDEAL, RAD, "controller.type=mpc"], duration_s=0.1), None)
    with pytest.raises(ScenarioError, match=r"controller.gpc_horizn: unknown key; did you mean 'gpc_horizon'"):
        run_scenario(load_scenario("square-4bar", [IDEAL, RAD, "controller.gpc_horizn=10"], duration_s=0.1), None)


def _nominal_inertia():
    return nominal_plant(load_params(PROFILES["ideal"]), payload_kg=2.0).inertia_kg_m2


def _square(sets=(), tmp=None):
    rows = _run("square-4bar", sets, duration=4.4)
    t = np.array([r["t_s"] for r in rows])
    return rows, t


def test_square_4bar_rests_without_chatter_and_keeps_pressures_in_range():
    rows, t = _square()
    p = load_params(PROFILES["ideal"])
    u = np.array([[r["u1_v"], r["u2_v"]] for r in rows])
    pr = np.array([[r["p1_pa"], r["p2_pa"]] for r in rows])
    rest = (t > 1.5) & (t < 4.0)     # settled on +10 deg, before the preview of the next step
    rails = (u[rest] <= 0.01) | (u[rest] >= 9.99)
    assert rails.sum() == 0, f"{rails.sum()} samples at a rail while at rest"
    switches = np.abs(np.diff(u[rest], axis=0)).max()
    assert switches < 0.05, f"valve command jumps by {switches:.3f} V per ms at rest"
    assert pr.min() >= p.gas.atmospheric_pa - 1.0 and pr.max() <= p.valve.supply_pa + 1.0
    err = np.degrees([abs(r["angle_ref_rad"] - r["angle_rad"]) for r in rows])
    assert err[rest].max() < 0.05


@pytest.mark.parametrize("label,sets", [
    ("force law +20 %", ["controller.nominal.muscle.force_coeffs=[{}]".format(
        ", ".join(repr(1.2 * c) for c in load_params(PROFILES["ideal"]).muscle.force_coeffs))]),
    ("force law -20 %", ["controller.nominal.muscle.force_coeffs=[{}]".format(
        ", ".join(repr(0.8 * c) for c in load_params(PROFILES["ideal"]).muscle.force_coeffs))]),
    ("volume law +20 %", ["controller.nominal.muscle.volume_coeffs=[{}]".format(
        ", ".join(repr(1.2 * c) for c in load_params(PROFILES["ideal"]).muscle.volume_coeffs))]),
    ("volume law -20 %", ["controller.nominal.muscle.volume_coeffs=[{}]".format(
        ", ".join(repr(0.8 * c) for c in load_params(PROFILES["ideal"]).muscle.volume_coeffs))]),
    # the computed torque's whole moving inertia I (arm, pulley, 2 kg design load) 20 % off
    ("inertia +20 %", [f"controller.nominal_payload_kg={2.0 + 0.2 * _nominal_inertia() / 0.35 ** 2}"]),
    ("inertia -20 %", [f"controller.nominal_payload_kg={2.0 - 0.2 * _nominal_inertia() / 0.35 ** 2}"]),
])
def test_cascade_tracks_with_20_percent_model_error(label, sets):
    rows, t = _square(sets)
    err = np.degrees([abs(r["angle_ref_rad"] - r["angle_rad"]) for r in rows])
    assert np.all(np.isfinite(err)), label
    assert err[(t > 1.5) & (t < 4.0)].max() < 2.0, label


@pytest.mark.parametrize("setting,needle", [
    ("controller.gpc_horizon=0", "controller.gpc_horizon = 0: must be >= 1"),
    ("controller.gpc_lambda=-0.1", "controller.gpc_lambda = -0.1: must be > 0"),
    ("controller.disk_radius=0", "controller.disk_radius = 0: must be > 0"),
    ("controller.disk_center=-5", "is not contained in the open left half plane"),
    ("controller.disk_center=-100000", "no controller of order 1 places the closed-loop poles"),
    ("controller.pm_bar=6.5", "controller.pm_bar = 6.5: must lie between"),
])
def test_bad_controller_settings_are_one_line_exit_2(cli, tmp_path, setting, needle):
    out = tmp_path / "x.mcap"
    proc = cli("run", "square-4bar", "-o", out, "--set", setting)
    assert proc.returncode == 2, proc.stderr
    assert needle in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()
