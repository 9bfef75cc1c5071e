"""The native vector env: make_vec, autoreset modes, masks, seeding, dtypes, bad actions."""

import a1posture
import gymnasium as gym
import numpy as np
import pytest
from a1posture import A1PostureVectorEnv
from gymnasium.vector import AutoresetMode


def test_make_vec_returns_the_native_vector_env():
    envs = gym.make_vec("A1Posture-v0", num_envs=4, residual=True)
    base = envs.unwrapped if hasattr(envs, "unwrapped") else envs
    assert isinstance(base, A1PostureVectorEnv)
    assert not isinstance(base, (gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv))
    assert envs.num_envs == 4
    assert envs.single_observation_space.shape == (a1posture._native.OBS_DIM,)
    assert envs.single_action_space.shape == (12,)
    assert envs.observation_space.shape == (4, a1posture._native.OBS_DIM) and envs.action_space.shape == (4, 12)
    assert base.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = envs.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (4, a1posture._native.OBS_DIM)
    obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert rew.dtype == np.float64 and rew.shape == (4,)
    assert term.dtype == bool and trunc.dtype == bool
    assert info["posture"].shape == (4, 4) and info["_posture"].all()
    envs.close()


def test_env_i_with_seed_s_matches_a_single_env_with_seed_s_plus_i():
    envs = A1PostureVectorEnv(num_envs=3, residual=True, num_threads=2)
    obs, _ = envs.reset(seed=100)
    for i in range(3):
        single = gym.make("A1Posture-v0", residual=True)
        o, _ = single.reset(seed=100 + i)
        np.testing.assert_array_equal(o, obs[i])
    zeros = np.zeros((3, 12), np.float32)
    for _ in range(20):
        obs, _, _, _, info = envs.step(zeros)
    single = gym.make("A1Posture-v0", residual=True)
    single.reset(seed=102)
    for _ in range(20):
        o, *_ = single.step(np.zeros(12, np.float32))
    np.testing.assert_array_equal(o, obs[2])


def rollout(threads):
    envs = A1PostureVectorEnv(num_envs=6, residual=True, num_threads=threads, max_episode_steps=20)
    obs, _ = envs.reset(seed=7)
    rng = np.random.default_rng(0)
    out = [obs]
    for _ in range(50):
        obs, r, te, tr, _ = envs.step(rng.uniform(-1, 1, (6, 12)).astype(np.float32))
        out += [obs, r, te, tr]
    return b"".join(np.asarray(x).tobytes() for x in out)


def test_rollouts_are_bit_identical_with_one_and_two_threads():
    assert rollout(1) == rollout(2)


def short_batch(mode: str) -> tuple[A1PostureVectorEnv, np.ndarray]:
    """Two seeded residual envs in autoreset `mode` with 5-step episodes, and a zero action."""
    envs = A1PostureVectorEnv(num_envs=2, residual=True, max_episode_steps=5, autoreset_mode=mode)
    assert envs.metadata["autoreset_mode"] == AutoresetMode(mode.title().replace("_", ""))
    envs.reset(seed=0)
    return envs, np.zeros((2, 12), np.float32)


def test_next_step_autoreset_resets_on_the_following_step():
    envs, a = short_batch("next_step")
    for _ in range(5):
        obs, r, term, trunc, _ = envs.step(a)
    assert trunc.all() and not term.any()
    # The step after the end resets: reward 0, not done, first obs of a new episode.
    obs, r, term, trunc, info = envs.step(a)
    assert (r == 0).all() and not (term | trunc).any()
    assert not info["_posture"].any()
    assert np.all(obs[:, 11] > 0.2) and np.allclose(obs[:, 24:36], 0.0)
    obs, r, *_ = envs.step(a)
    assert (r > 0).all()


def test_same_step_autoreset_returns_final_obs_and_info():
    envs, a = short_batch("same_step")
    for _ in range(4):
        obs, _, _, trunc, info = envs.step(a)
        assert "final_obs" not in info
    prev = obs.copy()
    obs, r, term, trunc, info = envs.step(a)
    assert trunc.all()
    assert info["_final_obs"].all() and info["_final_info"].all()
    final = np.stack(info["final_obs"])
    assert final.shape == (2, a1posture._native.OBS_DIM)
    # The final observation continues the old episode; obs is a fresh start at rest.
    assert np.abs(final[:, 24:36]).max() > 0 and np.allclose(obs[:, 24:36], 0.0)
    assert np.abs(final[:, 12:24] - prev[:, 12:24]).max() < 0.05
    assert info["final_info"]["posture"].shape == (2, 4)


def test_reset_mask_resets_only_selected_envs():
    envs = A1PostureVectorEnv(num_envs=3, residual=True)
    envs.reset(seed=0)
    a = np.zeros((3, 12), np.float32)
    for _ in range(10):
        obs, *_ = envs.step(a)
    before = obs.copy()
    obs, _ = envs.reset(options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(obs[[0, 2]], before[[0, 2]])
    assert np.allclose(obs[1, 24:36], 0.0)
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.array([True, False])})


@pytest.mark.parametrize(
    "actions, exc, msg",
    [
        (np.zeros((2, 12), np.float32), ValueError, r"expected shape \(3, 12\)"),
        (np.zeros(12, np.float32), ValueError, r"expected shape \(3, 12\)"),
        (np.full((3, 12), np.nan, np.float32), ValueError, "finite"),
        (np.zeros((3, 12), np.int32), TypeError, "float32 or float64"),
    ],
)
def test_bad_actions_raise(actions, exc, msg):
    envs = A1PostureVectorEnv(num_envs=3)
    envs.reset(seed=0)
    with pytest.raises(exc, match=msg):
        envs.step(actions)


def test_bad_construction_raises():
    with pytest.raises(TypeError, match="unexpected keyword"):
        A1PostureVectorEnv(num_envs=2, colour="red")
    with pytest.raises(ValueError, match="num_envs"):
        A1PostureVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="num_threads"):
        A1PostureVectorEnv(num_envs=2, num_threads=0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        A1PostureVectorEnv(num_envs=2, autoreset_mode="sometimes")


def test_vector_frames_are_per_env():
    envs = A1PostureVectorEnv(num_envs=2, render_mode="rgb_array", render_width=160, render_height=120)
    envs.reset(seed=0)
    frames = envs.render()
    assert len(frames) == 2 and frames[0].shape == (120, 160, 3) and frames[0].dtype == np.uint8


def test_memory_does_not_grow_while_stepping():
    import resource

    envs = A1PostureVectorEnv(num_envs=8, residual=True, max_episode_steps=25)
    envs.reset(seed=0)
    a = np.zeros((8, 12), np.float32)
    for _ in range(300):
        envs.step(a)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for _ in range(1500):
        envs.step(a)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert rss1 - rss0 < 20_000  # KiB; the benchmark measures the 10^5-10^6 step figure


def episode(envs, steps=120):
    obs, _ = envs.reset()
    for _ in range(steps):
        obs, *_ = envs.step(np.zeros((envs.num_envs, 12), np.float32))
    return obs


def test_unseeded_vector_envs_draw_fresh_entropy():
    a = episode(gym.make_vec("A1Posture-v0", num_envs=2))
    b = episode(gym.make_vec("A1Posture-v0", num_envs=2))
    assert not np.array_equal(a, b)


def test_seed_list_seeds_env_i_with_its_own_seed():
    seeds = (5, 9, 2)
    envs = A1PostureVectorEnv(num_envs=3, residual=True)
    obs, info = envs.reset(seed=list(seeds))
    first = obs.copy()
    for _ in range(60):
        obs, *_ = envs.step(np.zeros((3, 12), np.float32))
    for i, s in enumerate(seeds):
        single = gym.make("A1Posture-v0", residual=True)
        o, single_info = single.reset(seed=s)
        np.testing.assert_array_equal(o, first[i])
        np.testing.assert_array_equal(single_info["command"], info["command"][i])
        for _ in range(60):
            o, *_ = single.step(np.zeros(12, np.float32))
        np.testing.assert_array_equal(o, obs[i])
    # with a mask, only the masked envs take their seed
    before = obs.copy()
    obs, _ = envs.reset(seed=[1, 2, 3], options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(obs[[0, 2]], before[[0, 2]])
    np.testing.assert_array_equal(obs[1], gym.make("A1Posture-v0", residual=True).reset(seed=2)[0])


@pytest.mark.parametrize(
    "seed, msg",
    [([1, 2], r"one seed per env \(3\), got 2"), ([1, -2, 3], r"seed\[1\].*non-negative"), ([1, 2.5, 3], r"seed\[1\]")],
)
def test_bad_seed_lists_raise(seed, msg):
    envs = A1PostureVectorEnv(num_envs=3)
    with pytest.raises(ValueError, match=msg):
        envs.reset(seed=seed)


def test_reset_info_holds_the_command_with_a_mask():
    envs = A1PostureVectorEnv(num_envs=3, residual=True)
    _, info = envs.reset(seed=0)
    assert info["command"].shape == (3, 4) and info["_command"].all()
    single = gym.make("A1Posture-v0", residual=True)
    np.testing.assert_array_equal(single.reset(seed=1)[1]["command"], info["command"][1])
    _, info = envs.reset(options={"reset_mask": np.array([False, True, False])})
    assert info["_command"].tolist() == [False, True, False]


def test_disabled_autoreset_needs_an_explicit_reset():
    envs, a = short_batch("disabled")
    for _ in range(5):
        obs, r, term, trunc, _ = envs.step(a)
    assert trunc.all()
    with pytest.raises(RuntimeError, match=r"ended and autoreset_mode is 'disabled'"):
        envs.step(a)
    obs, _ = envs.reset(options={"reset_mask": np.array([True, True])})
    assert np.allclose(obs[:, 24:36], 0.0)
    obs, r, term, trunc, info = envs.step(a)
    assert (r > 0).all() and info["_posture"].all()


def test_step_and_reset_after_close_raise_a_clear_error():
    envs = A1PostureVectorEnv(num_envs=2)
    envs.reset(seed=0)
    envs.close()
    with pytest.raises(RuntimeError, match="is closed"):
        envs.step(np.zeros((2, 12), np.float32))
    with pytest.raises(RuntimeError, match="is closed"):
        envs.reset(seed=0)
