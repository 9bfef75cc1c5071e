"""The stable-baselines3 VecEnv adapter (a1posture.sb3): semantics, wrappers, a PPO smoke run."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import a1posture  # noqa: E402,F401
from a1posture import _native  # noqa: E402
from a1posture.sb3 import A1PostureSB3VecEnv, make_vec_env  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize  # noqa: E402

SHORT = dict(residual=True, max_episode_steps=5)  # 5 control steps per episode


def test_is_an_sb3_vecenv_with_the_env_spaces():
    venv = make_vec_env(3, num_threads=1, seed=0, residual=True)
    assert isinstance(venv, VecEnv) and isinstance(venv, A1PostureSB3VecEnv)
    assert venv.num_envs == 3
    assert venv.observation_space.shape == (_native.OBS_DIM,) and venv.observation_space.dtype == np.float32
    assert venv.action_space.shape == (12,)
    assert venv.get_attr("config")[0]["action_scale"] == pytest.approx(0.1)  # residual default
    assert make_vec_env(1, 1).get_attr("config")[0]["action_scale"] == pytest.approx(1.0)
    obs = venv.reset()
    assert obs.shape == (3, _native.OBS_DIM) and obs.dtype == np.float32
    obs, rew, done, infos = venv.step(np.zeros((3, 12), np.float32))
    assert obs.shape == (3, _native.OBS_DIM) and rew.shape == (3,) and rew.dtype == np.float32
    assert done.dtype == np.bool_ and len(infos) == 3
    for key in ("reward_orientation", "reward_height", "posture", "command", "foot_slip"):
        assert key in infos[0]
    assert infos[0]["posture"].shape == (4,)
    venv.close()


def test_matches_single_envs_and_terminal_observation_is_pre_reset():
    n, seed, steps = 3, 10, 12
    venv = make_vec_env(n, num_threads=1, seed=seed, **SHORT)
    singles = [gym.make("A1Posture-v0", **SHORT) for _ in range(n)]
    obs = venv.reset()
    single_obs = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs, single_obs)
    first_obs = obs.copy()
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, 12)).astype(np.float32)
    done_seen = 0
    for t in range(steps):
        obs, rew, done, infos = venv.step(actions[t])
        for i, e in enumerate(singles):
            o, r, term, trunc, _ = e.step(actions[t, i])
            assert done[i] == (term or trunc)
            assert rew[i] == pytest.approx(r, rel=1e-6)
            if done[i]:
                done_seen += 1
                # the observation before the reset, equal to the single env's last one
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] is True
                # same-step reset: the returned obs starts the next episode (at rest, zero action)
                assert not np.array_equal(obs[i], o)
                np.testing.assert_array_equal(obs[i][24:], first_obs[i][24:])
                e.reset()
            else:
                np.testing.assert_array_equal(obs[i], o)
                assert "terminal_observation" not in infos[i]
                assert "TimeLimit.truncated" not in infos[i]
    assert done_seen == 2 * n  # at steps 5 and 10
    venv.close()


def test_terminated_is_not_time_limit_truncated():
    venv = make_vec_env(2, num_threads=1, seed=0, residual=False)
    venv.reset()
    for _ in range(100):  # every joint at +1 rad from the standing pose: the trunk falls
        _, _, done, infos = venv.step(np.ones((2, 12)))
        if done.any():
            break
    assert done.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is False
        assert info["terminal_observation"].shape == (_native.OBS_DIM,)


def test_seed_reset_and_per_env_access():
    venv = make_vec_env(4, num_threads=1, seed=0, residual=True)
    assert list(venv.seed(5)) == [5, 6, 7, 8]
    a = venv.reset()
    venv.seed(5)
    b = venv.reset()
    np.testing.assert_array_equal(a, b)
    # seed s: env i behaves like a single env seeded s + i (a random schedule: compare commands)
    act = np.zeros((4, 12))
    for _ in range(300):
        obs, *_ = venv.step(act)
    single = gym.make("A1Posture-v0", residual=True)
    o, _ = single.reset(seed=7)
    for _ in range(300):
        o, *_ = single.step(np.zeros(12))
    np.testing.assert_array_equal(obs[2], o)

    assert venv.get_attr("render_mode") == [None] * 4
    venv.set_attr("tag", "x", indices=[1, 2])
    assert venv.get_attr("tag", indices=[1, 2]) == ["x", "x"]
    with pytest.raises(AttributeError):
        venv.get_attr("tag", indices=0)
    targets = venv.env_method("ik_targets")
    assert len(targets) == 4 and targets[0].shape == (12,)
    np.testing.assert_array_equal(np.stack(targets), venv.ik_targets())
    sched = np.tile([0.1, 0.0, 0.0, 0.28], (20, 1))
    (o3,) = venv.env_method("set_command_schedule", sched, indices=3)
    np.testing.assert_allclose(o3[:4], [0.1, 0.0, 0.0, 0.28], atol=1e-6)
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 4
    with pytest.raises(IndexError):
        venv.get_attr("config", indices=[4])


def test_bad_actions_and_kwargs_raise_clearly():
    venv = make_vec_env(2, num_threads=1, residual=True)
    venv.reset()
    with pytest.raises(ValueError, match=r"shape \(2, 12\)"):
        venv.step(np.zeros((3, 12)))
    with pytest.raises(TypeError, match="float32 or float64"):
        venv.step(np.zeros((2, 12), dtype=np.int64))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((2, 12), np.nan))
    with pytest.raises(TypeError, match="unexpected keyword"):
        make_vec_env(2, bogus=1)
    with pytest.raises(ValueError, match="num_envs"):
        make_vec_env(0)
    venv.close()
    with pytest.raises(RuntimeError, match="closed"):
        venv.reset()


def test_vecnormalize_round_trip(tmp_path):
    venv = VecNormalize(VecMonitor(make_vec_env(4, num_threads=1, seed=0, **SHORT)), norm_reward=True)
    venv.reset()
    rng = np.random.default_rng(1)
    for _ in range(20):
        venv.step(rng.uniform(-1, 1, (4, 12)).astype(np.float32))
    path = tmp_path / "vecnormalize.pkl"
    venv.save(str(path))
    loaded = VecNormalize.load(str(path), make_vec_env(4, num_threads=1, seed=0, **SHORT))
    np.testing.assert_array_equal(loaded.obs_rms.mean, venv.obs_rms.mean)
    np.testing.assert_array_equal(loaded.obs_rms.var, venv.obs_rms.var)
    np.testing.assert_array_equal(loaded.ret_rms.var, venv.ret_rms.var)
    raw = venv.get_original_obs()
    np.testing.assert_array_equal(loaded.normalize_obs(raw), venv.normalize_obs(raw))
    obs = loaded.reset()
    assert obs.shape == (4, _native.OBS_DIM) and np.all(np.abs(obs) <= loaded.clip_obs)


def test_ppo_trains_through_vecnormalize_and_evaluate_policy_sees_whole_episodes():
    # A smoke run of the SB3 stack on the adapter, not a learning test: 2048 PPO steps go
    # through VecMonitor and VecNormalize, and evaluate_policy gets finite rewards and
    # episodes of exactly the env's length.
    venv = VecNormalize(VecMonitor(make_vec_env(8, num_threads=2, seed=0, residual=True, max_episode_steps=50)))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=256, n_epochs=2, seed=0, device="cpu",
                policy_kwargs=dict(net_arch=[32, 32], log_std_init=-1.5))
    model.learn(2048)
    assert model.num_timesteps >= 2048
    assert len(model.ep_info_buffer) > 0  # VecMonitor saw whole episodes (50 steps each)
    venv.training = False
    mean, std = evaluate_policy(model, venv, n_eval_episodes=8, deterministic=True)
    assert np.isfinite(mean) and mean > 0
    rewards, lengths = evaluate_policy(model, venv, n_eval_episodes=8, return_episode_rewards=True)
    assert len(lengths) == 8 and all(ln == 50 for ln in lengths)


def sb3_episode(venv, steps=120):
    venv.reset()
    for _ in range(steps):
        obs, *_ = venv.step(np.zeros((venv.num_envs, 12), np.float32))
    return obs


def test_unseeded_make_vec_env_draws_fresh_entropy():
    assert not np.array_equal(sb3_episode(make_vec_env(2, seed=None)), sb3_episode(make_vec_env(2, seed=None)))
    np.testing.assert_array_equal(sb3_episode(make_vec_env(2, seed=3)), sb3_episode(make_vec_env(2, seed=3)))


def test_get_images_gives_one_frame_per_env():
    venv = make_vec_env(2, num_threads=1, render_mode="rgb_array", render_width=96, render_height=64)
    assert venv.render_mode == "rgb_array" and venv.get_attr("render_mode") == ["rgb_array"] * 2
    venv.reset()
    frames = venv.get_images()
    assert len(frames) == 2 and frames[0].shape == (64, 96, 3) and frames[0].dtype == np.uint8
    assert venv.render().ndim == 3  # SB3 tiles the frames into one image
    with pytest.raises(ValueError, match="render_mode"):
        make_vec_env(1, render_mode="human")


def test_get_attr_reaches_spec_np_random_and_render_mode():
    venv = make_vec_env(2, num_threads=1, seed=4, residual=True, kp=30.0)
    spec = venv.get_attr("spec")[0]
    assert spec.id == "A1Posture-v0" and spec.kwargs["residual"] is True and spec.kwargs["kp"] == 30.0
    assert gym.make(spec).unwrapped.config["kp"] == 30.0
    assert venv.get_attr("render_mode") == [None, None]
    venv.reset()
    draws = [g.integers(1 << 30) for g in venv.get_attr("np_random")]
    venv.seed(4)
    venv.reset()
    assert [g.integers(1 << 30) for g in venv.get_attr("np_random")] == draws
    assert draws[0] != draws[1]


def test_set_attr_of_a_setting_says_it_is_fixed_at_construction():
    venv = make_vec_env(2, num_threads=1, kp=30.0)
    with pytest.raises(AttributeError, match=r"'kp' is a setting .* fixed when the batch is built; build a new one"):
        venv.set_attr("kp", 10.0)
    assert venv.get_attr("config")[0]["kp"] == 30.0
    with pytest.raises(AttributeError, match="fixed"):
        venv.set_attr("render_mode", "rgb_array")
