"""The Gymnasium environment: API, reproducibility, the one loop, equivalence with ``pamtwin run``, errors."""
import json
import math
import os
import pathlib
import subprocess
import sys
import tomllib
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pamtwin.envs
import pamtwin.run.loop as loop
from pamtwin.analysis.compare import compare_logs
from pamtwin.envs import ENV_ID, PamArmEnv, Reward
from pamtwin.errors import PamtwinError, SimulationDiverged
from pamtwin.log import STATUS_NAME, read_log
from pamtwin.twin.core import Twin

ROOT = pathlib.Path(__file__).resolve().parents[1]
MODES = ("voltage", "pressure", "residual")
#: the noise and parameters an episode draws: payload (twin), friction (twin, a new compile), valve model (controller)
NOISY = {"noise.angle_std_deg": 0.02, "noise.pressure_std_bar": 0.005, "noise.encoder_counts_per_rev": 20000}
RANDOM = {"payload.mass_kg": {"uniform": [0.5, 3.0]}, "params.arm.coulomb_friction_nm": {"uniform": [0.005, 0.0135]},
          "mismatch.valve_pct": {"choice": [-10, 0, 10]}}


def episode(env, seed, actions=None, n=None):
    """Observations, rewards and flags of one episode (actions from the seeded action space if not given)."""
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = {"obs": [obs], "rew": [], "term": False, "trunc": False, "info0": info}
    k = 0
    while not (out["term"] or out["trunc"]) and (n is None or k < n):
        a = env.action_space.sample() if actions is None else actions[k]
        obs, r, out["term"], out["trunc"], info = env.step(a)
        out["obs"].append(obs)
        out["rew"].append(r)
        k += 1
    out["obs"], out["rew"] = np.array(out["obs"]), np.array(out["rew"])
    return out


@pytest.mark.parametrize("mode", MODES)
def test_check_env_passes_for_each_action_mode(mode):
    env = gymnasium.make(ENV_ID, action=mode, duration_s=0.05, sets=NOISY)
    with warnings.catch_warnings():
        # the spaces are in SI units (V, Pa, N m) and the noisy sensors unbounded: the checker only advises there
        warnings.filterwarnings("ignore", message=".*(normalized space|infinity).*")
        check_env(env.unwrapped, skip_render_check=True)     # rendering: test_render_rgb_array, behind gl
    env.close()


def test_the_registered_id_makes_the_environment_and_the_entry_point_names_the_registration():
    env = gymnasium.make(ENV_ID, scenario="square-2bar", action="pressure", duration_s=0.01)
    assert isinstance(env.unwrapped, PamArmEnv) and env.unwrapped.settings.action == "pressure"
    assert env.unwrapped.action_space.shape == (2,) and env.unwrapped.observation_space.shape == (15,)
    env.close()
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    target = meta["entry-points"]["gymnasium.envs"]["pamtwin"]
    mod, _, name = target.partition(":")
    assert mod == "pamtwin.envs" and getattr(pamtwin.envs, name) is pamtwin.envs.register_envs
    # a fresh interpreter: the id with its module makes the environment without an import first
    code = (f"import gymnasium; e = gymnasium.make('pamtwin.envs:{ENV_ID}', duration_s=0.01); e.reset(seed=0); "
            f"print(type(e.unwrapped).__name__)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert res.returncode == 0 and res.stdout.strip() == "PamArmEnv", res.stderr[-2000:]


def test_same_seed_and_actions_give_the_same_episode_and_another_seed_another():
    make = lambda: PamArmEnv("square-4bar", "residual", duration_s=0.15, sets=NOISY, randomize=RANDOM)  # noqa: E731
    a, b = make(), make()
    e1, e2 = episode(a, 7), episode(b, 7)
    np.testing.assert_array_equal(e1["obs"], e2["obs"])
    np.testing.assert_array_equal(e1["rew"], e2["rew"])
    assert e1["info0"]["randomized"] == e2["info0"]["randomized"]
    e3 = episode(b, 8)
    assert e3["info0"]["randomized"] != e1["info0"]["randomized"]
    assert not np.array_equal(e3["obs"][:, 0], e1["obs"][:, 0])     # other parameters, other noise
    a.close()
    b.close()


def test_a_seeded_reset_after_episodes_reproduces_the_first(tmp_path):
    env = PamArmEnv("square-4bar", "voltage", duration_s=0.1, sets=NOISY, randomize=RANDOM)
    first = episode(env, 11)
    episode(env, None)                      # another episode (other parameters: another twin)
    episode(env, 12, n=20)                  # and one left unfinished
    again = episode(env, 11)
    np.testing.assert_array_equal(first["obs"], again["obs"])
    np.testing.assert_array_equal(first["rew"], again["rew"])
    assert first["trunc"] and again["trunc"] and len(first["rew"]) == 100
    env.close()


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    """``pamtwin run square-4bar`` of 0.3 s: its log."""
    out = tmp_path_factory.mktemp("run") / "run.mcap"
    res = subprocess.run([sys.executable, "-m", "pamtwin", "run", "square-4bar", "--duration", "0.3", "-o", str(out)],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert res.returncode == 0, res.stderr
    return read_log(out)


@pytest.mark.parametrize("mode, fields", [("pressure", ("p1_ref_pa", "p2_ref_pa")), ("voltage", ("u1_v", "u2_v")),
                                          ("residual", None)])
def test_the_cascade_replayed_as_actions_is_pamtwin_run(run_log, mode, fields, tmp_path):
    """The cascade's own pressure references (or voltages; or a zero residual torque) as actions: the run again."""
    s = run_log.signals
    n = len(s["t_s"])
    actions = np.column_stack([s[f] for f in fields]) if fields else np.zeros((n, 1))
    env = gymnasium.make(ENV_ID, scenario="square-4bar", action=mode, duration_s=0.3,
                         log=str(tmp_path / "ep-{episode}.mcap"))
    ep = episode(env, 0, actions)
    env.close()
    assert ep["trunc"] and not ep["term"] and len(ep["rew"]) == n == 300
    log = read_log(tmp_path / "ep-0.mcap")
    assert log.status == "complete" and len(log) == n
    assert np.max(np.abs(log.signals["angle_rad"] - s["angle_rad"])) <= 1e-9
    np.testing.assert_array_equal(log.signals["t_s"], s["t_s"])
    # the episode's log is a run log: compare reads it against the run
    cmp = compare_logs(run_log, log)
    assert cmp.comparison.signals["angle"].rmse <= 1e-9


def test_an_episode_steps_the_twin_only_in_the_one_loop(monkeypatch):
    callers = {}
    real = Twin.step

    def step(self, *args, **kw):
        code = sys._getframe(1).f_code
        key = f"{pathlib.Path(code.co_filename).name}:{code.co_name}"
        callers[key] = callers.get(key, 0) + 1
        return real(self, *args, **kw)
    monkeypatch.setattr(Twin, "step", step)
    env = PamArmEnv("square-4bar", "pressure", duration_s=0.04)
    episode(env, 1)
    env.close()
    assert callers == {f"{pathlib.Path(loop.__file__).name}:{loop.loop_steps.__name__}": 40}


def test_the_observation_is_the_controllers_sensors_and_the_preview():
    env = PamArmEnv("square-4bar", "residual", duration_s=1.0, preview_steps=3, preview_stride=200)
    obs, _ = env.reset(seed=0)
    assert env.observation_names == ["angle_rad", "angle_rate_rad_s", "p1_pa", "p2_pa", "angle_ref_rad",
                                     "angle_ref_rad[+200]", "angle_ref_rad[+400]", "angle_ref_rad[+600]"]
    tw = env.twin
    assert obs[0] == tw.angle_rad and obs[1] == 0.0 and list(obs[2:4]) == tw.sensor_pressures_pa()
    # square-4bar: -10 deg until 0.5 s, then +10 deg
    np.testing.assert_allclose(obs[4:], np.radians([-10, -10, -10, 10]), rtol=0, atol=1e-15)
    for _ in range(100):
        obs, *_ = env.step([0.0])
    assert obs[1] == pytest.approx(env.unwrapped._driver.ctrl.rate_filter.rate, abs=0)   # the cascade's estimate
    np.testing.assert_allclose(obs[4:], np.radians([-10, -10, 10, 10]), rtol=0, atol=1e-15)
    env.close()


def test_the_encoder_quantizes_the_observed_angle():
    env = PamArmEnv("square-4bar", "voltage", duration_s=0.05, sets={"noise.encoder_counts_per_rev": 1000})
    obs, _ = env.reset(seed=0)
    q = 2 * math.pi / 1000
    for _ in range(20):
        obs, *_ = env.step([6.0, 4.0])
        assert obs[0] / q == pytest.approx(round(obs[0] / q), abs=1e-9)
        assert abs(obs[0] - env.twin.angle_rad) <= q / 2 + 1e-12
    env.close()


def test_the_reward_is_tracking_error_and_valve_effort():
    rw = Reward(tracking_weight=100.0, effort_weight=0.1, closed_v=5.0, max_v=10.0, angle_limit_rad=0.7)
    assert rw.effort([5.0, 5.0]) == 0.0 and rw.effort([10.0, 0.0]) == 1.0 and rw.effort([7.5, 5.0]) == 0.125
    assert rw.step(0.1, 0.5) == pytest.approx(-(100.0 * 0.01 + 0.05), rel=1e-15)
    assert rw.early_end(10) == pytest.approx(10 * (100.0 * 1.4 ** 2 + 0.1))
    assert Reward(1.0, 1.0, 5.0, 10.0, 0.7, termination_penalty=3.0).early_end(10) == 3.0
    env = PamArmEnv("square-4bar", "residual", duration_s=0.05, tracking_weight=7.0, effort_weight=0.3)
    env.reset(seed=0)
    for _ in range(30):
        _, r, _, _, info = env.step([2.0])
        e = info["angle_ref_rad"] - info["angle_rad"]
        assert info["angle_rad"] == env.twin.angle_rad     # the true angle, after the period
        assert info["effort"] == rw.effort(env.command.u_v) and env.command.u_v != [5.0, 5.0]
        assert r == pytest.approx(-(7.0 * e * e + 0.3 * info["effort"]), rel=1e-12, abs=0)
    env.close()


def test_the_episode_ends_at_a_stop_with_its_penalty_and_a_finalized_log(tmp_path):
    env = PamArmEnv("square-4bar", "voltage", duration_s=3.0, log=str(tmp_path / "stop.mcap"))
    env.reset(seed=0)
    for k in range(3000):
        obs, r, term, trunc, info = env.step([10.0, 0.0])    # muscle 1 filled, 2 emptied: the arm rises to its stop
        if term:
            break
    assert term and not trunc and k < 2999
    assert abs(env.twin.angle_rad) >= env.twin.params.arm.angle_limit_rad - 0.01
    left = 3000 - (k + 1)
    assert r < -env.reward_spec.early_end(left) < 0
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step([5.0, 5.0])
    log = read_log(tmp_path / "stop.mcap")
    assert log.status == "complete" and "mechanical stop" in log.metadata[STATUS_NAME]["reason"]
    assert len(log) == k + 1
    env.close()


def test_a_divergence_terminates_the_episode_with_a_diverged_log(tmp_path, monkeypatch):
    real = Twin.step

    def step(self, *args, **kw):
        if self.step_count == 25:
            raise SimulationDiverged(self.time_s, "pressure of muscle_1 = -1 Pa is unphysical")
        return real(self, *args, **kw)
    monkeypatch.setattr(Twin, "step", step)
    env = PamArmEnv("square-4bar", "pressure", duration_s=0.1, log=str(tmp_path / "div.mcap"))
    ep = episode(env, 0)
    assert ep["term"] and len(ep["rew"]) == 26
    np.testing.assert_array_equal(ep["obs"][-1], ep["obs"][-2])     # the last good observation
    assert ep["rew"][-1] == -env.reward_spec.early_end(100 - 25)
    assert read_log(tmp_path / "div.mcap").status == "diverged"
    env.close()


def test_a_reset_or_close_before_the_end_finalizes_the_log_as_interrupted(tmp_path):
    env = PamArmEnv("square-4bar", "voltage", duration_s=0.1, log=str(tmp_path / "e{episode}.mcap"))
    episode(env, 0, n=30)
    episode(env, 1, n=40)
    env.close()
    for i, n in ((0, 30), (1, 40)):
        log = read_log(tmp_path / f"e{i}.mcap")
        assert log.status == "interrupted" and len(log) == n and not log.recovered


def test_domain_randomization_sets_the_episodes_parameters(tmp_path):
    env = PamArmEnv("square-4bar", "residual", duration_s=0.02, randomize=RANDOM, log=str(tmp_path / "r{episode}.mcap"))
    seen = []
    for seed in range(4):
        _, info = env.reset(seed=seed)
        env.step([0.0])
        pt = info["randomized"]
        assert 0.5 <= pt["payload.mass_kg"] <= 3.0 and 0.005 <= pt["params.arm.coulomb_friction_nm"] <= 0.0135
        assert pt["mismatch.valve_pct"] in (-10, 0, 10)
        assert env.twin.payload_kg == pt["payload.mass_kg"]
        assert env.twin.params.arm.coulomb_friction_nm == pt["params.arm.coulomb_friction_nm"]
        nominal = env.unwrapped._driver.inner.nominal
        phi = env.twin.params.valve.phi_coeffs[0]
        assert nominal.valve_phi_coeffs[0] == pytest.approx(phi * (1 + pt["mismatch.valve_pct"] / 100), rel=1e-12)
        seen.append(pt["payload.mass_kg"])
        friction = pt["params.arm.coulomb_friction_nm"]
    env.close()
    assert len(set(seen)) == 4
    log = read_log(tmp_path / "r3.mcap")         # the episode's values are in its log, as a sweep run's are
    assert json.loads(log.metadata["pamtwin"]["scenario"])["payload"]["mass_kg"] == seen[-1]
    assert json.loads(log.metadata["pamtwin"]["params"])["arm"]["coulomb_friction_nm"] == friction


def test_an_episode_reset_before_its_first_step_leaves_no_log(tmp_path):
    env = PamArmEnv("square-4bar", "voltage", duration_s=0.02, log=str(tmp_path / "n{episode}.mcap"))
    env.reset(seed=0)
    env.reset()
    env.step([5.0, 5.0])
    env.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["n1.mcap"]


BAD = [
    (dict(action="torque"), "action = 'torque': must be one of voltage, pressure, residual"),
    (dict(tracking_weight=-1.0), "tracking_weight = -1.0: must be >= 0"),
    (dict(preview_stride=0), "preview_stride = 0: must be >= 1"),
    (dict(duration_s=0), "duration_s = 0: must be > 0"),
    (dict(duration_s=0.0004), "duration_s = 0.0004: shorter than one control period"),
    (dict(scenario=3), "scenario = int: must be a bundled scenario name or a scenario file"),
    (dict(colour="red"), "colour: unknown key"),
    (dict(scenario="square-4baz"), "square-4baz"),
    (dict(scenario="open-loop-steps"), "open-loop"),
    (dict(scenario="pid-square-4bar", action="residual"), "action = 'residual'"),
    (dict(scenario="valve-pid-square", action="pressure"), "action = 'pressure'"),
    (dict(action="residual", randomize={"controller.type": {"choice": ["cascade", "pid-cascade"]}}),
     "the scenario's controller.type is 'pid-cascade'"),
    (dict(render_mode="human"), "render_mode = 'human'"),
    (dict(camera="top"), "camera = 'top': the model has no such camera; cameras: front"),
    (dict(render_width=4000), "render_width x render_height = 4000x360: larger than"),
    (dict(log="x{ep}.mcap"), "log = 'x{ep}.mcap'"),
    (dict(randomize={"payload.mass": {"uniform": [0, 1]}}), "randomize (payload.mass=0.0): payload.mass: unknown key"),
    (dict(randomize={"masses.payload": {"uniform": [0, 1]}}), "randomize.masses.payload: unknown key 'masses'"),
    (dict(randomize={"payload.mass_kg": {"uniform": [3, 1]}}), "randomize.payload.mass_kg.uniform = [3, 1]"),
    (dict(randomize={"payload.mass_kg": {"normal": [0, 1]}}), "randomize.payload.mass_kg.normal: unknown key"),
    (dict(randomize={"payload.mass_kg": {"uniform": [-2, 1]}}), "payload.mass_kg"),
    (dict(randomize=[1, 2]), "randomize = [1, 2]: must be a mapping"),
    (dict(sets={"mismatch.valve": 10}), "sets.mismatch.valve: unknown key"),
]


@pytest.mark.parametrize("kw, text", BAD, ids=[b[1][:40] for b in BAD])
def test_bad_arguments_are_one_line_errors_naming_field_and_value(kw, text):
    kw = {"duration_s": 0.01, **kw}
    with pytest.raises(PamtwinError) as e:
        PamArmEnv(**kw)
    msg = str(e.value)
    assert text in msg and "\n" not in msg, msg


def test_a_bad_action_is_a_one_line_error_and_an_out_of_range_one_is_clipped():
    env = PamArmEnv("square-4bar", "voltage", duration_s=0.02)
    env.reset(seed=0)
    with pytest.raises(PamtwinError, match=r"action = \[nan, 5.0\]: not finite; must be 2 finite real numbers"):
        env.step([math.nan, 5.0])
    with pytest.raises(PamtwinError, match=r"of shape \(1,\); must be 2 .*\(voltage mode; finite values outside"):
        env.step([5.0])
    env.step([12.0, -3.0])
    assert env.command.u_v == [10.0, 0.0]
    env.close()


def test_a_vector_env_of_two_workers_runs_the_same_episodes():
    fns = [lambda: PamArmEnv("square-4bar", "pressure", duration_s=0.05, sets=NOISY)] * 2
    venv = gymnasium.vector.AsyncVectorEnv(fns)
    try:
        obs, _ = venv.reset(seed=[3, 4])
        a = np.full((2, 2), 5.2e5)
        rows = [obs]
        for _ in range(20):
            obs, *_ = venv.step(a)
            rows.append(obs)
    finally:
        venv.close()
    single = PamArmEnv("square-4bar", "pressure", duration_s=0.05, sets=NOISY)
    for i, seed in enumerate((3, 4)):
        ep = episode(single, seed, np.full((20, 2), 5.2e5), n=20)
        np.testing.assert_array_equal(np.array(rows)[:, i], ep["obs"])
    single.close()


def test_the_bench_row_prints_env_steps_per_second():
    from pamtwin.cli.bench import measure_env, report_env
    r = measure_env(seconds=0.03)
    text = report_env(r)
    assert r["twin_step_per_s"] > 0 and r["env_step_per_s"] > 0 and r["vector_env_step_per_s"] > 0
    assert r["ratio_env_to_twin_step"] == pytest.approx(r["env_step_per_s"] / r["twin_step_per_s"])
    for line in ("Twin.step alone", "PamArmEnv.step", "AsyncVectorEnv, 2 workers"):
        assert line in text
    assert "steps/s" in text


RENDER = """
import sys, numpy as np, gymnasium, pamtwin.envs
from gymnasium.utils.env_checker import check_env
env = gymnasium.make("pamtwin/PamArm-v0", duration_s=0.05, render_mode="rgb_array", render_width=160, render_height=120)
env.reset(seed=0)
a = env.render()
for _ in range(20):
    env.step(np.array([10.0, 0.0]))
b = env.render()
assert a.shape == (120, 160, 3) and a.dtype == np.uint8 and a.std() > 5, (a.shape, a.dtype, a.std())
assert np.abs(a.astype(int) - b).sum() > 0      # the muscles' colours changed with the pressures
check_env(env.unwrapped)                         # with the render check
env.close()
print("ok")
"""


def test_render_rgb_array(gl, tmp_path):
    env = dict(os.environ, MUJOCO_GL=gl, PYOPENGL_PLATFORM=gl, PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, "-c", RENDER], capture_output=True, text=True, env=env, cwd=tmp_path,
                         timeout=300)
    assert res.returncode == 0 and res.stdout.strip().endswith("ok"), res.stderr[-3000:]


def test_a_fault_in_a_step_finalizes_the_log_and_needs_a_reset(tmp_path, monkeypatch):
    import pamtwin.envs.driver as driver
    real = driver.ActionDriver.__call__

    def call(self, t, twin):
        if round(t / self.dt) == 10:
            raise RuntimeError("valve card lost")
        return real(self, t, twin)
    monkeypatch.setattr(driver.ActionDriver, "__call__", call)
    env = PamArmEnv("square-4bar", "voltage", duration_s=0.05, log=str(tmp_path / "f.mcap"))
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="valve card lost"):
        for _ in range(50):
            env.step([5.0, 5.0])
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step([5.0, 5.0])
    log = read_log(tmp_path / "f.mcap")
    assert log.status == "failed" and "valve card lost" in log.metadata[STATUS_NAME]["reason"] and len(log) == 10
    env.reset(seed=0)                       # and the environment goes on
    env.close()
