"""The robots' Gymnasium environment (``pamtwin/PamDelta-v0``): API, the episode against the twin it drives,
reward, termination, a carried part, errors."""
import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from pamtwin.envs.registration import DELTA_ENV_ID, register_envs
from pamtwin.errors import ActionError, ScenarioError
from pamtwin.run.loop import loop_steps
from pamtwin.run.drivers import Command
from pamtwin.run.session import session
from pamtwin.robot.run import load_robot_scenario

register_envs()


def test_the_delta_environment_passes_gymnasiums_checker():
    env = gymnasium.make(DELTA_ENV_ID, duration_s=0.05)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        assert env.action_space.shape == (6,) and env.observation_space.shape == (3 + 3 + 6 + 3 * 11,)
    finally:
        env.close()


class _Fixed:
    """Valve voltages per period, as the agent gives them."""

    def __init__(self, actions):
        self.actions, self.k = actions, 0

    def reset(self, twin):
        self.k = 0

    def __call__(self, t, twin):
        self.k += 1
        return Command(list(self.actions[self.k - 1]))


@pytest.mark.parametrize("scenario", ["delta-pick-place", "arm2-square"])
def test_an_episode_is_the_twin_driven_by_the_actions(scenario):
    """The observations are the angles, their backward differences, the pressure sensors and the references of a
    twin of the scenario driven by the same voltages through the one loop (built apart here); the reward is the
    module's formula on the true angles; two episodes with the same actions are equal bit for bit."""
    n = 40
    env = gymnasium.make(DELTA_ENV_ID, scenario=scenario, duration_s=0.1, preview_steps=2, preview_stride=5)
    rng = np.random.default_rng(3)
    actions = 5.0 + rng.uniform(-1.5, 1.5, size=(n, env.action_space.shape[0]))
    runs = []
    for _ in range(2):
        obs, _ = env.reset()
        got = [obs]
        rewards = []
        for a in actions:
            obs, r, term, trunc, info = env.step(a)
            assert not term and not trunc
            got.append(obs)
            rewards.append(r)
        runs.append((np.array(got), np.array(rewards)))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    env.close()
    with session(load_robot_scenario(scenario, duration_s=0.1)) as s:
        tw, refs, nj = s.twin, np.asarray(s.driver.refs), len(s.twin.qadr)
        steps = loop_steps(tw, _Fixed(actions), n + 1, (), pause=True)
        prev = None
        for k in range(n + 1):
            assert next(steps) == k
            q = tw.angles_rad()
            obs = runs[0][0][k]
            np.testing.assert_array_equal(obs[:nj], q)
            if prev is not None:
                np.testing.assert_allclose(obs[nj:2 * nj], (q - prev) / tw.control_dt_s, rtol=1e-12)
                e = np.linalg.norm(refs[k] - q)
                u = actions[k - 1]
                effort = np.mean(((u - 5.0) / 5.0) ** 2)
                assert runs[0][1][k - 1] == pytest.approx(-(100.0 * e * e + 0.1 * effort), rel=1e-12)
            np.testing.assert_array_equal(obs[2 * nj:2 * nj + tw.n_muscles], tw.sensor_pressures_pa())
            np.testing.assert_array_equal(obs[2 * nj + tw.n_muscles:], refs[[k, k + 5, k + 10]].ravel())
            prev = q
        steps.close()


def test_a_joint_at_its_stop_ends_the_episode_with_the_penalty():
    """Axis 1's muscle a full open and b vented drive axis 1 onto its stop: terminated, the penalty paid, then
    ``step`` needs a reset."""
    env = gymnasium.make(DELTA_ENV_ID, duration_s=2.0, stop_margin_rad=0.05)
    env.reset()
    u = np.array([10.0, 0.0, 5.0, 5.0, 5.0, 5.0])
    for k in range(2000):
        obs, r, term, trunc, info = env.step(u)
        if term or trunc:
            break
    assert term and not trunc
    lim = env.unwrapped.limits_rad
    assert obs[0] >= lim[0, 1] - 0.05 or obs[0] <= lim[0, 0] + 0.05
    assert r < -env.unwrapped.reward_spec.worst_step          # the periods left are paid
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(u)
    env.close()
    with pytest.raises(gymnasium.error.ClosedEnvironmentError):
        env.reset()


def test_a_carried_part_is_picked_and_placed_as_in_the_scenario():
    """delta-pick-place-fast carries its part: the twin's payload changes at the scenario's steps."""
    env = gymnasium.make(DELTA_ENV_ID, scenario="delta-pick-place-fast", stop_margin_rad=0.0)
    env.reset()
    events = env.unwrapped.payload_events
    assert events, "the scenario carries a part"
    tw = env.unwrapped.twin
    seen = {tw.payload_kg}
    first = events[0][0]
    for _ in range(first + 1):
        env.step(np.full(6, 5.0))
        seen.add(tw.payload_kg)
    assert events[0][1] in seen and len(seen) == 2
    env.close()


def test_bad_input_is_refused_in_one_line():
    env = gymnasium.make(DELTA_ENV_ID, duration_s=0.05)
    env.reset()
    for bad in ([1.0, 2.0], [np.nan] * 6, "x", np.zeros((2, 3))):
        with pytest.raises(ActionError) as e:
            env.step(bad)
        assert "\n" not in str(e.value) and "6 finite real numbers" in str(e.value)
    obs, *_ = env.step(np.full(6, 99.0))     # clipped to the space
    assert env.unwrapped.last_action == [10.0] * 6
    env.close()
    with pytest.raises(ScenarioError, match="PamArm-v0"):
        gymnasium.make(DELTA_ENV_ID, scenario="square-4bar")
    with pytest.raises(ScenarioError, match="action"):
        gymnasium.make(DELTA_ENV_ID, action="torque")
    with pytest.raises(ScenarioError, match=r"action = 'residual': needs the cascade's computed torque"):
        gymnasium.make(DELTA_ENV_ID, scenario="delta-pick-place-pid", action="residual")


def _run_of(scenario: str, duration_s: float):
    """The true joint angles of the scenario's own closed-loop run, per period (the one loop, paused)."""
    sc = load_robot_scenario(scenario, duration_s=duration_s)
    angles = []
    with session(sc) as s:
        for _ in loop_steps(s.twin, s.driver, s.n_steps, (), pause=True):
            angles.append(s.twin.angles_rad())
    return np.array(angles)


@pytest.mark.parametrize("scenario", ["delta-pick-place", "arm2-square"])
def test_pressure_and_residual_modes_reproduce_the_cascade(scenario):
    """Residual 0 is the scenario's cascade, and the cascade's own pressure references given as the pressure
    mode's actions give its valve voltages: both episodes follow the scenario's run bit for bit; another
    action changes them (the modes act)."""
    n = 60
    angles = _run_of(scenario, n * 1e-3)
    from pamtwin.robot.run import run_robot_scenario
    sc = load_robot_scenario(scenario, duration_s=n * 1e-3)
    prefs = []
    run_robot_scenario(sc, None, progress=False,
                       on_sample=lambda smp: prefs.append([smp[f"p{i}_ref_pa"] for i in range(1, 99)
                                                           if f"p{i}_ref_pa" in smp]))
    for mode, actions in (("residual", np.zeros((n, angles.shape[1]))), ("pressure", np.array(prefs))):
        env = gymnasium.make(DELTA_ENV_ID, scenario=scenario, duration_s=n * 1e-3, action=mode)
        assert env.action_space.shape == actions.shape[1:]
        env.reset()
        got = []
        for a in actions[:n - 1]:
            obs, r, term, trunc, info = env.step(a)
            got.append(env.unwrapped.twin.angles_rad())
        np.testing.assert_array_equal(np.array(got), angles[1:n], err_msg=mode)
        # a different action: the trajectory departs from the cascade's
        env.reset()
        other = actions[0] + (1.0 if mode == "residual" else 2e4)
        for _ in range(20):
            env.step(other)
        assert np.abs(env.unwrapped.twin.angles_rad() - angles[20]).max() > 1e-6, mode
        env.close()


def test_the_pressure_and_residual_environments_pass_gymnasiums_checker():
    for mode, shape in (("pressure", (6,)), ("residual", (3,))):
        env = gymnasium.make(DELTA_ENV_ID, duration_s=0.05, action=mode)
        try:
            check_env(env.unwrapped, skip_render_check=True)
            assert env.action_space.shape == shape
        finally:
            env.close()


def test_an_episode_log_is_a_robot_log_of_the_episode(tmp_path):
    """``log=``: one robot log per episode, its joint topics the episode's true angles and its references the
    task's; check_env's resets before a first step leave no file; a reset mid-episode finalizes it."""
    from pamtwin.log.reader import read_log
    from pamtwin.log.robot import read_robot
    pattern = str(tmp_path / "ep-{episode}.mcap")
    env = gymnasium.make(DELTA_ENV_ID, scenario="arm2-square", duration_s=0.03, log=pattern, action="residual")
    obs, info = env.reset()
    assert info["log"] == pattern.format(episode=0)
    angles, done = [], False
    while not done:
        obs, r, term, trunc, _ = env.step(np.zeros(2))
        angles.append(env.unwrapped.twin.angles_rad())
        done = term or trunc
    env.reset()
    env.step(np.zeros(2))
    env.close()
    log = read_log(pattern.format(episode=0))
    rl = read_robot(log)
    assert log.status == "complete" and len(log) == 30
    np.testing.assert_array_equal(rl.joints["shoulder"]["q_rad"][1:], np.array(angles)[:-1, 0])
    ref = env.unwrapped._refs[:30, 1]
    np.testing.assert_array_equal(rl.joints["elbow"]["q_ref_rad"], ref)
    assert np.all(np.isfinite(rl.joints["elbow"]["tau_ref_nm"]))
    second = read_log(pattern.format(episode=1))
    assert second.status == "interrupted" and len(second) == 1
    env = gymnasium.make(DELTA_ENV_ID, duration_s=0.05, log=str(tmp_path / "chk-{episode}.mcap"))
    for _ in range(3):          # resets before a first step, as check_env makes them
        env.reset()
    env.step(np.full(6, 5.0))
    env.close()
    assert [p.name for p in tmp_path.glob("chk-*.mcap")] == ["chk-2.mcap"]
    assert read_log(tmp_path / "chk-2.mcap").extra["/pam/plate"]       # the Delta's own topic too
    with pytest.raises(ScenarioError, match="log = "):
        gymnasium.make(DELTA_ENV_ID, log=str(tmp_path / "x-{nope}.mcap"))


RENDER = """
import gymnasium, numpy as np
from gymnasium.utils.env_checker import check_env
import pamtwin.envs
env = gymnasium.make("pamtwin/PamDelta-v0", duration_s=0.2, render_mode="rgb_array", render_width=160,
                     render_height=120, camera="side")
env.reset(seed=0)
a = env.render()
assert a.shape == (120, 160, 3) and a.dtype == np.uint8 and a.std() > 5
for _ in range(150):
    *_, term, trunc, _ = env.step(np.array([10.0, 0.0] * 3))   # every axis driven one way: the muscles fill
    if term or trunc:
        break
b = env.render()
assert np.abs(a.astype(int) - b).mean() > 0.5
check_env(env.unwrapped)                          # with the render check
env.close()
print("ok")
"""


def test_render_rgb_array(gl, tmp_path):
    import os
    import subprocess
    import sys
    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    env = dict(os.environ, MUJOCO_GL=gl, PYOPENGL_PLATFORM=gl, PYTHONPATH=str(root))
    res = subprocess.run([sys.executable, "-c", RENDER], capture_output=True, text=True, env=env, cwd=tmp_path,
                         timeout=300)
    assert res.returncode == 0 and res.stdout.strip().endswith("ok"), res.stderr[-3000:]


@pytest.mark.parametrize("kw, text", [(dict(render_mode="human"), "render_mode = 'human'"),
                                      (dict(camera="nope"), "camera = 'nope': the model has no such camera"),
                                      (dict(render_width=9000), "render_width = 9000")])
def test_bad_render_settings_are_refused_in_one_line(kw, text):
    from pamtwin.envs.robot_env import PamRobotEnv     # gymnasium.make wraps a 'human' request itself
    with pytest.raises(ScenarioError, match=text):
        PamRobotEnv("delta-pick-place", duration_s=0.05, **kw)


def test_randomized_episodes_are_the_scenario_with_their_values():
    """``randomize``: each episode's values drawn from the seed, reported in ``info``, and the episode is the
    scenario run with them (its payload and a parameter of the twin); ``sets`` fix values for every episode;
    bad keys and values are one-line errors when the environment is made."""
    env = gymnasium.make(DELTA_ENV_ID, scenario="arm2-square", duration_s=0.02, sets={"payload_kg": 0.5},
                         randomize={"params.valve.sonic_conductance_m3_s_pa": {"uniform": [2e-8, 3e-8]},
                                    "controller.pm_bar": {"choice": [2.5, 3.5]}})
    seen = []
    for seed in (1, 2, 1):
        _, info = env.reset(seed=seed)
        point = info["randomized"]
        assert set(point) == {"params.valve.sonic_conductance_m3_s_pa", "controller.pm_bar"}
        tw = env.unwrapped.twin
        assert tw.setup.params.valve.sonic_conductance_m3_s_pa == point["params.valve.sonic_conductance_m3_s_pa"]
        assert tw.payload_kg == 0.5
        for _ in range(5):
            env.step(np.zeros(4) + 5.0)
        seen.append((point, tw.angles_rad().tolist()))
    env.close()
    assert seen[0] == seen[2] and seen[0][0] != seen[1][0]          # the seed decides the episode
    for kw, text in ((dict(randomize={"payload_kg": {"uniform": [0, 99]}}), r"randomize \(payload_kg=99"),
                     (dict(randomize={"nope": {"choice": [1]}}), "nope"),
                     (dict(randomize={"payload_kg": {"uniform": [1, 0]}}), "uniform"),
                     (dict(sets={"params.valve.sonic_conductance_m3_s_pa": -1}), "sonic_conductance")):
        with pytest.raises(ScenarioError, match=text):
            gymnasium.make(DELTA_ENV_ID, scenario="arm2-square", duration_s=0.02, **kw)


def test_make_vec_gives_n_robot_environments_each_the_single_one():
    """``gymnasium.make_vec``: N environments stepped together, each equal to a single environment given the
    same actions."""
    acts = 5.0 + np.random.default_rng(0).uniform(-1, 1, size=(10, 2, 6))
    v = gymnasium.make_vec(DELTA_ENV_ID, num_envs=2, duration_s=0.02)
    v.reset(seed=0)
    got = [v.step(a)[0] for a in acts]
    v.close()
    single = gymnasium.make(DELTA_ENV_ID, duration_s=0.02)
    single.reset(seed=0)
    alone = [single.step(a[1])[0] for a in acts]
    single.close()
    np.testing.assert_array_equal(np.array(got)[:, 1], np.array(alone))


@pytest.mark.parametrize("mode", ["pressure", "residual"])
def test_the_effort_is_the_valves_opening_in_every_mode(mode):
    """The reward's effort is the valve voltages' mean squared opening (the command the period ran), not the
    action's units (Pa, N m)."""
    from pamtwin.envs.reward import Reward
    env = gymnasium.make(DELTA_ENV_ID, scenario="arm2-square", duration_s=0.02, action=mode)
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(env.action_space.sample())
    u = env.unwrapped._driver.last.u_v
    assert len(u) == 4 and 0.0 <= info["effort"] <= 1.0
    assert info["effort"] == Reward.effort(env.unwrapped.reward_spec, u)
    env.close()
