"""pamtwin.envs.vector: N environments as one batch, each sub-environment the single environment bit for bit."""
import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.vector import AutoresetMode, VectorEnv  # noqa: E402

from pamtwin.envs import ENV_ID, PamArmEnv  # noqa: E402
from pamtwin.envs.vector import PamArmVectorEnv  # noqa: E402
from pamtwin.errors import ActionError, ScenarioError  # noqa: E402
from pamtwin.twin import native  # noqa: E402

pytestmark = pytest.mark.skipif(not native.available(), reason="the vector env runs the native kernel's batch")

NOISY = {"noise.pressure_std_bar": 0.01, "noise.angle_std_deg": 0.05, "noise.encoder_counts_per_rev": 20000}


def _actions(space, n, seed):
    space.seed(seed)
    return [space.sample() for _ in range(n)]


def _vector_run(venv, seed, actions):
    obs, _ = venv.reset(seed=seed)
    rows = {"obs": [obs], "reward": [], "terminated": [], "truncated": [], "infos": []}
    for a in actions:
        obs, r, te, tr, info = venv.step(a)
        rows["obs"].append(obs)
        rows["reward"].append(r)
        rows["terminated"].append(te)
        rows["truncated"].append(tr)
        rows["infos"].append(info)
    return {k: (v if k == "infos" else np.array(v)) for k, v in rows.items()}


def _check_sub_env(env, seed, actions, run, i):
    """Sub-environment ``i`` of a NEXT_STEP ``run`` against ``env`` stepped with the same actions."""
    obs, _ = env.reset(seed=seed)
    np.testing.assert_array_equal(obs, run["obs"][0][i])
    done, episodes, steps = False, 1, 0
    for t, a in enumerate(actions):
        if done:           # the vector env's next step is this sub-environment's reset
            obs, _ = env.reset()
            episodes += 1
            np.testing.assert_array_equal(obs, run["obs"][t + 1][i])
            assert run["reward"][t][i] == 0.0 and not run["terminated"][t][i] and not run["truncated"][t][i]
            done = False
            continue
        obs, r, te, tr, info = env.step(a[i])
        steps += 1
        np.testing.assert_array_equal(obs, run["obs"][t + 1][i], err_msg=f"step {t}")
        assert (r, te, tr) == (run["reward"][t][i], run["terminated"][t][i], run["truncated"][t][i]), t
        assert info["angle_rad"] == run["infos"][t]["angle_rad"][i]
        assert info["effort"] == run["infos"][t]["effort"][i]
        done = te or tr
    return episodes, steps


@pytest.mark.parametrize("mode", ["voltage", "pressure", "residual"])
def test_each_sub_env_is_the_single_env_over_episodes_with_random_actions(mode):
    """Random actions over three episodes of 0.08 s, with sensor noise and encoder quantization: every
    sub-environment's observations, rewards and ends are PamArmEnv's of its seed, bit for bit."""
    kw = dict(duration_s=0.08, sets=NOISY)
    n = 3
    venv = PamArmVectorEnv(n, "square-4bar", mode, **kw)
    actions = _actions(venv.action_space, 250, seed=7)
    run = _vector_run(venv, 10, actions)
    venv.close()
    env = PamArmEnv("square-4bar", mode, **kw)
    for i in range(n):
        episodes, _ = _check_sub_env(env, 10 + i, actions, run, i)
        assert episodes >= 3
    env.close()
    assert not np.array_equal(run["obs"][:, 0], run["obs"][:, 1])    # the seeds differ


def test_randomized_episodes_equal_the_single_env():
    """Per-episode payload and friction (a twin of its own per episode): each sub-environment still
    equals the single env, and the models no member runs on any more are released."""
    randomize = {"payload.mass_kg": {"uniform": [0.5, 4.0]},
                 "params.arm.coulomb_friction_nm": {"uniform": [0.005, 0.0135]}}
    kw = dict(duration_s=0.03, randomize=randomize)
    venv = PamArmVectorEnv(2, "square-4bar", "voltage", **kw)
    actions = _actions(venv.action_space, 100, seed=1)
    run = _vector_run(venv, 5, actions)
    assert len(venv.batch._copies) <= 2 and len(venv.batch._twins) <= 2
    venv.close()
    env = PamArmEnv("square-4bar", "voltage", **kw)
    for i in range(2):
        episodes, _ = _check_sub_env(env, 5 + i, actions, run, i)
        assert episodes >= 3
    env.close()


def test_make_vec_with_the_vector_entry_point():
    venv = gymnasium.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", action="pressure",
                              duration_s=0.02)
    assert isinstance(venv.unwrapped, PamArmVectorEnv) and isinstance(venv, VectorEnv)
    assert venv.num_envs == 3 and venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert venv.action_space.shape == (3, 2) and venv.observation_space.shape == (3, 15)
    single = PamArmEnv("square-4bar", "pressure", duration_s=0.02)
    assert venv.single_action_space == single.action_space
    assert venv.single_observation_space == single.observation_space
    assert venv.unwrapped.observation_names == single.observation_names
    single.close()
    obs, info = venv.reset(seed=0)
    assert obs.shape == (3, 15) and info["episode"].tolist() == [0, 0, 0] and info["_episode"].all()
    obs, r, te, tr, info = venv.step(np.full((3, 2), 5e5))
    assert r.shape == (3,) and info["_t_s"].all() and np.all(info["t_s"] == 1e-3)
    venv.close()
    with pytest.raises(gymnasium.error.ClosedEnvironmentError):
        venv.step(np.full((3, 2), 5e5))


def test_one_and_two_threads_give_the_same_steps():
    runs = []
    for nthread in (1, 2):
        venv = PamArmVectorEnv(4, "square-4bar", "voltage", duration_s=0.05, sets=NOISY, nthread=nthread)
        actions = _actions(venv.action_space, 120, seed=3)
        runs.append(_vector_run(venv, 0, actions))
        venv.close()
    for key in ("obs", "reward", "terminated", "truncated"):
        np.testing.assert_array_equal(runs[0][key], runs[1][key])


def test_next_step_autoreset_resets_the_ended_sub_env_at_the_next_step():
    venv = PamArmVectorEnv(2, "square-4bar", "pressure", duration_s=0.005)
    first, _ = venv.reset(seed=[4, None])
    a = np.full((2, 2), 5e5)
    for _ in range(4):
        _, _, te, tr, _ = venv.step(a)
        assert not (te.any() or tr.any())
    _, _, te, tr, _ = venv.step(a)                 # the fifth period ends the episodes (truncation)
    assert tr.all() and not te.any()
    obs, r, te, tr, info = venv.step(a)            # the reset, not a step
    assert not (te.any() or tr.any()) and np.all(r == 0.0)
    assert info["episode"].tolist() == [1, 1] and info["_episode"].all() and np.all(info["t_s"] == 0.0)
    assert "_effort" not in info or not info["_effort"].any()
    single = PamArmEnv("square-4bar", "pressure", duration_s=0.005)
    single.reset(seed=4)
    for _ in range(5):
        single.step(a[0])
    np.testing.assert_array_equal(obs[0], single.reset()[0])      # sub-env 0's second episode
    single.close()
    obs, r, te, tr, info = venv.step(a)
    assert np.all(info["t_s"] == 1e-3)
    venv.close()


def test_same_step_autoreset_gives_the_final_observation_in_the_info():
    runs = {}
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        venv = PamArmVectorEnv(2, "square-4bar", "voltage", duration_s=0.004, autoreset_mode=mode)
        assert venv.metadata["autoreset_mode"] is mode
        runs[mode] = _vector_run(venv, 2, [np.full((2, 2), 5.2)] * 9)
        venv.close()
    nxt, same = runs[AutoresetMode.NEXT_STEP], runs[AutoresetMode.SAME_STEP]
    info = same["infos"][3]                         # the fourth step ends the first episodes
    assert same["truncated"][3].all() and info["_final_obs"].all()
    for i in range(2):
        np.testing.assert_array_equal(info["final_obs"][i], nxt["obs"][4][i])
    np.testing.assert_array_equal(same["obs"][4], nxt["obs"][5])       # the new episode's first observation
    assert info["episode"].tolist() == [1, 1]
    np.testing.assert_array_equal(same["reward"][4:8], nxt["reward"][5:9])   # same step: no reset step


def test_disabled_autoreset_and_other_unsupported_arguments_are_refused():
    with pytest.raises(ScenarioError, match="autoreset_mode = .*: must be one of NEXT_STEP, SAME_STEP"):
        PamArmVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(ScenarioError, match="num_envs = 0: must be an integer"):
        PamArmVectorEnv(0)
    with pytest.raises(ScenarioError, match="log = 'x.mcap'"):
        PamArmVectorEnv(2, log="x.mcap")
    with pytest.raises(ScenarioError, match="render_mode = 'rgb_array'"):
        PamArmVectorEnv(2, render_mode="rgb_array")
    with pytest.raises(ScenarioError, match="preview_steps"):
        PamArmVectorEnv(2, preview_steps=-1)


def test_a_bad_action_is_the_single_envs_error_and_steps_nothing():
    venv = PamArmVectorEnv(2, "square-4bar", "voltage", duration_s=0.02)
    single = PamArmEnv("square-4bar", "voltage", duration_s=0.02)
    venv.reset(seed=0)
    good = np.full((2, 2), 5.5)
    venv.step(good)
    bad = good.copy()
    bad[1, 0] = np.nan
    with pytest.raises(ActionError) as exc:
        venv.step(bad)
    with pytest.raises(ActionError) as one:
        single.reset(seed=0)
        single.step(bad[1])
    text = str(exc.value)
    assert text.startswith("actions[1] = [nan, 5.5]: not finite") and "\n" not in text
    assert text.split(": ", 1)[1] == str(one.value).split(": ", 1)[1]      # the single env's words
    with pytest.raises(ActionError, match=r"actions = .*: of shape \(2,\), not \(2, 2\)"):
        venv.step(np.array([5.0, 5.0]))
    with pytest.raises(ActionError, match="of dtype <U1"):
        venv.step(np.full((2, 2), "a"))
    with pytest.raises(ActionError, match="a str"):
        venv.step("55")
    obs, *_ = venv.step(np.full((2, 2), 12.0))       # clipped to 10 V, and the refused calls stepped nothing
    single.reset(seed=0)
    single.step(good[0])
    np.testing.assert_array_equal(obs[0], single.step(np.array([10.0, 10.0]))[0])
    single.close()
    venv.close()


def test_the_bench_measures_the_native_vector_env_against_one_env():
    from pamtwin.cli.bench import measure_native_vector_env
    r = measure_native_vector_env(20, num_envs=4)
    assert r["native_vector_env_envs"] == 4 and r["env_voltage_step_per_s"] > 0
    assert r["ratio_native_vector_env_to_env"] == pytest.approx(
        r["native_vector_env_step_per_s"] / r["env_voltage_step_per_s"])


def test_a_diverged_sub_env_terminates_with_its_last_observation_and_the_others_go_on():
    from pamtwin.errors import SimulationDiverged
    a = np.full((2, 2), 5.3)
    clean = PamArmVectorEnv(2, "square-4bar", "voltage", duration_s=0.02)
    ref = _vector_run(clean, 1, [a] * 5)
    clean.close()
    venv = PamArmVectorEnv(2, "square-4bar", "voltage", duration_s=0.02)
    step = venv.batch.step

    def failing(ids=None):
        out = step(ids)
        if venv.batch.members[1].step_count == 3:
            out[1] = SimulationDiverged(0.003, "injected")
        return out
    venv.batch.step = failing
    run = _vector_run(venv, 1, [a] * 5)
    venv.close()
    info = run["infos"][2]
    assert run["terminated"][2][1] and not run["truncated"][2][1]
    assert run["reward"][2][1] == -venv.reward_spec.early_end(20 - 2)
    np.testing.assert_array_equal(run["obs"][3][1], run["obs"][2][1])          # the last good observation
    assert "injected" in info["diverged"][1] and info["_diverged"].tolist() == [False, True]
    assert not info["_angle_rad"][1] and info["_angle_rad"][0]
    np.testing.assert_array_equal(run["obs"][:, 0], ref["obs"][:, 0])           # the other sub-env goes on
    assert run["infos"][3]["episode"][1] == 1 and run["infos"][3]["_episode"].tolist() == [False, True]
