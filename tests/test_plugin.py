"""Controller plug-ins (pamtwin.run.plugins): selected from a scenario or from Python, acting through the sensors.

The equivalence tests are the strong ones: a plug-in that computes the
cascade's torque itself and hands it to the built-in torque loop, or that
wraps the built-in cascade object, must log the same samples, bit for bit,
as ``controller.type: cascade``.
"""
import math
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

from pamtwin.params import PROFILES
from pamtwin.analysis.compare import compare_logs
from pamtwin.analysis.metrics import log_metrics
from pamtwin.errors import ScenarioError
from pamtwin.log import read_log
from pamtwin.run.loop import run_scenario
from pamtwin.run.plugins import PressureCommand, TorqueCommand, ValveCommand
from pamtwin.run.scenario import load_scenario, scenario_from_dict

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples"

SQUARE = {"name": "plug", "kind": "closed-loop", "duration_s": 1.5,
          "initial": {"angle_deg": -10.0, "pressures_bar_gauge": [4.0, 4.0]},
          "reference": {"type": "steps", "times_s": [0.0, 0.3], "values": [-10.0, 10.0]}}


def closed(controller, **extra):
    return scenario_from_dict(dict(SQUARE, controller=controller, **extra))


class CascadeByTorque:
    """The cascade's outer loops (GPC, computed torque) written as a plug-in returning a torque."""

    def __init__(self, ctx, horizon=300, lam=0.09):
        from controllers import GPC
        self.nominal = ctx.nominal
        self.gpc = GPC(horizon=horizon, lam=lam, error_units="rad", preview=True)

    def reset(self, angle_rad, p1_pa, p2_pa):
        self.gpc.reset(angle_rad, 0.0)

    def step(self, t_s, angle_ref_rad, angle_rad, p1_pa, p2_pa, future_ref_rad=None):
        from controllers import computed_torque_nm
        v = self.gpc.step(angle_ref_rad, angle_rad, future_ref_rad)
        return TorqueCommand(computed_torque_nm(self.nominal, v, angle_rad))


def built_in_cascade(ctx):
    """The built-in cascade object itself: the built-ins implement the plug-in protocol."""
    from controllers import CascadeConfig, CascadeController
    from pamtwin.run.closed_loop import ControllerSettings, pressure_loop_synthesis
    cs = ControllerSettings()
    return CascadeController(ctx.nominal, CascadeConfig(
        sample_time_s=ctx.dt_s, pm_pa=ctx.pm_pa, gpc_horizon=300, gpc_error_units="rad",
        hinf_result=pressure_loop_synthesis(-100.0, 15.0, ctx.dt_s), pressure_feedforward=cs.pressure_feedforward,
        valve_centre_compensation=cs.valve_centre_compensation))


def samples(sc, tmp_path, name):
    out = tmp_path / f"{name}.mcap"
    run_scenario(sc, out, progress=False)
    return read_log(out)


@pytest.fixture(scope="module")
def cascade_log(tmp_path_factory):
    # the plug-ins below build the radian GPC
    return samples(closed({"type": "cascade", "gpc_error_units": "rad"}), tmp_path_factory.mktemp("cascade"), "cascade")


@pytest.mark.parametrize("factory", [CascadeByTorque, built_in_cascade], ids=["torque-command", "cascade-object"])
def test_plugin_reproduces_the_cascade_bit_for_bit(factory, cascade_log, tmp_path):
    log = samples(closed({"type": "python", "entry": factory}), tmp_path, "plug")
    for k in ("angle_rad", "p1_pa", "p2_pa", "u1_v", "u2_v", "p1_ref_pa", "tau_ref_nm", "angle_ref_rad"):
        np.testing.assert_array_equal(log.signals[k], cascade_log.signals[k], err_msg=k)
    assert log.json_meta("scenario")["controller"]["entry"].endswith(factory.__qualname__)


class Recorder:
    """Holds the valves or the pressures and records what it was given."""

    def __init__(self, ctx, action="valves", u=(6.0, 4.0)):
        self.ctx, self.action, self.u, self.seen = ctx, action, u, []
        Recorder.last = self

    def reset(self, angle_rad, p1_pa, p2_pa):
        self.seen.append(("reset", angle_rad, p1_pa, p2_pa))

    def step(self, t_s, angle_ref_rad, angle_rad, p1_pa, p2_pa, future_ref_rad=None):
        self.seen.append((t_s, angle_ref_rad, angle_rad, p1_pa, p2_pa, future_ref_rad))
        if self.action == "valves":
            return ValveCommand(*self.u)
        return PressureCommand(self.ctx.pm_pa + 1e5, self.ctx.pm_pa - 1e5)


def test_valve_command_applies_the_voltages_and_the_plugin_sees_only_the_sensors(tmp_path):
    # the ideal profile: its sensors read the twin's pressures exactly, which the last checks compare
    sc = closed({"type": "python", "entry": Recorder, "settings": {"u": [6.5, 3.5]}, "gpc_horizon": 5,
                 "noise": {"angle_std_deg": 0.1, "seed": 3}}, params_file=str(PROFILES["ideal"]))
    log = samples(sc, tmp_path, "valves")
    rec = Recorder.last
    assert np.all(log.signals["u1_v"] == 6.5) and np.all(log.signals["u2_v"] == 3.5)
    steps = rec.seen[1:]
    assert len(steps) == len(log)
    t = np.array([s[0] for s in steps])
    np.testing.assert_allclose(t, log.signals["t_s"], atol=1e-12)
    measured = np.array([s[2] for s in steps])
    true = log.signals["angle_rad"]
    # the plug-in gets the noisy encoder, not the twin's state: differences of the noise's size
    assert 0.3 * math.radians(0.1) < np.std(measured - true) < 3 * math.radians(0.1)
    np.testing.assert_array_equal([s[3] for s in steps], log.signals["p1_pa"])   # pressures noise-free here
    np.testing.assert_allclose([s[1] for s in steps], log.signals["angle_ref_rad"], atol=0)
    assert all(len(s[5]) == 5 for s in steps)          # the preview: gpc_horizon references ahead
    np.testing.assert_allclose(steps[0][5], log.signals["angle_ref_rad"][1:6], atol=0)


def test_pressure_command_is_tracked_by_the_built_in_pressure_loops(tmp_path):
    sc = closed({"type": "python", "entry": Recorder, "settings": {"action": "pressures"}, "pm_bar": 3.0},
                initial={"angle_deg": 0.0, "pressures_bar_gauge": [3.0, 3.0]})
    log = samples(sc, tmp_path, "pressures")
    pm = Recorder.last.ctx.pm_pa
    np.testing.assert_array_equal(log.signals["p1_ref_pa"], pm + 1e5)
    # from 1 bar off at the start to within a tenth of that (the nominal valve law is not the twin's)
    late = log.signals["t_s"] > 1.0
    assert abs(log.signals["p1_pa"][0] - (pm + 1e5)) > 0.9e5
    assert np.max(np.abs(log.signals["p1_pa"][late] - (pm + 1e5))) < 0.1e5
    assert np.max(np.abs(log.signals["p2_pa"][late] - (pm - 1e5))) < 0.1e5


def test_worked_example_from_the_scenario_file_and_from_python(tmp_path):
    sc = load_scenario(EXAMPLE / "lqr-square.yaml", [f"params_file={PROFILES['ideal']}"], duration_s=4.4)
    out = tmp_path / "lqr.mcap"
    run_scenario(sc, out, progress=False)
    m = log_metrics(read_log(out))
    assert m["steps"] and abs(m["steps"][0]["steady_state_error_deg"]) < 0.1
    assert m["rms_error_deg"] < 3.0
    # the same controller given as a class from Python: the same samples
    import sys
    sys.path.insert(0, str(EXAMPLE))
    try:
        from lqr_position import LQRPosition
    finally:
        sys.path.remove(str(EXAMPLE))
    raw = dict(sc.raw, controller=dict(sc.raw["controller"], entry=LQRPosition))
    out2 = tmp_path / "lqr-py.mcap"
    run_scenario(scenario_from_dict(raw), out2, progress=False)
    res = compare_logs(out, out2)
    assert res.passed and res.comparison.signals["angle"].max_error == 0.0 and res.comparison.signals["p1"].max_error == 0.0


def test_entry_next_to_a_copied_scenario(tmp_path):
    for f in ("lqr-square.yaml", "lqr_position.py"):
        shutil.copy(EXAMPLE / f, tmp_path / f)
    sc = load_scenario(tmp_path / "lqr-square.yaml", duration_s=0.2)
    assert run_scenario(sc, None, progress=False).samples == 200


@pytest.mark.parametrize("controller, message", [
    ({"type": "python"}, "controller.entry: required for type 'python'"),
    ({"type": "python", "entry": "nocolon"}, "controller.entry = 'nocolon': must be 'package.module:Factory'"),
    ({"type": "python", "entry": "no_such_module_xyz:F"}, "cannot import 'no_such_module_xyz'"),
    ({"type": "python", "entry": "math:nothing"}, "'math' has no 'nothing'"),
    ({"type": "python", "entry": "math:pi"}, "'pi' is not callable"),
    ({"type": "python", "entry": Recorder, "settings": {"gain": 1}}, "controller.settings = {'gain': 1}"),
    ({"type": "python", "entry": lambda ctx: object()}, "has no reset() method"),
    ({"type": "cascade", "entry": "a:b"}, "controller.entry: only for type 'python'"),
])
def test_bad_plugin_is_one_line_naming_the_key(controller, message):
    with pytest.raises(ScenarioError, match=None) as err:
        run_scenario(closed(controller), None, progress=False)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_wrong_action_type_names_what_is_allowed():
    class Bad:
        def __init__(self, ctx):
            pass

        def reset(self, *a):
            pass

        def step(self, *a):
            return (5.0, 5.0)
    with pytest.raises(ScenarioError, match="returned tuple; must return a ValveCommand, PressureCommand"):
        run_scenario(closed({"type": "python", "entry": Bad}), None, progress=False)


@pytest.fixture(scope="module")
def example_log(tmp_path_factory):
    """The worked example's log, run from its scenario file."""
    log = tmp_path_factory.mktemp("lqr") / "lqr.mcap"
    r = subprocess.run([sys.executable, "-m", "pamtwin", "run", str(EXAMPLE / "lqr-square.yaml"), "--duration", "1.0",
                        "-o", str(log), "--no-progress"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return log


def test_worked_example_log_passes_metrics_and_compare(cli, example_log):
    r = cli("metrics", example_log, "--json")
    assert r.returncode == 0 and '"rms_error_deg"' in r.stdout, r.stderr
    r = cli("compare", example_log, example_log, "--tolerance", "angle=0.01")
    assert r.returncode == 0, r.stdout + r.stderr


def test_worked_example_log_renders(cli, example_log, gl, tmp_path):
    log = example_log
    still = tmp_path / "still.png"
    r = cli("render", log, "--frame", "0.5", "-o", still, "--size", "160x120")
    assert r.returncode == 0 and still.stat().st_size > 1000, r.stderr
